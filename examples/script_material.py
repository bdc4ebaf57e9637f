# SPDX-License-Identifier: GPL-3.0-or-later
"""Example: build a tile set from an image and put it on an object's material (scripting API).

::

    blender -b scene.blend -P examples/script_material.py -- --texture gravel.png --object Ground --save out.blend
    .venv/bin/python examples/script_material.py --texture skimage:gravel --save out.blend

Without ``--object`` the active mesh with a UV map is used, or a new 10 m x 10 m ground plane is
added. ``--render PNG`` also renders the scene's camera view with Cycles on the CPU (a camera is
added above the object if the scene has none).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import script_common  # noqa: E402

import bpy  # noqa: E402


ground_plane = script_common.ground_plane  # a square plane with a UV map over [0, 1]^2


def pick_object(name: str | None) -> "bpy.types.Object":
    if name:
        ob = bpy.data.objects.get(name)
        if ob is None:
            raise SystemExit(f"error: no object named {name!r} in the scene")
        return ob
    ob = bpy.context.view_layer.objects.active
    if ob is not None and ob.type == "MESH" and ob.data.uv_layers:
        return ob
    return ground_plane()


def camera_above(target: "bpy.types.Object") -> "bpy.types.Object":
    """A camera looking at ``target`` from the south-west, at about 35 degrees (plus a sun)."""
    import math
    from mathutils import Vector

    scene = bpy.context.scene
    corners = [target.matrix_world @ Vector(c) for c in target.bound_box]
    centre = sum(corners, Vector()) / 8.0
    radius = max((c - centre).length for c in corners) or 1.0
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = centre + Vector((0.0, -1.4 * radius, 1.0 * radius))
    cam.rotation_euler = (Vector(centre) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    if not any(o.type == "LIGHT" for o in scene.objects):
        sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
        sun.data.energy = 3.0
        sun.rotation_euler = (math.radians(40), 0.0, math.radians(30))
        scene.collection.objects.link(sun)
    return cam


def render_cycles(path: Path, resolution=(320, 180), samples: int = 16) -> Path:
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(Path(path).resolve())
    bpy.ops.render.render(write_still=True)
    return Path(path)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="script_material.py", description=__doc__.splitlines()[0])
    p.add_argument("--texture", default="skimage:gravel", help="example image (or skimage:gravel|grass|brick)")
    p.add_argument("--normal", help="optional normal map of the example")
    p.add_argument("--roughness", help="optional roughness map of the example")
    p.add_argument("--object", help="object to texture (default: active mesh with UVs, else a new plane)")
    script_common.add_tileset_arguments(p)
    p.add_argument("--save", type=Path, help="save the .blend here (images packed)")
    p.add_argument("--render", type=Path, help="also render the camera view to this PNG")
    p.add_argument("--resolution", type=int, nargs=2, default=(320, 180))
    p.add_argument("--samples", type=int, default=16)
    args = p.parse_args(argv)
    api = script_common.api()

    folder = script_common.build_tileset(
        api, args, progress=lambda stage, f: print(f"  {stage} {100 * f:3.0f}%") if f >= 1 else None)
    print(f"tile set: {folder}")
    ob = pick_object(args.object)
    node = api.add_tiling_material(ob, folder, mode=args.mode, scale=args.scale, seed=args.seed)
    print(f"material {ob.active_material.name!r} on {ob.name!r} uses node group {node.node_tree.name!r}")
    if args.render:
        if bpy.context.scene.camera is None:
            camera_above(ob)
        print(f"render: {render_cycles(args.render, tuple(args.resolution), args.samples)}")
    if args.save:
        script_common.save_blend(args.save)
    return 0


if __name__ == "__main__":
    script_common.run(main)
