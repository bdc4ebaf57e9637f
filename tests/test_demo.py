# SPDX-License-Identifier: GPL-3.0-or-later
"""`make demo` (examples/demo.py) in its --quick form: every file, real pixels, a reloadable .blend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory, bpy_module):
    """Run as `make demo` runs it: ``python -m examples.demo`` in a fresh process from the checkout
    (an in-process call would reuse this session's imports and miss start-up faults)."""
    import subprocess
    import sys

    from examples import demo

    root = Path(__file__).resolve().parents[1]
    out = tmp_path_factory.mktemp("demo_out")
    r = subprocess.run([sys.executable, "-m", "examples.demo", "--quick", "--out", str(out)], cwd=root,
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    yield out, demo.SIZES["quick"], demo.PANEL_GAP
    bpy_module.ops.wm.read_factory_settings(use_empty=True)


def _read(path: Path) -> np.ndarray:
    import skimage.io
    return np.asarray(skimage.io.imread(str(path)))


def test_every_file_is_written(demo_out):
    out, _, _ = demo_out
    for name in ("tileset/tileset.json", "tileset/color.png", "compare_periodic_stochastic_deterministic.png",
                 "far_view.png", "render_tiled.png", "render_scatter.png", "demo.blend", "points.png"):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name


def test_tile_set_has_the_builder_defaults(demo_out):
    """The demo passes no C and no tile size: C = 4 and the automatic size (quick: 128 px crop -> 32 px)."""
    import json

    out, z, _ = demo_out
    meta = json.loads((out / "tileset" / "tileset.json").read_text())
    assert (z["colors"], z["tile_size"]) == (None, None)
    assert (meta["colors"], meta["tile_size"]) == (4, 32)


def test_far_view_shows_the_lattice_only_when_periodic(demo_out):
    """far_view.png: 3 columns (periodic | stochastic | deterministic) of a far_cells^2-cell render at
    one texel per pixel, downsampled far_down times; row 2 the low pass. Periodic repeats every
    T / far_down px; the corner-tile panels do not."""
    out, z, gap = demo_out
    img = _read(out / "far_view.png").astype(np.float64) / 255
    T = 32
    size = z["far_cells"] * T // z["far_down"]
    assert img.shape == (2 * size + gap, 3 * size + 2 * gap, 3)
    k = T // z["far_down"]
    for row in range(2):
        panels = [img[row * (size + gap):row * (size + gap) + size, c * (size + gap):c * (size + gap) + size]
                  for c in range(3)]
        for p in panels:
            assert p.std() > 0.02  # not flat
        per = np.abs(panels[0][:, k:] - panels[0][:, :-k]).mean()
        assert per < 1.5 / 255, row
        for p in panels[1:]:
            assert np.abs(p[:, k:] - p[:, :-k]).mean() > 10 * max(per, 1 / 255), row
    low = img[size + gap:, :, 0]
    assert np.allclose(low, img[size + gap:, :, 1]) and np.allclose(low, img[size + gap:, :, 2])  # gray


def test_previews_are_three_different_panels(demo_out):
    out, z, gap = demo_out
    img = _read(out / "compare_periodic_stochastic_deterministic.png").astype(np.float64) / 255
    side = z["cells"] * z["px_per_cell"]
    assert img.shape == (side, 3 * side + 2 * gap, 3)
    panels = [img[:, k * (side + gap):k * (side + gap) + side] for k in range(3)]
    for p in panels:
        assert p.std() > 0.05  # textured, not flat
    for a in range(3):
        for b in range(a + 1, 3):
            assert np.abs(panels[a] - panels[b]).mean() > 0.02, (a, b)
    # the periodic panel repeats one tile: shifting by one cell gives the same pixels
    per, k = panels[0], z["px_per_cell"]
    assert np.abs(per[:, k:] - per[:, :-k]).max() < 1.5 / 255
    assert np.abs(panels[2][:, k:] - panels[2][:, :-k]).mean() > 0.02


def test_render_is_not_blank(demo_out):
    out, z, _ = demo_out
    img = _read(out / "render_tiled.png").astype(np.float64) / 255
    w, h = z["render"]
    assert img.shape[:2] == (h, w) and img.shape[2] in (3, 4)
    rgb = img[..., :3]
    assert rgb.std() > 0.03
    assert 0.05 < rgb.mean() < 0.95  # neither black nor blown out
    # the ground fills the frame (no sky): every row carries texture
    assert (rgb.std(axis=(1, 2)) > 0.01).all()


def test_scatter_render_shows_stones(demo_out):
    out, z, _ = demo_out
    plain = _read(out / "render_tiled.png").astype(np.float64)[..., :3] / 255
    stones = _read(out / "render_scatter.png").astype(np.float64)[..., :3] / 255
    assert stones.shape == plain.shape
    changed = np.abs(stones - plain).max(axis=2) > 0.1
    assert 0.03 < changed.mean() < 0.8  # stones cover part of the ground, not all of it


def test_points_plot_and_spectrum(demo_out):
    out, z, gap = demo_out
    img = _read(out / "points.png")
    px = z["points_px"]
    assert img.shape == (px, 2 * px + gap, 3)
    dots = img[:, :px, 0].astype(np.float64) / 255
    ink = 1.0 - dots.mean()
    assert 0.05 < ink < 0.6  # points drawn, not a solid block
    spec = img[:, px + gap:, 0].astype(np.float64) / 255
    c = px // 2
    r = px // 16
    # blue noise: low power around the centre, more power farther out
    assert spec[c - r:c + r, c - r:c + r].mean() < 0.5 * spec.mean()


def test_blend_reloads_with_material_and_packed_images(demo_out, bpy_module):
    out, _, _ = demo_out
    bpy = bpy_module
    bpy.ops.wm.open_mainfile(filepath=str(out / "demo.blend"))
    mat = bpy.data.materials.get("Corner Tiles gravel")
    assert mat is not None
    groups = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"]
    assert groups and groups[0].node_tree is not None
    tex_images = [n.image for n in groups[0].node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"]
    assert tex_images and all(im is not None for im in tex_images)
    for im in tex_images:
        assert im.packed_file is not None, im.name
    assert bpy.data.objects["ground"].active_material == mat
    assert bpy.context.scene.camera is not None
    # the saved scatter evaluates without the add-on registered: about 2/(sqrt(3) d^2) per m^2
    ground = bpy.data.objects["ground"]
    assert any(m.type == "NODES" for m in ground.modifiers)
    dg = bpy.context.evaluated_depsgraph_get()
    n = sum(1 for inst in dg.object_instances if inst.is_instance and inst.parent and inst.parent.name == "ground")
    expected = 2 / (np.sqrt(3) * 0.7 ** 2) * 60.0 ** 2
    assert abs(n - expected) < 0.05 * expected, (n, expected)
