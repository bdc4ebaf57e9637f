# SPDX-License-Identifier: GPL-3.0-or-later
"""Example: scatter an object over a ground mesh and export the instance transforms (scripting API).

::

    blender -b scene.blend -P examples/script_scatter.py -- \
        --target Ground --instance Rock --spacing 0.5 --export rocks.csv
    .venv/bin/python examples/script_scatter.py --size 20 --spacing 0.5 --export rocks.npy --save out.blend

Without ``--target`` a ``--size`` m square ground plane is added; without ``--instance`` a small
cone. The export holds one row per instance: x, y, z (world), rotation about Z, scale, id
(csv, npy or json after the file name, or ``--format``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import script_common  # noqa: E402

import bpy  # noqa: E402


def ground(size: float) -> "bpy.types.Object":
    """A ``size`` m square plane named Ground, with a UV map over [0, 1]^2."""
    return script_common.ground_plane(size, "Ground")


def cone(radius: float = 0.1, height: float = 0.3, sides: int = 8) -> "bpy.types.Object":
    import math
    verts = [(radius * math.cos(2 * math.pi * k / sides), radius * math.sin(2 * math.pi * k / sides), 0.0)
             for k in range(sides)] + [(0.0, 0.0, height)]
    faces = [(k, (k + 1) % sides, sides) for k in range(sides)] + [tuple(range(sides - 1, -1, -1))]
    me = bpy.data.meshes.new("Cone")
    me.from_pydata(verts, [], faces)
    ob = bpy.data.objects.new("Cone", me)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = (0.0, 0.0, -100.0)  # the original out of the way; instances are placed by the scatter
    ob.hide_render = True
    return ob


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="script_scatter.py", description=__doc__.splitlines()[0])
    p.add_argument("--target", help="mesh to scatter on (default: a new ground plane)")
    p.add_argument("--instance", help="object or collection to scatter (default: a small cone)")
    p.add_argument("--size", type=float, default=10.0, help="side of the new ground plane (m)")
    p.add_argument("--spacing", type=float, default=0.5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mode", default="WORLD", choices=("WORLD", "UV"))
    p.add_argument("--export", type=Path, help="write the instance transforms here")
    p.add_argument("--format", choices=("csv", "npy", "json"))
    p.add_argument("--apply", action="store_true", help="realize the instances into a mesh afterwards")
    p.add_argument("--save", type=Path, help="save the .blend here")
    args = p.parse_args(argv)
    api = script_common.api()

    target = bpy.data.objects.get(args.target) if args.target else ground(args.size)
    if target is None:
        raise SystemExit(f"error: no object named {args.target!r}")
    if args.instance:
        inst = bpy.data.objects.get(args.instance) or bpy.data.collections.get(args.instance)
        if inst is None:
            raise SystemExit(f"error: no object or collection named {args.instance!r}")
    else:
        inst = cone()
    mod = api.add_scatter(target, inst, spacing=args.spacing, seed=args.seed, mode=args.mode)
    print(f"scatter {mod.name!r} on {target.name!r}: {api.scatter_instance_count(target, mod)} instances")
    if args.export:
        args.export.parent.mkdir(parents=True, exist_ok=True)
        rows = api.export_scatter_transforms(target, args.export, modifier=mod, format=args.format)
        print(f"exported {len(rows)} transforms to {args.export}")
    if args.apply:
        api.apply_scatter(target, mod)
        print("applied")
    if args.save:
        script_common.save_blend(args.save)
    return 0


if __name__ == "__main__":
    script_common.run(main)
