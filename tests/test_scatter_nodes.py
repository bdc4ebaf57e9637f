# SPDX-License-Identifier: GPL-3.0-or-later
"""Geometry-nodes scatter (addon/scatter.py): evaluated instances vs core.points.region, spacing,
density by rank, terrain projection, save/reload without the add-on, errors.

Real bpy, evaluated depsgraph. The node group is built once per module and saved in a template
.blend that every test opens (one build takes about a second: docs/benchmarks.md, "build time").
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytestmark = pytest.mark.blender

SPACING = 0.7
SEED = 3


@pytest.fixture(scope="module")
def template(bpy_module, tmp_path_factory):
    bpy = bpy_module
    from corner_tiles.addon import scatter_nodes as sn
    from corner_tiles.core.points.region import resolve_pointtiles

    bpy.ops.wm.read_factory_settings(use_empty=True)
    pt = resolve_pointtiles(None, None)
    for tiling in ("deterministic", "stochastic"):
        sn.ensure_scatter_group(pt, tiling).use_fake_user = True  # unused groups are not saved otherwise
    path = tmp_path_factory.mktemp("scatter") / "template.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return str(path)


@pytest.fixture
def scene(bpy_clean, template):
    bpy = bpy_clean
    bpy.ops.wm.open_mainfile(filepath=template)
    return bpy


def _plane(bpy, size=50.0, cuts=0, name="Ground"):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts + 1, y_subdivisions=cuts + 1, size=size) if cuts else \
        bpy.ops.mesh.primitive_plane_add(size=size)
    ob = bpy.context.active_object
    ob.name = name
    return ob


def _cube(bpy, name="Pebble"):
    bpy.ops.mesh.primitive_cube_add(size=0.05, location=(0, 0, -100))
    ob = bpy.context.active_object
    ob.name = name
    return ob


def _instances(bpy, ob, with_matrices=False):
    """World translations (n, 3) and attributes of the evaluated instances of ``ob`` (read the way
    every supported Blender can: ``shader_nodes.compat.evaluated_instances``)."""
    from corner_tiles.shader_nodes.compat import evaluated_instances

    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    m, attrs = evaluated_instances(ob, dg, ("ct_rank", "id", "ct_tile", "ct_id_a", "ct_id_b", "ct_id_k"))
    world = np.array(ob.matrix_world, np.float64)
    t = m[:, :3, 3] @ world[:3, :3].T + world[:3, 3]
    if with_matrices:
        return t, attrs, m
    return t, attrs


def _match(a, b, tol):
    """True iff a and b (n, 2) are the same points up to ``tol`` (one-to-one)."""
    from scipy.spatial import cKDTree

    if len(a) != len(b):
        return False, f"{len(a)} != {len(b)}"
    d, idx = cKDTree(b).query(a)
    ok = d.max() <= tol and len(np.unique(idx)) == len(a)
    return ok, f"max deviation {d.max():.3g}, unique {len(np.unique(idx))}/{len(a)}"


def test_world_mode_equals_region_query(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, scatter_instance_count
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles

    ob = _plane(bpy)
    mod = add_scatter(ob, _cube(bpy), spacing=SPACING, seed=SEED)
    t, attrs = _instances(bpy, ob)
    ref = points_in_region(resolve_pointtiles(None, None), -25, -25, 25, 25, SPACING, SEED, "deterministic")
    ok, msg = _match(t[:, :2], ref[:, :2], 1e-4)
    assert ok, msg
    assert np.abs(t[:, 2]).max() < 1e-5  # on the plane
    assert scatter_instance_count(ob, mod) == len(ref)
    # ranks and tile ids travel with the points
    from scipy.spatial import cKDTree
    _, idx = cKDTree(ref[:, :2]).query(t[:, :2])
    np.testing.assert_allclose(attrs["ct_rank"], ref[idx, 2], atol=1e-6)
    np.testing.assert_array_equal(attrs["ct_tile"], ref[idx, 3].astype(int))


def test_stochastic_tiling_and_moved_object(scene):
    """Another lattice mode, and world coordinates: a translated plane scatters its own footprint."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles

    ob = _plane(bpy, size=20.0)
    ob.location = (13.25, -4.5, 2.0)
    add_scatter(ob, _cube(bpy), spacing=0.5, seed=11, tiling="stochastic")
    t, _ = _instances(bpy, ob)
    ref = points_in_region(resolve_pointtiles(None, None), 3.25, -14.5, 23.25, 5.5, 0.5, 11, "stochastic")
    ok, msg = _match(t[:, :2], ref[:, :2], 1e-4)
    assert ok, msg
    assert np.abs(t[:, 2] - 2.0).max() < 1e-4


def test_spacing_beats_poisson_baseline_across_tile_borders(scene):
    bpy = scene
    from scipy.spatial import cKDTree

    from corner_tiles.addon.scatter import add_scatter
    from corner_tiles.core.points.measures import open_measures
    from corner_tiles.core.points.region import resolve_pointtiles, tile_side

    ob = _plane(bpy)
    add_scatter(ob, _cube(bpy), spacing=SPACING, seed=SEED)
    t, _ = _instances(bpy, ob)
    m = open_measures(t[:, :2], rect=(-25, -25, 25, 25))
    assert m["delta_min"] > 0.72 and m["delta_avg"] > 0.79, m
    # nearest neighbours in another lattice cell: the tile borders have no defects
    L = tile_side(resolve_pointtiles(None, None), SPACING)
    cell = np.floor(t[:, :2] / L).astype(int)
    d, j = cKDTree(t[:, :2]).query(t[:, :2], k=2)
    other = np.any(cell != cell[j[:, 1]], axis=1)
    inner = np.all(np.abs(t[:, :2]) < 25 - 2 * SPACING, axis=1)
    sel = other & inner
    assert sel.sum() > 300
    assert d[sel, 1].min() / m["d_max"] > 0.72


@pytest.mark.parametrize("rho", [0.5, 0.25])
def test_constant_density_by_rank(scene, rho):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter
    from corner_tiles.core.points.measures import open_measures

    ob = _plane(bpy)
    mod = add_scatter(ob, _cube(bpy), spacing=SPACING, seed=SEED)
    full_pts, _ = _instances(bpy, ob)
    ids = {it.name: it.identifier for it in mod.node_group.interface.items_tree if getattr(it, "in_out", "") == "INPUT"}
    mod[ids["Density"]] = rho
    ob.update_tag()
    t, attrs = _instances(bpy, ob)
    full = 50 * 50 * 2 / (math.sqrt(3) * SPACING ** 2)
    assert abs(len(t) - rho * full) < 0.05 * rho * full
    assert attrs["ct_rank"].max() < rho
    rect = (-25, -25, 25, 25)
    m = open_measures(t[:, :2], rect=rect)
    # thinned by rank, not at random: clearly better spaced than a random subset of the same size
    rnd = np.random.default_rng(0).choice(len(full_pts), len(t), replace=False)
    r = open_measures(full_pts[rnd, :2], rect=rect)
    print(f"density {rho}: kept {len(t)}, deltaX {m['delta_min']:.3f} avg {m['delta_avg']:.3f}; "
          f"random thinning {r['delta_min']:.3f} avg {r['delta_avg']:.3f}")
    assert m["delta_avg"] > r["delta_avg"] + 0.03, (m, r)
    # and the kept points are exactly core's density query
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles
    ref = points_in_region(resolve_pointtiles(None, None), -25, -25, 25, 25, SPACING, SEED, "deterministic",
                           density=lambda x, y: np.full_like(x, rho))
    ok, msg = _match(t[:, :2], ref[:, :2], 1e-4)
    assert ok, msg


def test_vertex_group_density_matches_core(scene):
    """A painted vertex group (weight linear in x per grid column) vs the same density callable in core."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles

    ob = _plane(bpy, cuts=9)  # 10 x 10 quads, columns every 5 m
    xs = np.linspace(-25, 25, 11)
    ws = np.where(xs < 0, 0.25, 0.5)  # 25 % west, 50 % east, a linear ramp in the middle column
    vg = ob.vertex_groups.new(name="paint")
    for v in ob.data.vertices:
        vg.add([v.index], float(np.interp(v.co.x, xs, ws)), "REPLACE")
    add_scatter(ob, _cube(bpy), spacing=SPACING, seed=SEED, density="paint")
    t, attrs = _instances(bpy, ob)
    ref = points_in_region(resolve_pointtiles(None, None), -25, -25, 25, 25, SPACING, SEED, "deterministic",
                           density=lambda x, y: np.interp(x, xs, ws))
    assert abs(len(t) - len(ref)) < 0.05 * len(ref)
    ok, msg = _match(t[:, :2], ref[:, :2], 1e-4)
    # float32 interpolation may flip a point whose rank equals its density to within rounding
    assert ok or abs(len(t) - len(ref)) <= 3, msg
    west = t[:, 0] < -5
    assert attrs["ct_rank"][west].max() < 0.25
    full = 50 * 50 * 2 / (math.sqrt(3) * SPACING ** 2)
    expect = full * (0.25 * 20 + 0.375 * 5 + 0.5 * 25) / 50
    assert abs(len(t) - expect) < 0.05 * expect


def test_density_image_matches_core(scene):
    """An image over the footprint (core's density_rect convention, nearest pixel) gives core's points."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles

    rng = np.random.default_rng(4)
    dens = rng.choice([0.0, 0.25, 0.5, 1.0], size=(6, 8))  # row 0 = north (core convention)
    img = bpy.data.images.new("dens", 8, 6, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    px = np.ones((6, 8, 4), np.float32)
    px[..., :3] = dens[::-1, :, None]  # Blender's pixel row 0 is the bottom (south) row
    img.pixels.foreach_set(px.ravel())
    ob = _plane(bpy)
    add_scatter(ob, _cube(bpy), spacing=SPACING, seed=SEED, density=img)
    t, _ = _instances(bpy, ob)
    ref = points_in_region(resolve_pointtiles(None, None), -25, -25, 25, 25, SPACING, SEED, "deterministic",
                           density=dens)
    ok, msg = _match(t[:, :2], ref[:, :2], 1e-4)
    assert ok, msg


def test_terrain_points_on_surface(scene):
    bpy = scene
    from mathutils.bvhtree import BVHTree

    from corner_tiles.addon.scatter import add_scatter

    import bmesh

    ob = _plane(bpy, size=30.0, cuts=40)
    me = ob.data
    co = np.zeros(3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    co[:, 2] = 2.0 * np.sin(co[:, 0] * 0.3) * np.cos(co[:, 1] * 0.2) + 0.05 * co[:, 0]
    me.vertices.foreach_set("co", co.ravel())
    bm = bmesh.new()  # triangles: the surface is the same for the raycast and the check below
    bm.from_mesh(me)
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    bm.to_mesh(me)
    bm.free()
    me.update()
    add_scatter(ob, _cube(bpy), spacing=0.5, seed=1, rotation="NONE", align=1.0)
    t, _, m = _instances(bpy, ob, with_matrices=True)
    assert len(t) > 2000
    bvh = BVHTree.FromPolygons([v.co[:] for v in ob.data.vertices], [p.vertices[:] for p in ob.data.polygons])
    hits = [bvh.find_nearest(p) for p in t]
    dist = np.array([h[3] for h in hits])
    assert dist.max() < 1e-3, dist.max()
    # aligned to the normal: each instance's local Z axis is the face normal under it
    z_axis = m[:, :3, 2]  # row-major: column 2 is the local Z axis
    normals = np.array([h[1][:] for h in hits])
    cos = np.einsum("ij,ij->i", z_axis / np.linalg.norm(z_axis, axis=1, keepdims=True), normals)
    assert cos.min() > 1 - 1e-4, cos.min()


def test_uv_mode_and_collection(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, remove_scatter, scatter_instance_count

    ob = _plane(bpy, size=10.0)
    coll = bpy.data.collections.new("Rocks")
    for k in range(3):
        c = _cube(bpy, f"Rock{k}")
        coll.objects.link(c)
    mod = add_scatter(ob, coll, spacing=0.02, seed=2, mode="UV", rotation="Z", scale_range=(0.5, 1.5))
    t, attrs = _instances(bpy, ob)
    expect = 2 / (math.sqrt(3) * 0.02 ** 2)  # the UV square holds the points
    assert abs(len(t) - expect) < 0.05 * expect
    assert np.abs(t[:, :2]).max() <= 5.0 + 1e-4 and np.abs(t[:, 2]).max() < 1e-4
    # exactly core's points over the UV box [0, 1)^2, mapped by the plane's UVs: world = 10 (uv - 1/2)
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles
    ref = points_in_region(resolve_pointtiles(None, None), 0, 0, 1, 1, 0.02, 2, "deterministic")
    ok, msg = _match(t[:, :2], 10.0 * (ref[:, :2] - 0.5), 1e-4)
    assert ok, msg
    # all three children are picked
    dg = bpy.context.evaluated_depsgraph_get()
    names = {inst.object.original.name for inst in dg.object_instances
             if inst.is_instance and inst.parent and inst.parent.original == ob}
    assert {"Rock0", "Rock1", "Rock2"} <= names
    assert scatter_instance_count(ob, mod) == len(t)
    ng = mod.node_group
    name = ng.name
    ng.use_fake_user = False  # (the template keeps it): now only this modifier uses the group
    for other in [g for g in bpy.data.node_groups if g.name.startswith("CT Scatter") and g != ng]:
        bpy.data.node_groups.remove(other)  # the template's stochastic group shares the point tiles
    remove_scatter(ob, mod)
    assert len(ob.modifiers) == 0
    # nothing left behind: the shared group and its point-tile object go with the last user
    assert name not in bpy.data.node_groups
    assert "CT Tile Index C2 deterministic" not in bpy.data.node_groups
    assert not any(o.name.startswith("CT Point Tiles") for o in bpy.data.objects)
    # nor the shared deterministic sub-formula groups (CT Lattice Field, CT Deterministic Color)
    from corner_tiles.shader_nodes.ops import SUBGROUP_KEY
    assert not [g.name for g in bpy.data.node_groups if SUBGROUP_KEY in g]


def test_stable_ids_under_density_edits(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter

    ob = _plane(bpy, size=20.0)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=5, rotation="NORMAL", scale_range=(0.5, 2.0))
    t1, a1 = _instances(bpy, ob)
    ids = {it.name: it.identifier for it in mod.node_group.interface.items_tree if getattr(it, "in_out", "") == "INPUT"}
    mod[ids["Density"]] = 0.5
    ob.update_tag()
    t2, a2 = _instances(bpy, ob)
    from corner_tiles.core.instances import ids_from_fields

    # the int64 ids of core.instances (from the three id fields) are unique on every version
    id1, id2 = (ids_from_fields(a["ct_id_a"], a["ct_id_b"], a["ct_id_k"]) for a in (a1, a2))
    assert len(np.unique(id1)) == len(t1)
    pos1 = {int(i): tuple(np.round(p, 5)) for i, p in zip(id1, t1)}
    assert all(pos1[int(i)] == tuple(np.round(p, 5)) for i, p in zip(id2, t2))


def test_apply_scatter_realizes(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, apply_scatter

    ob = _plane(bpy, size=5.0)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=0)
    t, _ = _instances(bpy, ob)
    out = apply_scatter(ob, mod)
    assert len(ob.modifiers) == 0
    assert len(out.data.vertices) == 8 * len(t)  # one cube per instance
    assert len(ob.data.vertices) == 4


def test_save_reload_without_addon(scene, tmp_path):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter

    ob = _plane(bpy, size=20.0)
    add_scatter(ob, _cube(bpy), spacing=0.4, seed=7, density=0.75)
    t, _ = _instances(bpy, ob)
    blend = tmp_path / "scatter.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "pts.npy"
    code = textwrap.dedent(f"""
        import sys, numpy as np, bpy
        assert 'corner_tiles' not in sys.modules
        bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
        dg = bpy.context.evaluated_depsgraph_get()
        ob = bpy.data.objects['Ground']
        t = [tuple(i.matrix_world.translation) for i in dg.object_instances
             if i.is_instance and i.parent and i.parent.original == ob]
        np.save({str(out)!r}, np.array(t))
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=str(tmp_path), timeout=120)
    t2 = np.load(out)
    ok, msg = _match(t2[:, :2], t[:, :2], 1e-5)
    assert ok, msg


def test_errors(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, estimate_count
    from corner_tiles.core.errors import CornerTilesError

    rock = _cube(bpy)
    me = bpy.data.meshes.new("verts")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [])
    loose = bpy.data.objects.new("Loose", me)
    bpy.context.scene.collection.objects.link(loose)
    with pytest.raises(CornerTilesError, match="no faces"):
        add_scatter(loose, rock)
    ground = _plane(bpy, size=10.0)
    ground.data.uv_layers.remove(ground.data.uv_layers[0])
    with pytest.raises(CornerTilesError, match="no UV map"):
        add_scatter(ground, rock, mode="UV")
    for bad in (0, -1.0, float("nan"), "x"):
        with pytest.raises(CornerTilesError, match="spacing"):
            add_scatter(ground, rock, spacing=bad)
    with pytest.raises(CornerTilesError, match="limit"):
        add_scatter(ground, rock, spacing=0.001)
    assert estimate_count(ground, 0.001) > 10_000_000
    with pytest.raises(CornerTilesError, match="vertex group"):
        add_scatter(ground, rock, density="nope")
    for kw in ({"align": 2.0}, {"align": "x"}, {"viewport_percent": -1}, {"rotation": "SPIN"},
               {"mode": "XY"}, {"seed": -1}, {"scale_range": (2, 1)}, {"density": 1.5}):
        with pytest.raises(CornerTilesError):
            add_scatter(ground, rock, **kw)
    with pytest.raises(CornerTilesError, match="itself"):
        add_scatter(ground, ground)
    with pytest.raises(CornerTilesError, match="lattice cells"), pytest.warns(RuntimeWarning, match="limit"):
        add_scatter(ground, rock, spacing=0.001, force=True)
    wall = _plane(bpy, size=4.0, name="Wall")
    wall.rotation_euler = (math.pi / 2, 0, 0)
    bpy.context.view_layer.update()
    with pytest.raises(CornerTilesError, match="zero area"):
        add_scatter(wall, rock)
    assert all(len(o.modifiers) == 0 for o in bpy.data.objects)


def test_live_edits_without_faces_or_uvs_do_not_fail(scene):
    """Deleting the faces (or the UVs in UV mode) after adding a scatter leaves no instances, no error."""
    bpy = scene
    import bmesh

    from corner_tiles.addon.scatter import add_scatter, scatter_instance_count

    ob = _plane(bpy, size=10.0)
    rock = _cube(bpy)
    world = add_scatter(ob, rock, spacing=0.5)
    uvmod = add_scatter(ob, rock, spacing=0.02, mode="UV")
    assert scatter_instance_count(ob, world) > 0 and scatter_instance_count(ob, uvmod) > 0
    ob.data.uv_layers.remove(ob.data.uv_layers[0])
    ob.data.update()
    assert scatter_instance_count(ob, uvmod) == 0
    bm = bmesh.new()
    bm.from_mesh(ob.data)
    bmesh.ops.delete(bm, geom=bm.faces[:], context="FACES_ONLY")
    bm.to_mesh(ob.data)
    bm.free()
    ob.data.update()
    assert scatter_instance_count(ob, world) == 0


def test_weighted_collection_pick(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, pick_order
    from corner_tiles.core.errors import CornerTilesError

    ob = _plane(bpy, size=40.0)
    coll = bpy.data.collections.new("Rocks")
    for name in ("rock10", "Rock2", "rock1"):
        coll.objects.link(_cube(bpy, name))
    assert [o.name for o in pick_order(coll)] == ["rock1", "Rock2", "rock10"]
    weights = {"rock1": 6.0, "Rock2": 3.0, "rock10": 1.0}
    add_scatter(ob, coll, spacing=0.5, seed=4, weights=weights)
    dg = bpy.context.evaluated_depsgraph_get()
    names = [inst.object.original.name for inst in dg.object_instances
             if inst.is_instance and inst.parent and inst.parent.original == ob]
    n = len(names)
    assert n > 5000
    for name, w in weights.items():
        share = names.count(name) / n
        assert abs(share - w / 10.0) < 0.02, (name, share)
    with pytest.raises(CornerTilesError, match="no object"):
        add_scatter(ob, coll, weights={"nope": 1.0})
    with pytest.raises(CornerTilesError, match="positive sum"):
        add_scatter(ob, coll, weights=[0, 0, 0])


def test_viewport_percent_thins_by_rank(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter

    ob = _plane(bpy, size=20.0)
    rock = _cube(bpy)
    add_scatter(ob, rock, spacing=0.4, seed=1)
    t_full, _ = _instances(bpy, ob)
    ob.modifiers.clear()
    add_scatter(ob, rock, spacing=0.4, seed=1, viewport_percent=30)
    t, attrs = _instances(bpy, ob)  # the view layer's depsgraph is a viewport depsgraph
    assert attrs["ct_rank"].max() < 0.3
    assert abs(len(t) - 0.3 * len(t_full)) < 0.05 * 0.3 * len(t_full)


def test_rotated_scaled_object_world_space(scene):
    """A tilted, rotated, non-uniformly scaled plane: the instances are core's points over its world
    XY box that lie over the plane, each on the plane, aligned to its world normal, at unit world scale."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, world_footprint
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles

    ob = _plane(bpy, size=10.0)
    ob.rotation_euler = (0.3, 0.0, 0.5)
    ob.scale = (2.0, 1.5, 1.0)
    ob.location = (3.0, 4.0, 5.0)
    bpy.context.view_layer.update()
    add_scatter(ob, _cube(bpy), spacing=0.3, seed=1, rotation="NONE", align=1.0)
    t, _ = _instances(bpy, ob)
    M = np.array(ob.matrix_world, np.float64)
    ref = points_in_region(resolve_pointtiles(None, None), *world_footprint(ob), 0.3, 1)
    uv = np.linalg.solve(M[:2, :2], (ref[:, :2] - M[:2, 3]).T).T  # local (u, v) under each point
    inside = np.all(np.abs(uv) <= 5.0, axis=1)
    ok, msg = _match(t[:, :2], ref[inside, :2], 1e-4)
    assert ok, msg
    normal = M[:3, :3] @ np.array([0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    assert np.abs((t - M[:3, 3]) @ normal).max() < 1e-4  # on the plane
    dg = bpy.context.evaluated_depsgraph_get()
    mats = [np.array(i.matrix_world) for i in dg.object_instances
            if i.is_instance and i.parent and i.parent.original == ob]
    z = np.array([m[:3, 2] / np.linalg.norm(m[:3, 2]) for m in mats])
    assert (z @ normal).min() > 1 - 1e-5
    assert np.allclose([np.linalg.norm(m[:3, 0]) for m in mats], 1.0, atol=1e-5)


def test_groups_with_another_builder_key_are_rebuilt(scene):
    """Scatter and tile-index groups carry the digest of the code that built them (schema.BUILDER_KEY):
    one with the running code's key is reused as it is; one with another key (an older file's int
    builder version, or other code) is built again in place, under its name."""
    bpy = scene
    from corner_tiles.addon import scatter_nodes as sn
    from corner_tiles.core.points.region import resolve_pointtiles
    from corner_tiles.shader_nodes import schema

    pt = resolve_pointtiles(None, None)
    ng = sn.ensure_scatter_group(pt, "deterministic")
    index_group = bpy.data.node_groups[sn.tile_index_group_name(pt.colors, "deterministic")]
    assert ng[schema.BUILDER_KEY] == sn.scatter_builder_key() and len(sn.scatter_builder_key()) == 12
    assert index_group[schema.BUILDER_KEY] == sn.tile_index_builder_key() != sn.scatter_builder_key()
    built = len(ng.nodes)
    marker = ng.nodes.new("NodeFrame").name
    assert sn.ensure_scatter_group(pt, "deterministic") == ng and marker in ng.nodes  # reused
    groups = sorted(g.name for g in bpy.data.node_groups)
    ng[schema.BUILDER_KEY] = 5  # as files saved before the digest carry it
    index_group[schema.BUILDER_KEY] = 5
    assert sn.ensure_scatter_group(pt, "deterministic") == ng
    assert marker not in ng.nodes and len(ng.nodes) == built
    assert ng[schema.BUILDER_KEY] == sn.scatter_builder_key()
    assert index_group[schema.BUILDER_KEY] == sn.tile_index_builder_key()
    assert sorted(g.name for g in bpy.data.node_groups) == groups  # rebuilt in place, no .001 copies
