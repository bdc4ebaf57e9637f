# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: our geometry-nodes scatter vs Blender's Distribute Points on Faces (Poisson Disk).

Run from the repo root: ``.venv/bin/python bench/scatter.py [--quick]``. A 100 x 100 m plane; for
each target count both methods put one cube instance per point: ours (world mode, bundled C=2 FPO
tiles, deterministic lattice) and Blender's node in Poisson mode with Density Max saturating
(8 candidates per Distance Min squared), Distance Min calibrated so both give the same count (+-2 %).
Evaluation time is the median of several re-evaluations after a seed change (the whole tree runs
again); spacing ratios are the non-toroidal ``core.points.measures.open_measures`` (border points
left out). Also 50 % density: ours keeps rank < 0.5, Blender's Density Factor 0.5 thins at random.
Writes the "scatter" section of docs/benchmarks.md.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import conftest  # noqa: E402,F401  (makes the repo importable as corner_tiles)

import numpy as np  # noqa: E402

from bench._report import write_section  # noqa: E402

SIZE = 100.0


def spacing_for(n):
    from corner_tiles.core.points.hexagonal import hex_spacing

    return hex_spacing(n, SIZE * SIZE)


def _setup(bpy):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_plane_add(size=SIZE)
    ground = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(size=0.05, location=(0, 0, -10))
    cube = bpy.context.active_object
    return ground, cube


def _instances(bpy, ob):
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    gs = ob.evaluated_get(dg).evaluated_geometry()
    pc = gs.instances_pointcloud()
    n = len(pc.points)
    m = np.zeros(n * 16, np.float32)
    pc.attributes["instance_transform"].data.foreach_get("value", m)
    return m.reshape(n, 4, 4)[:, 3, :2].astype(np.float64)


def _time_eval(bpy, ob, mod, seed_id, repeats):
    dg = bpy.context.evaluated_depsgraph_get()
    times = []
    for r in range(repeats):
        mod[seed_id] = r + 1
        ob.update_tag()
        t0 = time.perf_counter()
        dg.update()
        times.append(time.perf_counter() - t0)
    mod[seed_id] = 0
    ob.update_tag()
    return statistics.median(times)


def _poisson_group(bpy):
    ng = bpy.data.node_groups.new("Bench Poisson", "GeometryNodeTree")
    for name, typ in (("Geometry", "NodeSocketGeometry"), ("Distance", "NodeSocketFloat"),
                      ("Density Max", "NodeSocketFloat"), ("Density Factor", "NodeSocketFloat"),
                      ("Seed", "NodeSocketInt"), ("Instance", "NodeSocketObject")):
        ng.interface.new_socket(name=name, in_out="INPUT", socket_type=typ)
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi = ng.nodes.new("NodeGroupInput")
    go = ng.nodes.new("NodeGroupOutput")
    dist = ng.nodes.new("GeometryNodeDistributePointsOnFaces")
    dist.distribute_method = "POISSON"
    L = ng.links.new
    L(gi.outputs["Geometry"], dist.inputs["Mesh"])
    L(gi.outputs["Distance"], dist.inputs["Distance Min"])
    L(gi.outputs["Density Max"], dist.inputs["Density Max"])
    L(gi.outputs["Density Factor"], dist.inputs["Density Factor"])
    L(gi.outputs["Seed"], dist.inputs["Seed"])
    info = ng.nodes.new("GeometryNodeObjectInfo")
    info.inputs["As Instance"].default_value = True
    L(gi.outputs["Instance"], info.inputs["Object"])
    iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
    L(dist.outputs["Points"], iop.inputs["Points"])
    L(info.outputs["Geometry"], iop.inputs["Instance"])
    L(dist.outputs["Rotation"], iop.inputs["Rotation"])
    join = ng.nodes.new("GeometryNodeJoinGeometry")
    L(iop.outputs[0], join.inputs[0])
    L(gi.outputs["Geometry"], join.inputs[0])
    L(join.outputs[0], go.inputs[0])
    return ng


def _ids(ng):
    return {it.name: it.identifier for it in ng.interface.items_tree if getattr(it, "in_out", "") == "INPUT"}


def largest_hole(pts, margin):
    """Radius of the largest empty circle centred inside the rectangle shrunk by ``margin``.

    The largest Delaunay circumradius whose circumcentre lies inside (a Voronoi vertex).
    """
    from scipy.spatial import Delaunay

    tri = Delaunay(pts)
    a, b, c = (pts[tri.simplices[:, k]] for k in range(3))
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1]) + c[:, 0] * (a[:, 1] - b[:, 1]))
    sa, sb, sc = (np.einsum("ij,ij->i", p, p) for p in (a, b, c))
    ux = (sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1])) / d
    uy = (sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])) / d
    r = np.hypot(a[:, 0] - ux, a[:, 1] - uy)
    h = SIZE / 2 - margin
    inside = (np.abs(ux) < h) & (np.abs(uy) < h)
    return float(r[inside].max())


def _measure(pts):
    from corner_tiles.core.points.measures import open_measures

    h = SIZE / 2
    m = open_measures(pts, rect=(-h, -h, h, h))
    m["hole"] = largest_hole(pts, 2 * m["d_max"]) / m["d_max"]
    return m


def run_ours(bpy, n_target, density, repeats):
    from corner_tiles.addon.scatter import add_scatter

    ground, cube = _setup(bpy)
    t0 = time.perf_counter()
    mod = add_scatter(ground, cube, spacing=spacing_for(n_target), density=density, max_instances=None)
    build = time.perf_counter() - t0
    pts = _instances(bpy, ground)
    t = _time_eval(bpy, ground, mod, _ids(mod.node_group)["Seed"], repeats)
    return {"n": len(pts), "time": t, "build": build, **_measure(pts)}


_RATIO = [0.8]  # Distance Min / spacing, carried from one calibration to the next (scale-free)


def run_poisson(bpy, n_target, density_factor, repeats):
    ground, cube = _setup(bpy)
    ng = _poisson_group(bpy)
    mod = ground.modifiers.new("poisson", "NODES")
    mod.node_group = ng
    ids = _ids(ng)
    mod[ids["Instance"]] = cube
    mod[ids["Density Factor"]] = 1.0
    # calibrate Distance Min at full density so the count matches n_target
    r = spacing_for(n_target) * _RATIO[0]
    for _ in range(4):
        mod[ids["Distance"]] = r
        mod[ids["Density Max"]] = 8.0 / (r * r)
        ground.update_tag()
        n = len(_instances(bpy, ground))
        if abs(n - n_target) < 0.02 * n_target:
            break
        r *= math.sqrt(n / n_target)
    _RATIO[0] = r / spacing_for(n_target)
    mod[ids["Density Factor"]] = density_factor
    ground.update_tag()
    pts = _instances(bpy, ground)
    t = _time_eval(bpy, ground, mod, ids["Seed"], repeats)
    return {"n": len(pts), "time": t, "distance_min": r, **_measure(pts)}


def main(argv=None):
    import bpy

    quick = "--quick" in (argv or sys.argv[1:])
    cases = [(100_000, 1.0), (100_000, 0.5)] + ([] if quick else [(1_000_000, 1.0)])
    repeats = 3 if quick else 5
    rows = []
    builds = []
    for n, dens in cases:
        ours = run_ours(bpy, n, None if dens == 1.0 else dens, repeats)
        builds.append(ours["build"])
        base = run_poisson(bpy, n, dens, repeats if n <= 100_000 else 3)
        for name, r in (("ours (tiled FPO, rank thinning)", ours), ("Distribute Points on Faces, Poisson", base)):
            rows.append(f"| {n:,} | {dens:.0%} | {name} | {r['n']:,} | {r['time'] * 1000:.0f} ms | "
                        f"{r['delta_min']:.3f} | {r['delta_avg']:.3f} | {r['hole']:.2f} |")
            print(rows[-1], flush=True)
        rows.append(f"| | | speed-up | | {base['time'] / ours['time']:.1f}x | | | |")
        print(rows[-1], flush=True)
    body = (
        "100 x 100 m plane, one cube instance per point, evaluation = `depsgraph.update()` after a seed "
        "change (median of several). Blender's node: Poisson Disk, Density Max = 8 / Distance Min^2 "
        "(saturating), Distance Min calibrated to the same count at 100 %; at 50 % its Density Factor "
        "thins at random, ours keeps rank < 0.5. Spacing ratios: `core.points.measures.open_measures` "
        "(non-toroidal, points within 2 d_max of the border left out), relative to the hexagonal d_max of "
        "the measured density; largest hole = radius of the largest empty circle inside, in d_max.\n\n"
        f"Building our node group (once per file and tiling mode; its node counts: section shader-build) "
        f"took {min(builds):.1f} s here; every later edit only re-evaluates.\n\n"
        "| target points | density | method | points | eval time | δX | δ̄X | largest hole |\n"
        "|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )
    write_section("scatter", "Scatter: tiled point sets vs Distribute Points on Faces",
                  ".venv/bin/python bench/scatter.py" + (" --quick" if quick else ""), body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
