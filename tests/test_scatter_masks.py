# SPDX-License-Identifier: GPL-3.0-or-later
"""Scatter masks, camera culling and viewport display (issue #17): real bpy, evaluated depsgraph.

Masks on analytic terrains (a parabolic trough of known slope, flat planes at known heights): the
masked instances are exactly the unmasked ones the mask allows (a hard range) or those whose rank is
below the mask value (a falloff), and a thinned set keeps its blue-noise spacing. Culling against
Blender's own camera projection at two frames of an animated camera; display modes in the viewport
and at render; a saved file evaluates the same without the add-on.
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


@pytest.fixture(scope="module")
def template(bpy_module, tmp_path_factory):
    bpy = bpy_module
    from corner_tiles.addon import scatter_nodes as sn
    from corner_tiles.core.points.region import resolve_pointtiles

    bpy.ops.wm.read_factory_settings(use_empty=True)
    sn.ensure_scatter_group(resolve_pointtiles(None, None), "deterministic").use_fake_user = True
    path = tmp_path_factory.mktemp("masks") / "template.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return str(path)


@pytest.fixture
def scene(bpy_clean, template):
    bpy_clean.ops.wm.open_mainfile(filepath=template)
    return bpy_clean


def _trough(bpy, size=40.0, cuts=80):
    """z = x^2 / 40 (flat faces): slope atan(|x| / 20) grows from 0 at x = 0 to 45 deg at |x| = 20."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=size)
    ob = bpy.context.active_object
    ob.name = "Trough"
    for v in ob.data.vertices:
        v.co.z = v.co.x ** 2 / 40.0
    ob.data.update()
    return ob


def _plane(bpy, size=30.0, name="Ground"):
    bpy.ops.mesh.primitive_plane_add(size=size)
    ob = bpy.context.active_object
    ob.name = name
    return ob


def _cube(bpy):
    bpy.ops.mesh.primitive_cube_add(size=0.05, location=(0, 0, -100))
    return bpy.context.active_object


def _read(bpy, ob):
    """(world positions (n, 3), world z axes (n, 3), scales (n,), {id, ct_rank, ct_mask})."""
    from corner_tiles.shader_nodes.compat import evaluated_instances

    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    m, attrs = evaluated_instances(ob, dg, ("id", "ct_rank", "ct_mask"))
    world = np.array(ob.matrix_world, np.float64)
    pos = m[:, :3, 3] @ world[:3, :3].T + world[:3, 3]
    z = m[:, :3, 2]
    scale = np.linalg.norm(z, axis=1)
    return pos, z / np.maximum(scale, 1e-12)[:, None], scale, attrs


def _kept(pos, kept_pos):
    """Which of the instances at ``pos`` are among those at ``kept_pos`` (by position: on Blender
    4.2 ids are 24-bit hashes, and a few of them repeat)."""
    from scipy.spatial import cKDTree

    if len(kept_pos) == 0:
        return np.zeros(len(pos), bool)
    d, _ = cKDTree(kept_pos).query(pos)
    return d < 1e-4


def _slope_deg(z_axes):
    return np.degrees(np.arccos(np.clip(z_axes[:, 2], -1, 1)))


def test_slope_mask_keeps_exactly_the_allowed_instances(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_layer_masks

    ob = _trough(bpy)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=2, rotation="NONE")
    pos, z, _, attrs = _read(bpy, ob)
    slope = _slope_deg(z)
    set_layer_masks(ob, mod, slope=(10.0, 30.0))
    pos2, z2, _, attrs2 = _read(bpy, ob)
    s2 = _slope_deg(z2)
    assert len(pos2) > 500
    assert s2.min() >= 10.0 - 1e-3 and s2.max() <= 30.0 + 1e-3
    expected = set(attrs["id"][(slope >= 10.0) & (slope <= 30.0)].tolist())
    assert set(attrs2["id"].tolist()) == expected
    # analytic: slope = atan(|x| / 20) on the faces (flat, 0.5 m wide)
    x = np.abs(pos2[:, 0])
    assert np.all(x > 20 * math.tan(math.radians(10)) - 0.5) and np.all(x < 20 * math.tan(math.radians(30)) + 0.5)


def test_altitude_facing_combine_and_attribute(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_layer_masks

    ob = _trough(bpy)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=4, rotation="NONE")
    pos, z, _, attrs = _read(bpy, ob)
    ids = attrs["id"]
    slope = _slope_deg(z)
    low_z = (pos[:, 2] >= 1.0) & (pos[:, 2] <= 4.0)
    set_layer_masks(ob, mod, altitude=(1.0, 4.0))
    p2, *_ , a2 = _read(bpy, ob)
    assert set(a2["id"].tolist()) == set(ids[low_z].tolist())
    assert p2[:, 2].min() >= 1.0 - 1e-4 and p2[:, 2].max() <= 4.0 + 1e-4
    # facing +X within 80 deg: the normals of the x < 0 flank lean towards +X
    angle = np.degrees(np.arccos(np.clip(z[:, 0], -1, 1)))
    set_layer_masks(ob, mod, facing=((1, 0, 0), 80.0))
    _, z3, _, a3 = _read(bpy, ob)
    assert set(a3["id"].tolist()) == set(ids[angle <= 80.0].tolist())
    assert np.all(np.degrees(np.arccos(np.clip(z3[:, 0], -1, 1))) <= 80.0 + 1e-3)
    steep = (slope >= 20.0) & (slope <= 90.0)
    for combine, want in (("MULTIPLY", steep & low_z), ("MIN", steep & low_z), ("MAX", steep | low_z)):
        set_layer_masks(ob, mod, combine=combine, slope=(20.0, 90.0), altitude=(1.0, 4.0))
        *_, a4 = _read(bpy, ob)
        assert set(a4["id"].tolist()) == set(ids[want].tolist()), combine
    # a vertex group as a mask: weight 1 for x > 0, 0 elsewhere
    vg = ob.vertex_groups.new(name="east")
    vg.add([v.index for v in ob.data.vertices if v.co.x > 0.01], 1.0, "REPLACE")
    set_layer_masks(ob, mod, attribute="east")
    p5, *_, a5 = _read(bpy, ob)
    assert len(p5) > 0.4 * len(pos) and p5[:, 0].min() > -0.5
    set_layer_masks(ob, mod)  # all off again: the unmasked set
    *_, a6 = _read(bpy, ob)
    assert np.array_equal(a6["id"], ids)


def test_falloff_thins_by_rank_and_stays_blue_noise(scene):
    """Altitude range [1, 2] with a falloff of 2 on a flat plane at z = 0: mask 0.5 everywhere; the
    kept points are those of rank < 0.5, their spacing that of rank thinning, well above random."""
    bpy = scene

    from corner_tiles.addon.scatter import add_scatter, set_layer_masks

    ob = _plane(bpy, size=40.0)
    spacing = 0.5
    mod = add_scatter(ob, _cube(bpy), spacing=spacing, seed=5)
    pos, _, _, attrs = _read(bpy, ob)
    set_layer_masks(ob, mod, altitude=(1.0, 2.0, 2.0), scale=1.0)
    p2, _, scale2, a2 = _read(bpy, ob)
    assert np.allclose(a2["ct_mask"], 0.5, atol=1e-6)
    assert set(a2["id"].tolist()) == set(attrs["id"][attrs["ct_rank"] < 0.5].tolist())
    assert np.allclose(scale2, 0.5, atol=1e-5)  # mask to scale 1: scale x mask

    from corner_tiles.core.points.measures import open_measures

    rect = (-20, -20, 20, 20)
    full = open_measures(pos[:, :2], rect=rect)
    kept = open_measures(p2[:, :2], rect=rect)
    rnd = np.random.default_rng(0).choice(len(pos), len(p2), replace=False)
    random = open_measures(pos[rnd, :2], rect=rect)
    print(f"mask 0.5: kept {len(p2)} of {len(pos)}; deltaX / avg: full {full['delta_min']:.3f} "
          f"{full['delta_avg']:.3f}, masked {kept['delta_min']:.3f} {kept['delta_avg']:.3f}, "
          f"random half {random['delta_min']:.3f} {random['delta_avg']:.3f}")
    assert full["delta_avg"] > 0.79
    # thinned by the mask through the rank: spaced like density thinning, better than a random half
    assert kept["delta_avg"] > random["delta_avg"] + 0.03 and kept["delta_min"] > 0.6
    # in metres: the kept points' nearest-neighbour distances grow with the thinning (rank order),
    # a random half keeps the unthinned ones (measured, kept / unthinned / random: mean 1.01 / 0.92 / 0.95
    # spacings, min 0.91 / 0.89 / 0.89)
    from scipy.spatial import cKDTree

    def nn(p):
        inner = np.all(np.abs(p[:, :2]) < 18.0, axis=1)
        return cKDTree(p[:, :2]).query(p[inner, :2], k=2)[0][:, 1] / spacing

    nn_full, nn_kept, nn_random = nn(pos), nn(p2), nn(pos[rnd])
    print(f"nearest neighbour / spacing, mean and min: unthinned {nn_full.mean():.3f} {nn_full.min():.3f}, "
          f"mask 0.5 {nn_kept.mean():.3f} {nn_kept.min():.3f}, "
          f"random half {nn_random.mean():.3f} {nn_random.min():.3f}")
    assert nn_kept.min() >= nn_full.min() and nn_kept.mean() > 1.05 * nn_full.mean()
    assert nn_kept.mean() > 1.04 * nn_random.mean()


def test_proximity_mask_to_a_curve(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_layer_masks

    ob = _plane(bpy, size=30.0)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=1)
    curve = bpy.data.curves.new("river", "CURVE")
    spline = curve.splines.new("POLY")
    spline.points.add(1)
    spline.points[0].co = (0.0, -20.0, 0.0, 1.0)
    spline.points[1].co = (0.0, 20.0, 0.0, 1.0)
    coll = bpy.data.collections.new("paths")
    bpy.context.scene.collection.children.link(coll)
    coll.objects.link(bpy.data.objects.new("river", curve))
    pos, _, _, attrs = _read(bpy, ob)
    set_layer_masks(ob, mod, proximity=(coll, 2.0, 5.0))
    p2, *_, a2 = _read(bpy, ob)
    d = np.abs(p2[:, 0])
    assert len(p2) > 100 and d.min() >= 2.0 - 1e-4 and d.max() <= 5.0 + 1e-4
    want = (np.abs(pos[:, 0]) >= 2.0) & (np.abs(pos[:, 0]) <= 5.0)
    assert set(a2["id"].tolist()) == set(attrs["id"][want].tolist())


def _camera(bpy, frames):
    """A camera looking straight down from 20 m, keyed at the given {frame: (x, y)}."""
    data = bpy.data.cameras.new("cam")
    data.lens = 50.0
    cam = bpy.data.objects.new("cam", data)
    bpy.context.scene.collection.objects.link(cam)
    for f, (x, y) in frames.items():
        cam.location = (x, y, 20.0)
        cam.keyframe_insert("location", frame=f)
    return cam


def _ndc(bpy, cam, points):
    scene = bpy.context.scene
    dg = bpy.context.evaluated_depsgraph_get()
    P = np.array(cam.calc_matrix_camera(dg, x=scene.render.resolution_x, y=scene.render.resolution_y,
                                        scale_x=scene.render.pixel_aspect_x, scale_y=scene.render.pixel_aspect_y))
    V = np.linalg.inv(np.array(cam.matrix_world))
    h = np.c_[points, np.ones(len(points))] @ (P @ V).T
    return h[:, :2] / h[:, 3:4]


def test_frustum_and_distance_culling_follow_an_animated_camera(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_culling

    ob = _plane(bpy, size=60.0)
    mod = add_scatter(ob, _cube(bpy), spacing=0.8, seed=2)
    pos, _, _, attrs = _read(bpy, ob)
    cam = _camera(bpy, {1: (-15.0, 0.0), 11: (15.0, 5.0)})
    bpy.context.scene.camera = cam
    set_culling(ob, mod, frustum=True)
    seen = []
    for frame in (1, 11):
        bpy.context.scene.frame_set(frame)
        p2, *_, a2 = _read(bpy, ob)
        ndc = _ndc(bpy, cam, pos)
        inside = np.all(np.abs(ndc) <= 1.0, axis=1)
        near_edge = np.any(np.abs(np.abs(ndc) - 1.0) < 1e-4, axis=1)
        got = _kept(pos, p2)
        assert np.array_equal(got[~near_edge], inside[~near_edge]), frame
        assert 0 < len(p2) < 0.5 * len(pos)
        seen.append(set(map(tuple, np.round(p2[:, :2], 3).tolist())))
    assert seen[0] != seen[1] and not (seen[0] & seen[1])  # the camera moved: other instances
    # a margin of 2 m keeps more, all within 2 m (sideways at their depth) of the view
    set_culling(ob, mod, frustum=True, margin=2.0)
    p3, *_ = _read(bpy, ob)
    assert len(p3) > len(seen[1])
    set_culling(ob, mod, frustum=True, margin_fraction=0.5)
    p4, *_ = _read(bpy, ob)
    assert np.all(np.abs(_ndc(bpy, cam, p4)) <= 1.5 + 1e-4)
    # distance culling from the camera at (15, 5, 20)
    set_culling(ob, mod, distance=25.0)
    p5, *_, a5 = _read(bpy, ob)
    dist = np.linalg.norm(pos - np.array(cam.matrix_world.translation), axis=1)
    assert set(a5["id"].tolist()) == set(attrs["id"][dist <= 25.0].tolist())
    # a chosen camera, and a scene without camera (nothing culled)
    bpy.context.scene.camera = None
    p6, *_ = _read(bpy, ob)
    assert len(p6) == len(pos)
    set_culling(ob, mod, distance=25.0, camera=cam)
    p7, *_ = _read(bpy, ob)
    assert len(p7) == len(p5)


def test_display_modes_viewport_and_render(scene, tmp_path):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_display
    from corner_tiles.shader_nodes.compat import evaluated_instance_count, evaluated_point_count

    ob = _plane(bpy, size=8.0)
    rock = _cube(bpy)
    rock.scale = (4.0, 4.0, 4.0)
    mod = add_scatter(ob, rock, spacing=0.6, seed=3, keep_surface=False)
    dg = bpy.context.evaluated_depsgraph_get()
    n = evaluated_instance_count(ob, dg)
    proxy = bpy.data.objects.new("proxy", bpy.data.meshes.new("proxy"))
    for mode, kw in (("BOUNDS", {}), ("PROXY", {"proxy": proxy})):
        set_display(ob, mod, mode, **kw)
        dg.update()
        assert evaluated_instance_count(ob, dg) == n, mode
    set_display(ob, mod, "POINTS")
    dg.update()
    assert evaluated_instance_count(ob, dg) == 0  # the points, no instances
    assert evaluated_point_count(ob, dg) == n
    # render: a top view of emissive cubes; POINTS in the viewport renders exactly like FULL
    scene_ = bpy.context.scene
    data = bpy.data.cameras.new("top")
    data.type = "ORTHO"
    data.ortho_scale = 9.0
    cam = bpy.data.objects.new("top", data)
    cam.location = (0, 0, 10)
    scene_.collection.objects.link(cam)
    scene_.camera = cam
    scene_.render.engine = "CYCLES"
    scene_.cycles.device = "CPU"
    scene_.cycles.samples = 1
    scene_.cycles.use_denoising = False
    scene_.render.resolution_x = scene_.render.resolution_y = 64
    from corner_tiles.shader_nodes.compat import new_material

    mat = new_material("glow")
    emit = mat.node_tree.nodes.new("ShaderNodeEmission")
    mat.node_tree.links.new(emit.outputs[0], mat.node_tree.nodes["Material Output"].inputs[0])
    rock.data.materials.append(mat)

    def render(name):
        scene_.render.filepath = str(tmp_path / name)
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(str(tmp_path / name) + ".png")
        px = np.array(img.pixels[:])
        bpy.data.images.remove(img)
        return px

    points = render("points")
    set_display(ob, mod, "FULL")
    full = render("full")
    assert full.mean() > 0.05 and np.array_equal(points, full)


def test_saved_file_evaluates_the_same_without_the_addon(scene, tmp_path):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter

    ob = _trough(bpy)
    cam = _camera(bpy, {1: (-10.0, 0.0), 11: (10.0, 0.0)})
    bpy.context.scene.camera = cam
    add_scatter(ob, _cube(bpy), spacing=0.5, seed=6, masks={"slope": (5.0, 40.0, 5.0), "scale": 0.5},
                culling={"frustum": True, "margin": 1.0}, display={"mode": "BOUNDS"})
    frames = {}
    for f in (1, 11):
        bpy.context.scene.frame_set(f)
        frames[f] = _read(bpy, ob)[0]
        assert len(frames[f]) > 50
    blend = tmp_path / "masks.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "pts.npz"
    code = textwrap.dedent(f"""
        import sys, numpy as np, bpy
        assert 'corner_tiles' not in sys.modules
        bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
        res = {{}}
        for f in (1, 11):
            bpy.context.scene.frame_set(f)
            dg = bpy.context.evaluated_depsgraph_get()
            ob = bpy.data.objects['Trough']
            res[str(f)] = np.array([tuple(i.matrix_world.translation) for i in dg.object_instances
                                    if i.is_instance and i.parent and i.parent.original == ob])
        np.savez({str(out)!r}, **res)
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=str(tmp_path), timeout=120)
    got = np.load(out)
    for f in (1, 11):
        a = np.array(sorted(map(tuple, np.round(frames[f], 4))))
        b = np.array(sorted(map(tuple, np.round(got[str(f)], 4))))
        assert a.shape == b.shape and np.allclose(a, b, atol=1e-3), f


def test_option_errors_name_the_value(scene):
    bpy = scene
    from corner_tiles.addon.scatter import CornerTilesError, add_scatter, set_culling, set_display, set_layer_masks

    ob = _plane(bpy)
    rock = _cube(bpy)
    mod = add_scatter(ob, rock, spacing=1.0)
    cases = [
        (lambda: set_layer_masks(ob, mod, slope=(30, 10)), r"slope range.*\(30, 10\)"),
        (lambda: set_layer_masks(ob, mod, slope="steep"), "slope range.*'steep'"),
        (lambda: set_layer_masks(ob, mod, combine="avg"), "mask combine 'AVG'"),
        (lambda: set_layer_masks(ob, mod, facing=((0, 0, 0), 10)), "non-zero"),
        (lambda: set_layer_masks(ob, mod, proximity=("paths", 0, 1)), "collection.*'paths'"),
        (lambda: set_layer_masks(ob, mod, attribute="nope"), "'nope'"),
        (lambda: set_layer_masks(ob, mod, scale=2), "mask scale.*2"),
        (lambda: set_culling(ob, mod, camera=rock), "camera.*'Cube'"),
        (lambda: set_culling(ob, mod, distance=-1), "cull distance.*-1"),
        (lambda: set_display(ob, mod, "WIRE"), "display 'WIRE'"),
        (lambda: set_display(ob, mod, "PROXY"), "proxy object"),
        (lambda: add_scatter(ob, rock, masks={"slop": (1, 2)}), "slop"),
        (lambda: add_scatter(ob, rock, culling=[1]), "culling must be a dict"),
    ]
    n_mods = len(ob.modifiers)
    for fn, pattern in cases:
        with pytest.raises(CornerTilesError, match=pattern):
            fn()
    assert len(ob.modifiers) == n_mods


def test_culled_render_equals_the_full_render_at_two_frames(scene, tmp_path):
    """Frustum culling with a margin of the instance size removes only what the camera cannot see:
    the render of an animated camera at two frames is the same pixels with and without culling,
    while the culled scatter holds far fewer instances."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_culling
    from corner_tiles.shader_nodes.compat import evaluated_instance_count, new_material

    ob = _plane(bpy, size=80.0)
    bpy.ops.mesh.primitive_cube_add(size=0.3, location=(0, 0, -100))
    rock = bpy.context.active_object
    mat = new_material("glow")
    emit = mat.node_tree.nodes.new("ShaderNodeEmission")
    mat.node_tree.links.new(emit.outputs[0], mat.node_tree.nodes["Material Output"].inputs[0])
    rock.data.materials.append(mat)
    mod = add_scatter(ob, rock, spacing=1.0, seed=8, keep_surface=False)
    cam = _camera(bpy, {})
    cam.rotation_euler = (0.6, 0.0, 0.4)  # an oblique view: the frustum is not a rectangle on the ground
    for f, xyz in ((1, (-20.0, -10.0, 8.0)), (11, (20.0, 15.0, 8.0))):
        cam.location = xyz
        cam.keyframe_insert("location", frame=f)
    sc = bpy.context.scene
    sc.camera = cam
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 1
    sc.cycles.use_denoising = False
    sc.render.resolution_x, sc.render.resolution_y = 96, 64

    def render(name):
        sc.render.filepath = str(tmp_path / name)
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(str(tmp_path / name) + ".png")
        px = np.array(img.pixels[:])
        bpy.data.images.remove(img)
        return px

    dg = bpy.context.evaluated_depsgraph_get()
    full = {}
    n_full = evaluated_instance_count(ob, dg)
    for f in (1, 11):
        sc.frame_set(f)
        full[f] = render(f"full{f}")
    set_culling(ob, mod, frustum=True, margin=0.5)
    for f in (1, 11):
        sc.frame_set(f)
        dg.update()
        n = evaluated_instance_count(ob, dg)
        assert 0 < n < 0.6 * n_full, (f, n, n_full)
        culled = render(f"culled{f}")
        assert full[f].mean() > 0.01 and np.array_equal(culled, full[f]), f
    assert not np.array_equal(full[1], full[11])


def test_culling_on_a_terrain_equals_the_projection_test(scene):
    """On a terrain with relief (where the test before the raycast only sees a vertical segment per
    point) the culled set is exactly the instances Blender's projection puts in view, plus those
    within the margin, and distance culling is the 3-D distance."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, set_culling

    ob = _trough(bpy)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=9)
    pos, *_, attrs = _read(bpy, ob)
    cam = _camera(bpy, {1: (-5.0, -30.0)})
    cam.location.z = 6.0
    cam.rotation_euler = (math.radians(70), 0.0, math.radians(-10))
    bpy.context.scene.camera = cam
    set_culling(ob, mod, frustum=True, distance=30.0)
    p2, *_, a2 = _read(bpy, ob)
    ndc = _ndc(bpy, cam, pos)
    h = np.c_[pos, np.ones(len(pos))] @ np.linalg.inv(np.array(cam.matrix_world)).T
    dist = np.linalg.norm(pos - np.array(cam.matrix_world.translation), axis=1)
    want = (h[:, 2] < 0) & np.all(np.abs(ndc) <= 1.0, axis=1) & (dist <= 30.0)
    edge = np.any(np.abs(np.abs(ndc) - 1.0) < 1e-4, axis=1) | (np.abs(dist - 30.0) < 1e-4)
    got = _kept(pos, p2)
    assert 100 < want.sum() < 0.5 * len(pos)
    assert np.array_equal(got[~edge], want[~edge])


def test_camera_drivers_only_where_geometry_nodes_cannot_read_the_camera(scene):
    """Blender 4.5+: culling reads Camera Info, no drivers. 4.2 (no Camera Info node): six drivers
    with simple expressions (evaluated without Python) feed the projection, removed with culling."""
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, remove_scatter, set_culling
    from corner_tiles.shader_nodes.compat import has_camera_info

    ob = _plane(bpy)
    mod = add_scatter(ob, _cube(bpy), spacing=1.0)
    cam = _camera(bpy, {1: (0.0, 0.0)})
    bpy.context.scene.camera = cam

    def drivers():
        ad = ob.animation_data
        return [] if ad is None else [d for d in ad.drivers if d.data_path.startswith(f'modifiers["{mod.name}"]')]

    set_culling(ob, mod, frustum=True)
    if has_camera_info():
        assert drivers() == []
    else:
        ds = drivers()
        assert len(ds) == 6 and all(d.driver.is_simple_expression and d.driver.is_valid for d in ds)
    set_culling(ob, mod, frustum=True, camera=cam)
    assert len(drivers()) == (0 if has_camera_info() else 6)
    set_culling(ob, mod)
    assert drivers() == []
    set_culling(ob, mod, distance=10.0)
    name = mod.name
    remove_scatter(ob, mod)
    ad = ob.animation_data
    assert ad is None or not [d for d in ad.drivers if d.data_path.startswith(f'modifiers["{name}"]')]


def test_apply_realizes_full_instances_whatever_the_display(scene):
    bpy = scene
    from corner_tiles.addon.scatter import add_scatter, apply_scatter, scatter_instance_count, set_display

    ob = _plane(bpy, size=6.0)
    mod = add_scatter(ob, _cube(bpy), spacing=0.5, seed=1, masks={"altitude": (1.0, 2.0, 2.0)})
    n = scatter_instance_count(ob, mod)
    set_display(ob, mod, "POINTS")
    out = apply_scatter(ob, mod)
    assert 0 < n and len(out.data.vertices) == 8 * n  # one cube per (masked) instance
