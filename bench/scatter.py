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

``--ecosystem``: a 1 km terrain with three masked layers and camera culling, ours against
Distribute Points on Faces driven by the same masks and culling (issue #17); writes the
"scatter-ecosystem" section.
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


# ----------------------------------------------------------------------------- ecosystem (issue #17)

KM = 1000.0
#: (layer, spacing m, masks) on the 1 km terrain; the same masks drive Blender's Density Factor
LAYERS = (
    ("trees", 10.0, {"slope": (0.0, 25.0, 5.0), "altitude": (5.0, 70.0, 5.0)}),
    ("bushes", 4.0, {"slope": (0.0, 35.0, 10.0), "altitude": (0.0, 50.0, 10.0)}),
    ("grass", 2.0, {"slope": (0.0, 20.0, 10.0)}),
)


def _terrain(bpy, cuts=250):
    """A 1 x 1 km grid of rolling hills, z = 30 (1 + sin(x / 90) cos(y / 130)) + 10 sin(x / 23 + y / 31)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=KM)
    ground = bpy.context.active_object
    me = ground.data
    co = np.empty(3 * len(me.vertices), np.float64)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    x, y = co[:, 0], co[:, 1]
    co[:, 2] = 30 * (1 + np.sin(x / 90) * np.cos(y / 130)) + 10 * np.sin(x / 23 + y / 31)
    me.vertices.foreach_set("co", co.ravel())
    me.update()
    cube = _setup_cube(bpy)
    data = bpy.data.cameras.new("cam")
    data.lens = 35.0
    cam = bpy.data.objects.new("cam", data)
    cam.location = (-450.0, -450.0, 90.0)
    cam.rotation_euler = (math.radians(80), 0.0, math.radians(-45))  # across the terrain, towards +x +y
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam
    return ground, cube, cam


def _setup_cube(bpy):
    bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0, 0, -500))
    return bpy.context.active_object


def _poisson_masked_group(bpy):
    """Blender's Distribute Points on Faces (Poisson) driven the same way: Density Factor = the
    same slope x altitude masks (the scatter's own mask nodes), then the scatter's own culling."""
    from corner_tiles.addon import scatter_nodes as sn
    from corner_tiles.shader_nodes.builders import NodeBuilder

    ng = bpy.data.node_groups.new("Bench Poisson masked", "GeometryNodeTree")
    names = [("Geometry", "NodeSocketGeometry"), ("Distance", "NodeSocketFloat"), ("Density Max", "NodeSocketFloat"),
             ("Seed", "NodeSocketInt"), ("Instance", "NodeSocketObject")]
    names += [(n, t) for n, t, *_ in sn.MASK_INPUTS + sn.CULL_INPUTS if t != "NodeSocketCollection"]
    defaults = {n: d for n, _t, d, _e in sn.MASK_INPUTS + sn.CULL_INPUTS}
    for name, typ in names:
        sock = ng.interface.new_socket(name=name, in_out="INPUT", socket_type=typ)
        if defaults.get(name) is not None:
            sock.default_value = defaults[name]
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    b = NodeBuilder(ng)
    gi = b.node("NodeGroupInput")
    inputs = {s.name: s for s in gi.outputs if s.name}
    go = b.node("NodeGroupOutput")
    normal = b.node("GeometryNodeInputNormal").outputs[0]
    z = b.xyz(b.node("GeometryNodeInputPosition").outputs[0])[2]
    slope = b.switch("FLOAT", inputs["Use Slope Mask"], 1.0, sn._range_mask(
        b, sn._angle_to(b, normal, (0.0, 0.0, 1.0)), inputs["Slope Min"], inputs["Slope Max"], inputs["Slope Falloff"]))
    height = b.switch("FLOAT", inputs["Use Altitude Mask"], 1.0, sn._range_mask(
        b, z, inputs["Altitude Min"], inputs["Altitude Max"], inputs["Altitude Falloff"]))
    mesh = b.node("GeometryNodeSeparateComponents", inputs["Geometry"]).outputs["Mesh"]  # not the layers above
    dist = b.node("GeometryNodeDistributePointsOnFaces", mesh, distribute_method="POISSON")
    b.link(inputs["Distance"], dist.inputs["Distance Min"])
    b.link(inputs["Density Max"], dist.inputs["Density Max"])
    b.link(b.math("MULTIPLY", slope, height), dist.inputs["Density Factor"])
    b.link(inputs["Seed"], dist.inputs["Seed"])
    culled = sn._cull(b, inputs, sn._camera(b, inputs), dist.outputs["Points"])
    info = b.node("GeometryNodeObjectInfo", inputs["Instance"], True)
    iop = b.node("GeometryNodeInstanceOnPoints", culled, True, info.outputs["Geometry"])
    join = b.node("GeometryNodeJoinGeometry")
    b.link(iop.outputs[0], join.inputs[0])
    b.link(inputs["Geometry"], join.inputs[0])
    b.link(join.outputs[0], go.inputs[0])
    b.finish()
    return ng


def _count(bpy, ob):
    from corner_tiles.shader_nodes.compat import evaluated_instance_count

    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    return evaluated_instance_count(ob, dg)


def _time_seed_edits(bpy, ob, mods, repeats):
    """Median time of ``depsgraph.update()`` after changing the seed of every layer."""
    dg = bpy.context.evaluated_depsgraph_get()
    times = []
    for r in range(repeats):
        for mod in mods:
            mod[_ids(mod.node_group)["Seed"]] = r + 1
        ob.update_tag()
        t0 = time.perf_counter()
        dg.update()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _time_camera_moves(bpy, cam, repeats):
    """Median time of ``depsgraph.update()`` after moving the camera by 5 m (culled layers re-evaluate)."""
    dg = bpy.context.evaluated_depsgraph_get()
    times = []
    for r in range(repeats):
        cam.location.x += 5.0 if r % 2 == 0 else -5.0
        t0 = time.perf_counter()
        dg.update()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run_ecosystem(bpy, repeats=3):
    """Rows (method, culling, instances, seed-edit eval, camera-move eval) on the 1 km terrain."""
    from corner_tiles.addon.scatter import add_scatter, set_culling

    culling = {"frustum": True, "margin": 2.0, "distance": 600.0}
    rows = []
    ground, cube, cam = _terrain(bpy)
    mods = [add_scatter(ground, cube, spacing=sp, seed=k, masks=masks, name=name, max_instances=None)
            for k, (name, sp, masks) in enumerate(LAYERS)]
    per_layer = {}
    for mod in mods:
        for other in mods:
            other.show_viewport = other == mod
        per_layer[mod.name] = _count(bpy, ground)
    for other in mods:
        other.show_viewport = True
    n = _count(bpy, ground)
    rows.append(("ours", "off", n, _time_seed_edits(bpy, ground, mods, repeats), None))
    from corner_tiles.addon.scatter import set_layer_masks

    for mod in mods:  # the same layers without masks: what the masks cost
        set_layer_masks(ground, mod)
    rows.append(("ours, masks off", "off", _count(bpy, ground), _time_seed_edits(bpy, ground, mods, repeats), None))
    for mod, (_name, _sp, masks) in zip(mods, LAYERS):
        set_layer_masks(ground, mod, **masks)
    for mod in mods:
        set_culling(ground, mod, **culling)
    n_culled = _count(bpy, ground)
    rows.append(("ours", "frustum + 600 m", n_culled, _time_seed_edits(bpy, ground, mods, repeats),
                 _time_camera_moves(bpy, cam, repeats)))
    # Blender's node, same masks and culling, Distance Min calibrated per layer to our unmasked count
    ground, cube, cam = _terrain(bpy)
    ng = _poisson_masked_group(bpy)
    pmods = []
    for k, (name, sp, masks) in enumerate(LAYERS):
        mod = ground.modifiers.new(name, "NODES")
        mod.node_group = ng
        ids = _ids(ng)
        mod[ids["Instance"]] = cube
        mod[ids["Seed"]] = k
        for key, (lo, hi, fall) in masks.items():
            conv = math.radians if key == "slope" else float
            label = key.capitalize()
            mod[ids[f"Use {label} Mask"]] = True
            mod[ids[f"{label} Min"]], mod[ids[f"{label} Max"]] = conv(lo), conv(hi)
            mod[ids[f"{label} Falloff"]] = conv(fall)
        r = sp * 0.8
        for other in pmods:
            other.show_viewport = False
        target = per_layer[name]
        for _ in range(6):  # calibrate on the masked count (same instances per layer as ours)
            mod[ids["Distance"]] = r
            mod[ids["Density Max"]] = 8.0 / (r * r)
            ground.update_tag()
            got = _count(bpy, ground)
            if abs(got - target) < 0.03 * target:
                break
            r *= math.sqrt(got / target)
        print(f"Poisson {name}: Distance Min {r:.3f} m, {got:,} instances (ours {target:,})", flush=True)
        for other in pmods:
            other.show_viewport = True
        pmods.append(mod)
    n_p = _count(bpy, ground)
    rows.append(("Distribute Points on Faces (Poisson)", "off", n_p, _time_seed_edits(bpy, ground, pmods, repeats),
                 None))
    for mod in pmods:
        ids = _ids(ng)
        mod[ids["Use Frustum Culling"]] = True
        mod[ids["Use Distance Culling"]] = True
        mod[ids["Frustum Margin"]] = culling["margin"]
        mod[ids["Cull Distance"]] = culling["distance"]
    ground.update_tag()
    n_pc = _count(bpy, ground)
    rows.append(("Distribute Points on Faces (Poisson)", "frustum + 600 m", n_pc,
                 _time_seed_edits(bpy, ground, pmods, repeats), _time_camera_moves(bpy, cam, repeats)))
    return rows, per_layer


def main_ecosystem(quick=False):
    import bpy

    import os

    load0 = os.getloadavg()[0]
    rows, per_layer = run_ecosystem(bpy, repeats=3 if quick else 5)
    load1 = os.getloadavg()[0]
    lines = []
    for method, cull, n, t_seed, t_cam in rows:
        cam = "-" if t_cam is None else f"{t_cam * 1000:.0f} ms"
        lines.append(f"| {method} | {cull} | {n:,} | {t_seed * 1000:.0f} ms | {cam} |")
        print(lines[-1], flush=True)
    layers = ", ".join(f"{name} spacing {sp:g} m {masks} ({per_layer[name]:,} instances)"
                       for name, sp, masks in LAYERS)
    body = (
        "A 1 x 1 km terrain (250 x 250 grid, rolling hills 0-80 m) with three layers, each masked by slope "
        f"(degrees) and altitude (m) with falloffs: {layers}. Culling: the scene camera at a corner, 90 m "
        "up, lens 35 mm, looking across the terrain; frustum with a 2 m margin and a 600 m maximum distance. "
        "Blender's baseline: Distribute Points on Faces (Poisson Disk, Density Max = 8 / Distance Min^2) "
        "with Density Factor = the same masks (built from the scatter's own mask nodes) and the scatter's "
        "own culling nodes after it, Distance Min calibrated per layer to the same masked count (+-3 %). "
        "*seed edit*: `depsgraph.update()` after changing every layer's seed (the whole trees run); "
        "*camera move*: after moving the camera 5 m (only culled layers depend on it). Medians. "
        f"Load average (1 min) at start / end: {load0:.1f} / {load1:.1f} on 2 cores: above the core count "
        "other jobs shared the machine, and our (multi-threaded) times move most with it (two runs of this "
        "script on this machine gave 269 and 760 ms for ours without culling, 85 and 281 ms with; "
        "Blender's node 2.36 and 2.38 s).\n\n"
        "| method | culling | instances | seed edit | camera move |\n|---|---|---|---|---|\n"
        + "\n".join(lines) + "\n"
    )
    write_section("scatter-ecosystem", "Scatter ecosystem: masks and camera culling on a 1 km terrain",
                  ".venv/bin/python bench/scatter.py --ecosystem" + (" --quick" if quick else ""), body)
    return 0


def main(argv=None):
    import bpy

    args = argv or sys.argv[1:]
    if "--ecosystem" in args:
        return main_ecosystem("--quick" in args)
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
