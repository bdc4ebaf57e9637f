# SPDX-License-Identifier: GPL-3.0-or-later
"""A .blend saved by one supported Blender opens and renders the same in a newer one.

``test_saved_scene_renders_the_same_after_reopening`` runs on every version: it builds what an
artist makes (a tile set from an example, the tiling material on a ground, a scatter of rocks),
renders it with Cycles, saves the file, opens it again without the add-on and renders it again.
In ``make test-blender-matrix`` (``tools/blender_matrix.py``) each version also leaves the file,
its render and its instance positions in ``CT_MATRIX_SAVE_DIR``; then the newest Blender runs
``test_files_of_older_blenders_render_the_same`` on them (``CT_MATRIX_OPEN_DIRS``).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender

OPEN_DIRS = [Path(p) for p in os.environ.get("CT_MATRIX_OPEN_DIRS", "").split(os.pathsep) if p]
RES = 48


def _example(n=96, seed=3):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n] / n
    g = 0.5 + 0.2 * np.sin(31 * x + 3 * np.sin(9 * y)) * np.cos(23 * y) + 0.15 * rng.random((n, n))
    return np.round(np.clip(g, 0, 1) * 255).astype(np.uint8)


def _scene(bpy, folder: Path):
    from corner_tiles.addon import api

    bpy.ops.wm.read_factory_settings(use_empty=True)
    api.build_tileset(_example(), folder, colors=2, tile_size=16, gutter=2, seed=1)
    me = bpy.data.meshes.new("ground")
    me.from_pydata([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], [], [(0, 1, 2, 3)])
    me.uv_layers.new(name="UVMap")
    ground = bpy.data.objects.new("ground", me)
    bpy.context.scene.collection.objects.link(ground)
    api.add_tiling_material(ground, folder, mode="stochastic", scale=6.0, seed=5)
    rme = bpy.data.meshes.new("rock")
    rme.from_pydata([(-0.05, -0.05, 0), (0.05, -0.05, 0), (0, 0.05, 0.08)], [], [(0, 1, 2)])
    rock = bpy.data.objects.new("rock", rme)
    rock.location = (0, 0, -50)  # the original out of the camera's view
    from corner_tiles.shader_nodes.compat import new_material

    dark = new_material("dark rock")
    dark.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.05, 0.02, 0.01, 1.0)
    rme.materials.append(dark)
    bpy.context.scene.collection.objects.link(rock)
    api.add_scatter(ground, rock, spacing=0.35, seed=2, scale_range=(0.8, 1.2))
    from test_shader_group import _camera_scene

    _camera_scene(bpy, res=RES, ortho_scale=4.0, height=5.0, samples=16)
    scene = bpy.context.scene
    scene.cycles.seed = 0
    world = bpy.data.worlds.new("white")
    world.color = (1.0, 1.0, 1.0)
    scene.world = world
    return ground


def _render(bpy, path: Path) -> np.ndarray:
    from corner_tiles.core.texture.imageio import read_image, to_float

    bpy.context.scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return to_float(read_image(path)).astype(np.float64)


def _positions(bpy, name="ground") -> np.ndarray:
    """World XY of the scatter's instances, sorted (the order of evaluation is not promised)."""
    from corner_tiles.shader_nodes.compat import evaluated_instances

    ob = bpy.data.objects[name]
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    m, _ = evaluated_instances(ob, dg)
    world = np.asarray(ob.matrix_world, np.float64)
    xy = (m[:, :3, 3] @ world[:3, :3].T + world[:3, 3])[:, :2]
    return xy[np.lexsort((xy[:, 1], xy[:, 0]))]


def _same_positions(a, b, tol=1e-4):
    from scipy.spatial import cKDTree

    if len(a) != len(b) or len(a) == 0:
        return False, f"{len(a)} vs {len(b)} instances"
    d, idx = cKDTree(b).query(a)
    return bool(d.max() <= tol and len(np.unique(idx)) == len(a)), f"max deviation {d.max():.3g}"


def test_saved_scene_renders_the_same_after_reopening(bpy_clean, tmp_path):
    bpy = bpy_clean
    save_dir = Path(os.environ.get("CT_MATRIX_SAVE_DIR") or tmp_path / "saved")
    folder = tmp_path / "tiles"
    _scene(bpy, folder)
    here = _render(bpy, tmp_path / "here.png")
    pos = _positions(bpy)
    assert len(pos) > 50 and here.std() > 0.01  # rocks on a textured ground, not a blank frame
    if save_dir.exists():
        shutil.rmtree(save_dir)
    save_dir.mkdir(parents=True)
    bpy.ops.file.pack_all()
    bpy.ops.wm.save_as_mainfile(filepath=str(save_dir / "scene.blend"))
    shutil.rmtree(folder)  # the file must not need the tile set folder
    shutil.copy(tmp_path / "here.png", save_dir / "render.png")
    np.save(save_dir / "positions.npy", pos)
    (save_dir / "saved_by.json").write_text(json.dumps({"blender": list(bpy.app.version)}))

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(save_dir / "scene.blend"))
    there = _render(bpy, tmp_path / "there.png")
    ok, msg = _same_positions(_positions(bpy), pos)
    assert ok, msg
    assert np.array_equal(here, there)


@pytest.mark.skipif(not OPEN_DIRS, reason="run by make test-blender-matrix (opens files older Blenders saved)")
@pytest.mark.parametrize("saved", OPEN_DIRS, ids=[p.name for p in OPEN_DIRS])
def test_files_of_older_blenders_render_the_same(bpy_clean, tmp_path, saved):
    bpy = bpy_clean
    assert (saved / "scene.blend").is_file(), f"{saved}: the older Blender saved no scene.blend"
    by = json.loads((saved / "saved_by.json").read_text())["blender"]
    assert tuple(by) < tuple(bpy.app.version), (by, bpy.app.version)
    bpy.ops.wm.open_mainfile(filepath=str(saved / "scene.blend"))
    ok, msg = _same_positions(_positions(bpy), np.load(saved / "positions.npy"))
    assert ok, msg
    got = _render(bpy, tmp_path / "now.png")
    want = _render_reference(saved)
    # Cycles' sampling may change between releases: the same picture, up to sampling noise,
    # compared at full size (mean) and low-passed over 4x4 pixels (max)
    diff = np.abs(got - want)
    assert diff.mean() < 0.02, diff.mean()
    low = lambda a: a.reshape(RES // 4, 4, RES // 4, 4, -1).mean(axis=(1, 3))  # noqa: E731
    assert np.abs(low(got) - low(want)).max() < 0.08, np.abs(low(got) - low(want)).max()


def _render_reference(saved: Path) -> np.ndarray:
    from corner_tiles.core.texture.imageio import read_image, to_float

    return to_float(read_image(saved / "render.png")).astype(np.float64)
