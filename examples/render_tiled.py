# SPDX-License-Identifier: GPL-3.0-or-later
"""Render a scene with a corner-tiled texture on its ground: background mode, Cycles on the CPU.

::

    blender -b scene.blend -P examples/render_tiled.py -- --texture A.png --out out.png
    .venv/bin/python examples/render_tiled.py --blend scene.blend --texture A.png --out out.png

Builds a tile set from ``--texture`` (into ``--tileset`` or the cache folder), puts it on the
ground object's material (Principled BSDF: Base Color, plus Normal/Roughness with ``--normal`` /
``--roughness``) and renders the scene camera (a camera is added if there is none). The ground is
``--object``, else the selected mesh with a UV map (the largest if several), else a mesh named
like ground/floor/plane/terrain, else the largest mesh with a UV map. ``--save`` keeps the
textured scene as a .blend (images packed).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import script_common  # noqa: E402

import bpy  # noqa: E402

GROUND_NAME = re.compile(r"ground|floor|plane|terrain", re.IGNORECASE)


def _xy_area(ob) -> float:
    xs = [(ob.matrix_world @ __import__("mathutils").Vector(c)) for c in ob.bound_box]
    return (max(v.x for v in xs) - min(v.x for v in xs)) * (max(v.y for v in xs) - min(v.y for v in xs))


def find_ground(name: str | None) -> "bpy.types.Object":
    """The object to texture (module docstring); SystemExit with a message when there is none."""
    scene = bpy.context.scene
    if name:
        ob = bpy.data.objects.get(name)
        if ob is None:
            raise SystemExit(f"error: the scene has no object named {name!r}")
        return ob
    meshes = [o for o in scene.objects if o.type == "MESH" and o.data.uv_layers]
    selected = [o for o in meshes if o.select_get()]
    named = [o for o in meshes if GROUND_NAME.search(o.name)]
    for group in (selected, named, meshes):
        if group:
            return max(group, key=_xy_area)
    raise SystemExit("error: the scene has no mesh with a UV map to put the texture on "
                     "(add one, or name it with --object)")


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="render_tiled.py", description=__doc__.splitlines()[0])
    p.add_argument("--texture", required=True, help="example image (PNG/JPEG/TIFF or skimage:gravel|grass|brick)")
    p.add_argument("--out", required=True, type=Path, help="rendered PNG")
    p.add_argument("--blend", type=Path, help="scene to open first (for the bpy module; blender takes it before -P)")
    p.add_argument("--object", help="the object to texture (default: see above)")
    p.add_argument("--normal", help="normal map of the example")
    p.add_argument("--roughness", help="roughness map of the example")
    script_common.add_tileset_arguments(p)
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"), help="default: the scene's")
    p.add_argument("--save", type=Path, help="also save the textured scene here")
    args = p.parse_args(argv)

    if args.blend:
        if not args.blend.is_file():
            raise SystemExit(f"error: {args.blend}: no such .blend file")
        bpy.ops.wm.open_mainfile(filepath=str(args.blend.resolve()))
    api = script_common.api()
    from script_material import camera_above, render_cycles

    ground = find_ground(args.object)
    folder = script_common.build_tileset(api, args)
    api.add_tiling_material(ground, folder, mode=args.mode, scale=args.scale, seed=args.seed)
    print(f"textured {ground.name!r} with {folder}")
    scene = bpy.context.scene
    if scene.camera is None:
        camera_above(ground)
        print("the scene had no camera: added one")
    percent = scene.render.resolution_percentage
    res = tuple(args.resolution) if args.resolution else (scene.render.resolution_x * percent // 100,
                                                          scene.render.resolution_y * percent // 100)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    render_cycles(args.out, res, args.samples)
    print(f"rendered: {args.out}")
    if args.save:
        bpy.ops.wm.save_as_mainfile(filepath=str(args.save.resolve()), compress=True)
    return 0


if __name__ == "__main__":
    script_common.run(main)
