# SPDX-License-Identifier: GPL-3.0-or-later
"""NodeOps: core.tiling.formula built as Math nodes, evaluated by geometry nodes, equals numpy exactly."""

from __future__ import annotations

import numpy as np
import pytest

import corner_tiles.shader_nodes as sn
from corner_tiles.core.tiling import formula
from corner_tiles.shader_nodes.ops import NodeOps

pytestmark = pytest.mark.blender


def _grid_object(bpy, i, j):
    me = bpy.data.meshes.new("grid")
    co = np.stack([i.ravel() + 0.5, j.ravel() + 0.5, np.zeros(i.size)], 1)
    me.vertices.add(len(co))
    me.vertices.foreach_set("co", co.ravel())
    me.update()
    ob = bpy.data.objects.new("grid", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _evaluate(bpy, ob, build):
    """Run a geometry-node tree storing ``build(tree, i, j)`` as point attribute 'out'; read it."""
    ng = bpy.data.node_groups.new("eval", "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi = ng.nodes.new("NodeGroupInput")
    go = ng.nodes.new("NodeGroupOutput")
    pos = ng.nodes.new("GeometryNodeInputPosition")
    sep = ng.nodes.new("ShaderNodeSeparateXYZ")
    ng.links.new(pos.outputs[0], sep.inputs[0])
    floors = []
    for k in range(2):
        f = ng.nodes.new("ShaderNodeMath")
        f.operation = "FLOOR"
        ng.links.new(sep.outputs[k], f.inputs[0])
        floors.append(f.outputs[0])
    sock = build(ng, *floors)
    st = ng.nodes.new("GeometryNodeStoreNamedAttribute")
    st.data_type = "FLOAT"
    st.domain = "POINT"
    st.inputs["Name"].default_value = "out"
    ng.links.new(gi.outputs[0], st.inputs[0])
    ng.links.new(sock, st.inputs["Value"])
    ng.links.new(st.outputs[0], go.inputs[0])
    mod = ob.modifiers.new("eval", "NODES")
    mod.node_group = ng
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    attr = ev.data.attributes["out"]
    vals = np.zeros(len(attr.data), np.float32)
    attr.data.foreach_get("value", vals)
    ob.modifiers.remove(mod)
    return vals


@pytest.mark.parametrize("colors,mode,seed_kind", [
    (2, "stochastic", "socket"), (3, "stochastic", "constant"), (4, "deterministic", "socket"),
    (3, "deterministic", "constant"),
])
def test_geometry_nodes_tile_index_equals_numpy(bpy_clean, colors, mode, seed_kind):
    bpy = bpy_clean
    seed = 1_234_567 if seed_kind == "socket" else 99
    # 64 x 64 cells around (-20, -3000): negative coordinates, far from the origin
    i, j = np.meshgrid(np.arange(-52, 12), np.arange(-3032, -2968))
    ob = _grid_object(bpy, i, j)

    def build(tree, fi, fj):
        if seed_kind == "socket":
            v = tree.nodes.new("ShaderNodeValue")
            v.outputs[0].default_value = seed
            s = v.outputs[0]
        else:
            s = seed
        sock, _ = sn.build_tile_index_nodes(tree, fi, fj, colors, mode, s)
        return sock

    got = _evaluate(bpy, ob, build)
    want = sn.cell_tile_index(formula.NP, i.ravel(), j.ravel(), colors, mode, seed)
    assert got.shape == want.shape
    assert int(np.sum(got != want)) == 0
    assert len(np.unique(want)) > colors ** 4 // 2  # a real tiling, not a constant


def test_ops_fold_constants_and_share_subexpressions(bpy_clean):
    bpy = bpy_clean
    tree = bpy.data.node_groups.new("t", "ShaderNodeTree")
    src = tree.nodes.new("ShaderNodeValue").outputs[0]
    ops = NodeOps(tree)
    x = ops.input(src, -100, 100)
    assert ops.add(3, 4) == 7 and ops.mul(6, 7) == 42 and ops.mod(-7, 5) == 3 and ops.floordiv(-7, 5) == -2
    assert ops.mul(x, 1) is x and ops.add(x, 0) is x and ops.sub(x, 0) is x and ops.mul(0, x) == 0
    assert ops.mod(ops.mod(x, 7), 7) is not None and len(ops.nodes) == 1  # reduced input: no new node
    a = ops.add(x, 5)
    assert ops.add(x, 5) is a  # built once
    n_before = len(ops.nodes)
    assert ops.greater(ops.mod(x, 7), 6) == 0  # range analysis decides it
    assert len(ops.nodes) == n_before  # mod x 7 was already built
    # a constant seed folds the whole seed schedule: fewer nodes than a seed socket
    t1 = bpy.data.node_groups.new("a", "GeometryNodeTree")
    t2 = bpy.data.node_groups.new("b", "GeometryNodeTree")
    s1 = [t1.nodes.new("ShaderNodeValue").outputs[0] for _ in range(3)]
    s2 = [t2.nodes.new("ShaderNodeValue").outputs[0] for _ in range(3)]
    _, o1 = sn.build_tile_index_nodes(t1, s1[0], s1[1], 3, "stochastic", 5)
    _, o2 = sn.build_tile_index_nodes(t2, s2[0], s2[1], 3, "stochastic", s2[2])
    assert len(o1.nodes) < len(o2.nodes)
    # every Math node uses only the exact operations documented in ops
    ops_used = {n.operation for n in o2.nodes}
    assert ops_used <= {"ADD", "SUBTRACT", "MULTIPLY", "MULTIPLY_ADD", "WRAP", "FLOORED_MODULO", "FLOOR",
                        "GREATER_THAN", "DIVIDE"}


def test_code_digest_covers_the_building_code(bpy_clean):
    """The builder key of every reused group: a digest of core.tiling.formula, ops, builders and the
    files of the given building functions (same file, same key; another file, another key)."""
    from corner_tiles.shader_nodes import lattice_nodes, ops, tiling_group

    base = ops.code_digest()
    assert len(base) == 12 and int(base, 16) >= 0 and ops.code_digest() == base
    assert ops.code_digest(lattice_nodes) == ops.code_digest(lattice_nodes.build_tile_index_nodes) != base
    assert ops.code_digest(lattice_nodes, tiling_group) not in (base, ops.code_digest(lattice_nodes))
    assert ops.code_digest(ops.NodeOps) == ops.code_digest(ops.shared_group) == base  # ops.py is always in
