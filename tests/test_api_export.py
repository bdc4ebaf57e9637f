# SPDX-License-Identifier: GPL-3.0-or-later
"""addon.api.export_scatter_transforms: evaluated instances -> rows (x, y, z, rotation, scale, id)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _instancer(bpy, pts, rot_z, scale, ids, name="pts"):
    """A vertex-only mesh whose geometry-nodes modifier puts a cube on every vertex, rotated about
    Z by attribute ``rz`` and scaled by ``sc``; ``id`` carries over to the instances."""
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(pts))
    me.vertices.foreach_set("co", np.asarray(pts, np.float32).ravel())
    for nm, kind, vals in (("rz", "FLOAT", rot_z), ("sc", "FLOAT", scale), ("id", "INT", ids)):
        a = me.attributes.new(nm, kind, "POINT")
        a.data.foreach_set("value", np.asarray(vals, np.float32 if kind == "FLOAT" else np.int32))
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    ng = bpy.data.node_groups.new("inst", "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    N = ng.nodes
    gin, gout = N.new("NodeGroupInput"), N.new("NodeGroupOutput")
    iop = N.new("GeometryNodeInstanceOnPoints")
    cube = N.new("GeometryNodeMeshCube")
    rz = N.new("GeometryNodeInputNamedAttribute")
    rz.data_type = "FLOAT"
    rz.inputs["Name"].default_value = "rz"
    sc = N.new("GeometryNodeInputNamedAttribute")
    sc.data_type = "FLOAT"
    sc.inputs["Name"].default_value = "sc"
    comb = N.new("ShaderNodeCombineXYZ")
    e2r = N.new("FunctionNodeEulerToRotation")
    L = ng.links
    L.new(gin.outputs["Geometry"], iop.inputs["Points"])
    L.new(cube.outputs["Mesh"], iop.inputs["Instance"])
    L.new(rz.outputs["Attribute"], comb.inputs["Z"])
    L.new(comb.outputs["Vector"], e2r.inputs["Euler"])
    L.new(e2r.outputs["Rotation"], iop.inputs["Rotation"])
    L.new(sc.outputs["Attribute"], iop.inputs["Scale"])
    L.new(iop.outputs["Instances"], gout.inputs["Geometry"])
    mod = ob.modifiers.new("instances", "NODES")
    mod.node_group = ng
    return ob, mod


def test_export_matches_the_instances_in_every_format(bpy_clean, tmp_path):
    bpy = bpy_clean
    from corner_tiles.addon import api
    rng = np.random.default_rng(1)
    n = 200
    pts = np.c_[rng.uniform(-5, 5, (n, 2)), rng.uniform(0, 1, n)]
    rz = rng.uniform(0, 2 * math.pi, n)
    sc = rng.uniform(0.5, 2.0, n)
    ids = rng.permutation(10 * n)[:n] + 7
    ob, mod = _instancer(bpy, pts, rz, sc, ids)
    ob.location = (100.0, -20.0, 3.0)
    ob.rotation_euler = (0.0, 0.0, math.pi / 2)
    rows = api.export_scatter_transforms(ob, tmp_path / "t.npy", modifier=mod)
    from corner_tiles.addon.export import EXPORT_DTYPE
    from corner_tiles.core import instances as ins
    assert rows.dtype == EXPORT_DTYPE and len(rows) == n
    # the row model of core.instances first, in its order; then the normal and the alignment
    assert rows.dtype.names[:len(ins.INSTANCE_DTYPE.names)] == ins.INSTANCE_DTYPE.names
    assert rows.dtype.names[len(ins.INSTANCE_DTYPE.names):] == ("nx", "ny", "nz", "alignment")
    order = np.argsort(rows["id"])
    ref = np.argsort(ids)
    # world space: object rotated 90 deg about Z, then moved
    wx = 100.0 - pts[:, 1].astype(np.float32)
    wy = -20.0 + pts[:, 0].astype(np.float32)
    np.testing.assert_array_equal(rows["id"][order], ids[ref])
    np.testing.assert_allclose(rows["x"][order], wx[ref], atol=1e-4)
    np.testing.assert_allclose(rows["y"][order], wy[ref], atol=1e-4)
    np.testing.assert_allclose(rows["z"][order], 3.0 + pts[ref, 2], atol=1e-4)
    dr = np.angle(np.exp(1j * (rows["rotation"][order] - (rz[ref] + math.pi / 2))))
    assert np.abs(dr).max() < 1e-4 and (rows["rotation"] >= 0).all() and (rows["rotation"] < 2 * math.pi).all()
    np.testing.assert_allclose(rows["scale"][order], sc[ref], rtol=1e-5)
    # the full orientation: here a turn about Z by rz + pi/2 (other instancers: no normal, alignment 0)
    q = ins.z_rotation_quaternion(rz[ref] + math.pi / 2)
    got = np.c_[rows["qw"], rows["qx"], rows["qy"], rows["qz"]][order]
    assert np.minimum(np.abs(got - q).max(1), np.abs(got + q).max(1)).max() < 1e-5
    assert (rows["alignment"] == 0).all() and (rows["nz"] == 1).all()

    assert np.array_equal(np.load(tmp_path / "t.npy"), rows)
    api.export_scatter_transforms(ob, tmp_path / "t.csv")
    with open(tmp_path / "t.csv", newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0] == list(rows.dtype.names)
    assert [float(r[0]) for r in table[1:]] == rows["x"].tolist()
    assert [int(r[9]) for r in table[1:]] == rows["id"].tolist()
    api.export_scatter_transforms(ob, tmp_path / "t.txt", format="json")
    doc = json.loads((tmp_path / "t.txt").read_text())
    assert doc["count"] == n and [r[9] for r in doc["instances"]] == rows["id"].tolist()


def test_export_of_one_modifier_and_of_nothing(bpy_clean, tmp_path):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.core.errors import CornerTilesError
    ob, mod = _instancer(bpy, [(0, 0, 0), (1, 0, 0)], [0, 0], [1, 1], [5, 6])
    mod.show_viewport = False
    assert len(api.export_scatter_transforms(ob)) == 0  # muted: nothing evaluated
    assert len(api.export_scatter_transforms(ob, modifier=mod)) == 2  # asked for: evaluated alone
    assert mod.show_viewport is False  # restored
    with pytest.raises(CornerTilesError, match="no modifier"):
        api.export_scatter_transforms(ob, modifier="nope")
    with pytest.raises(CornerTilesError, match="unknown export format"):
        api.export_scatter_transforms(ob, tmp_path / "t.xyz", modifier=mod)


def test_scatter_reexports_round_trip(bpy_clean, tmp_path):
    bpy = bpy_clean
    from corner_tiles.addon import api
    me = bpy.data.meshes.new("ground")
    me.from_pydata([(0, 0, 0), (8, 0, 0), (8, 8, 0), (0, 8, 0)], [], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("ground", me)
    bpy.context.scene.collection.objects.link(ground)
    rock = bpy.data.objects.new("rock", bpy.data.meshes.new("rock"))
    bpy.context.scene.collection.objects.link(rock)
    mod = api.add_scatter(ground, rock, spacing=0.5, seed=2)
    rows = api.export_scatter_transforms(ground, modifier=mod)
    assert len(rows) == api.scatter_instance_count(ground, mod) > 100
    assert (rows["x"] >= 0).all() and (rows["x"] < 8).all()
    assert len(np.unique(rows["id"])) == len(rows)  # the int64 ids of core.instances
    # the Blender scatter and the scene-distribution CLI place the same points (float32 in nodes)
    from scipy.spatial import cKDTree
    from corner_tiles.core.distribution import Distribution, Layer
    cli = Distribution([Layer("rocks", 0.5, 2)]).query(0, 0, 8, 8)
    assert len(cli) == len(rows)
    d, _ = cKDTree(np.c_[cli["x"], cli["y"]]).query(np.c_[rows["x"], rows["y"]])
    assert d.max() < 1e-5
    assert np.array_equal(np.sort(rows["id"]), np.sort(cli["id"]))  # and give them the same ids
    api.remove_scatter(ground, mod)
    assert len(ground.modifiers) == 0
