# SPDX-License-Identifier: GPL-3.0-or-later
"""Make ``tests/data/schema_v<N>.blend``: a small file as the current release saves it, so that
later releases are tested against it (``tests/test_blend_schema.py``). Run from the repository root:

    .venv/bin/python tests/data/make_schema_blend.py

It holds, with the add-on registered as an artist would have it:

* a 4 x 4 m ground plane with UVs and a material using a tile set's tiling group (C = 2, 16 px
  tiles from a 96 px gravel crop, deterministic, live seed 3, scale 4: the node math with the
  shared ``CT Lattice Field`` / ``CT Deterministic Color`` groups; the index-map default would
  pack a 2039 x 2039 map and make the file several MB);
* a stochastic scatter of a small rock on the ground (spacing 0.5, seed 2), with its layer entry;
* the scene's Corner Tiles settings pointing at the tiling group; a camera and a sun.

Next to it ``schema_v<N>.json`` records what the test expects of the file: the schema version,
the instance count, and the mean color and spread of a 32 x 32 Cycles render. The tile set folder is a
temporary one and is gone afterwards: the file must render from what it packs.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from examples.script_common import alias_repo_package  # noqa: E402

alias_repo_package()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import corner_tiles  # noqa: E402
from corner_tiles.shader_nodes import schema  # noqa: E402

RENDER = 32


def make_scene(tmp: Path):
    import skimage.data

    from corner_tiles.addon import api

    bpy.ops.wm.read_factory_settings(use_empty=True)
    corner_tiles.register()
    gravel = np.ascontiguousarray(skimage.data.gravel()[:96, :96])
    folder = api.build_tileset(gravel, tmp / "schema_set", colors=2, tile_size=16, gutter=2, seed=1)

    me = bpy.data.meshes.new("Ground")
    me.from_pydata([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], [], [(0, 1, 2, 3)])
    uv = me.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ground = bpy.data.objects.new("Ground", me)
    bpy.context.scene.collection.objects.link(ground)
    bpy.context.view_layer.objects.active = ground
    node = api.add_tiling_material(ground, folder, mode="deterministic", scale=4.0, seed=3, live_seed=True)
    s = bpy.context.scene.corner_tiles  # as the Build Tile Set / Add to Material operators leave them
    s.tileset_dir, s.node_group, s.colors, s.tile_size, s.gutter, s.seed = str(folder), node.node_tree, 2, 16, 2, 1
    from corner_tiles.addon import operators_tileset

    operators_tileset.store_metadata(node.node_tree, folder)

    rme = bpy.data.meshes.new("Rock")
    r = 0.08
    rme.from_pydata([(-r, -r, 0), (r, -r, 0), (0, r, 0), (0, 0, 2 * r)], [],
                    [(0, 1, 2), (0, 1, 3), (1, 2, 3), (2, 0, 3)])
    rock = bpy.data.objects.new("Rock", rme)
    bpy.context.scene.collection.objects.link(rock)
    rock.location = (0, 0, -10)  # out of the camera's view: only its instances show
    api.add_scatter(ground, rock, spacing=0.5, seed=2, tiling="stochastic")

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 4.0
    cam.location = (0, 0, 5)
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(20), 0, 0)
    bpy.context.scene.collection.objects.link(sun)
    return ground


def render(tmp: Path) -> np.ndarray:
    """A 32 x 32 Cycles CPU render (fixed seed and samples, no denoising): (32, 32, 3) floats."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 4
    scene.cycles.seed = 0
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = RENDER
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    out = tmp / "render.png"
    scene.render.filepath = str(out)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(out))
    px = np.empty(RENDER * RENDER * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(RENDER, RENDER, 4)[..., :3]


def instance_count(ground) -> int:
    from corner_tiles.addon import scatter

    return scatter.scatter_instance_count(ground, ground.modifiers[0])


def main() -> None:
    here = Path(__file__).resolve().parent
    name = f"schema_v{schema.SCHEMA_VERSION}"
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        ground = make_scene(tmp)
        px = render(tmp)
        expected = {"schema_version": schema.SCHEMA_VERSION, "instances": instance_count(ground),
                    "render_mean_rgb": [round(float(v), 4) for v in px.reshape(-1, 3).mean(axis=0)],
                    "render_std": round(float(px.std()), 4), "render_size": RENDER,
                    "made_by": "tests/data/make_schema_blend.py", "blender": bpy.app.version_string}
        bpy.ops.wm.save_as_mainfile(filepath=str(here / f"{name}.blend"), compress=True, copy=True)
        corner_tiles.unregister()
    (here / f"{name}.json").write_text(json.dumps(expected, indent=1) + "\n")
    size = (here / f"{name}.blend").stat().st_size
    print(f"{name}.blend: {size / 1024:.0f} KiB; {expected}")


if __name__ == "__main__":
    main()
