# SPDX-License-Identifier: GPL-3.0-or-later
"""One instance = one transform (issue #16): the geometry-nodes scatter against core.instances and
the CLI (core.distribution), instance by instance.

Ids exact (the int64 id rebuilt from the three INT attributes), positions within float32 rounding,
rotation and scale within 1e-6 of core.instances' numpy values, the orientation quaternion (tilt to
the normal by the alignment factor, each rotation mode) within 1e-6, uniform and weighted collection
picks equal to ``core.instances.picks`` / ``weighted_picks``; the export writes the full instances
while the layer is displayed as points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _ground(bpy, half=10.0, tilt=0.0):
    me = bpy.data.meshes.new("ground")
    me.from_pydata([(-half, -half, 0), (half, -half, 0), (half, half, 0), (-half, half, 0)], [], [(0, 1, 2, 3)])
    ob = bpy.data.objects.new("ground", me)
    ob.rotation_euler = (tilt, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.update()
    return ob


def _rock(bpy, name="rock"):
    ob = bpy.data.objects.new(name, bpy.data.meshes.new(name))
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _by_id(rows):
    return rows[np.argsort(rows["id"], kind="stable")]


def _quat(rows):
    return np.c_[rows["qw"], rows["qx"], rows["qy"], rows["qz"]]


def _quat_error(a, b):
    return np.minimum(np.abs(a - b).max(axis=1), np.abs(a + b).max(axis=1)).max()


def test_flat_plane_matches_the_cli_instance_by_instance(bpy_clean):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.core import instances as ins
    from corner_tiles.core.distribution import Distribution, Layer

    ground = _ground(bpy)
    mod = api.add_scatter(ground, _rock(bpy), spacing=0.5, seed=3, scale_range=(0.5, 2.0))
    rows = _by_id(api.export_scatter_transforms(ground, modifier=mod))
    cli = _by_id(Distribution([Layer("rocks", 0.5, 3)]).query(-10, -10, 10, 10))
    assert len(rows) == len(cli) > 1500
    assert np.array_equal(rows["id"], cli["id"])  # exact int64 ids
    assert np.abs(rows["x"] - cli["x"]).max() < 2e-6 and np.abs(rows["y"] - cli["y"]).max() < 2e-6  # float32
    assert np.abs(rows["z"]).max() < 1e-6
    # the CLI's own rows carry the same model values (rotation about Z; quaternion where it writes one)
    assert np.abs(rows["rotation"] - cli["rotation"]).max() < 1e-6
    if "qw" in cli.dtype.names:
        assert _quat_error(_quat(rows), _quat(cli)) < 1e-6
    want_rot = ins.rotations(rows["id"], 3)
    want_scale = ins.scales(rows["id"], 3, (0.5, 2.0))
    assert np.abs(rows["rotation"] - want_rot).max() < 1e-6
    assert np.abs(rows["scale"] - want_scale).max() < 1e-6
    model = ins.instances(rows["id"], 3, rows["x"], rows["y"], rows["z"], scale_range=(0.5, 2.0),
                          normals=np.c_[rows["nx"], rows["ny"], rows["nz"]], alignment=rows["alignment"])
    assert _quat_error(_quat(rows), _quat(model)) < 1e-6
    # the same instances as the export's own dtype rows of the model
    for name in ("rotation", "scale"):
        assert np.abs(rows[name] - model[name]).max() < 1e-6


@pytest.mark.parametrize("mode,spin", [("NORMAL", "normal"), ("Z", "up"), ("NONE", "none")])
def test_slope_orientation_matches_the_model(bpy_clean, mode, spin):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.core import instances as ins

    ground = _ground(bpy, half=6.0, tilt=math.radians(25.0))
    mod = api.add_scatter(ground, _rock(bpy), spacing=0.6, seed=11, rotation=mode, align=0.7,
                          scale_range=(0.8, 1.3))
    rows = api.export_scatter_transforms(ground, modifier=mod)
    assert len(rows) > 200
    normal = np.array([0.0, -math.sin(math.radians(25.0)), math.cos(math.radians(25.0))])
    n = np.c_[rows["nx"], rows["ny"], rows["nz"]]
    assert np.abs(n - normal).max() < 1e-5 and np.allclose(rows["alignment"], 0.7, atol=1e-7)
    rotation = ins.rotations(rows["id"], 11)
    assert np.abs(rows["rotation"] - rotation).max() < 1e-6
    q = ins.orientation(rotation, np.broadcast_to(normal, (len(rows), 3)), 0.7, spin)
    assert _quat_error(_quat(rows), q) < 1e-6
    assert np.abs(rows["scale"] - ins.scales(rows["id"], 11, (0.8, 1.3))).max() < 1e-6


def _picked_names(bpy, ob, rows):
    """The object name of each exported row (matched by position to the depsgraph's instances)."""
    from scipy.spatial import cKDTree

    dg = bpy.context.evaluated_depsgraph_get()
    names, pos = [], []
    for inst in dg.object_instances:
        if inst.is_instance and inst.parent and inst.parent.original == ob:
            names.append(inst.object.original.name)
            pos.append(tuple(inst.matrix_world.translation))
    d, idx = cKDTree(np.asarray(pos)).query(np.c_[rows["x"], rows["y"], rows["z"]])
    assert len(pos) == len(rows) and d.max() < 1e-5
    return np.asarray(names)[idx]


@pytest.mark.parametrize("weights", [None, {"rock1": 6.0, "rock2": 3.0, "rock3": 1.0}])
def test_collection_picks_are_the_models(bpy_clean, weights):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.addon.scatter import pick_order
    from corner_tiles.core import instances as ins

    ground = _ground(bpy, half=8.0)
    coll = bpy.data.collections.new("Rocks")
    for name in ("rock3", "rock1", "rock2"):
        coll.objects.link(_rock(bpy, name))
    order = [o.name for o in pick_order(coll)]
    mod = api.add_scatter(ground, coll, spacing=0.4, seed=5, weights=weights)
    rows = api.export_scatter_transforms(ground, modifier=mod)
    got = _picked_names(bpy, ground, rows)
    if weights is None:
        want = ins.picks(rows["id"], 5, len(order))
    else:
        want = ins.weighted_picks(rows["id"], 5, [weights[n] for n in order])
    assert np.array_equal(got, np.asarray(order)[want])


def test_export_of_a_layer_displayed_as_points_is_the_full_instances(bpy_clean):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.addon.scatter import set_display

    ground = _ground(bpy, half=5.0)
    mod = api.add_scatter(ground, _rock(bpy), spacing=0.5, seed=1)
    full = api.export_scatter_transforms(ground, modifier=mod)
    for mode in ("POINTS", "BOUNDS"):
        set_display(ground, mod, mode)
        shown = api.export_scatter_transforms(ground, modifier=mod)
        assert len(shown) == len(full) > 300
        assert np.array_equal(shown, full)
        assert api.export_scatter_transforms(ground)["id"].tolist() == full["id"].tolist()  # all modifiers too
    ident = {it.name: it.identifier for it in mod.node_group.interface.items_tree
             if getattr(it, "in_out", "") == "INPUT"}["Display"]
    assert mod[ident] == 1  # the display is restored (BOUNDS)
