# SPDX-License-Identifier: GPL-3.0-or-later
"""Faster node-group builds: shared sub-formula groups and constant folding compute the same values.

The deterministic lattice math is built as Group nodes of two shared groups (``CT Lattice Field``,
``CT Deterministic Color C<C>``) instead of ~670 inline Math nodes. Checked here: the groups equal
core.tiling.formula on numpy for every input (geometry-nodes evaluation over a grid of integers, offsets
and fields varying per point), the trees are much smaller than the inline build, groups are
reused and removed with their last user, and a saved .blend renders the same without the add-on.
"""

from __future__ import annotations

import json
from functools import partial

import numpy as np
import pytest

import corner_tiles.shader_nodes as sn
from corner_tiles.core.tiling import formula
from corner_tiles.shader_nodes import lattice_nodes
from corner_tiles.shader_nodes.ops import SUBGROUP_INFO, SUBGROUP_KEY, NodeOps, nested_groups

pytestmark = pytest.mark.blender

P = formula.P


def _points(bpy, attrs: dict):
    """A vertex-only object with one float point attribute per entry of ``attrs``."""
    n = len(next(iter(attrs.values())))
    me = bpy.data.meshes.new("pts")
    me.vertices.add(n)
    for name, vals in attrs.items():
        a = me.attributes.new(name, "FLOAT", "POINT")
        a.data.foreach_set("value", np.asarray(vals, np.float32))
    me.update()
    ob = bpy.data.objects.new("pts", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _evaluate(bpy, ob, names, build, outputs):
    """Geometry nodes: read the named attributes, ``build(ops, values) -> [value]``, store, read back."""
    ng = bpy.data.node_groups.new("eval", "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    socks = []
    for name in names:
        na = ng.nodes.new("GeometryNodeInputNamedAttribute")
        na.data_type = "FLOAT"
        na.inputs["Name"].default_value = name
        socks.append(na.outputs["Attribute"])
    ops = NodeOps(ng)
    results = build(ops, socks)
    geo = gi.outputs[0]
    for k, v in enumerate(results):
        st = ng.nodes.new("GeometryNodeStoreNamedAttribute")
        st.data_type, st.domain = "FLOAT", "POINT"
        st.inputs["Name"].default_value = f"out{k}"
        ng.links.new(geo, st.inputs[0])
        ng.links.new(ops.socket(v), st.inputs["Value"])
        geo = st.outputs[0]
    ng.links.new(geo, go.inputs[0])
    ops.finish()
    mod = ob.modifiers.new("eval", "NODES")
    mod.node_group = ng
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    out = []
    for k in range(outputs):
        attr = ev.data.attributes[f"out{k}"]
        vals = np.zeros(len(attr.data), np.float32)
        attr.data.foreach_get("value", vals)
        out.append(vals)
    ob.modifiers.remove(mod)
    return out, ops


def test_shared_groups_equal_numpy_on_varying_inputs(bpy_clean):
    """The field group over lattice points up to the coordinate limit and any offsets, and the color
    group over any field stencil, give exactly what core.tiling.formula gives on int64."""
    bpy = bpy_clean
    rng = np.random.default_rng(5)
    n = 4096
    lim = lattice_nodes.COORD_LIMIT_NODES
    i = np.concatenate([rng.integers(-lim - 1, lim + 3, n - 8), [-lim - 1, lim + 2, 0, -1, P, -P, 2 * P - 1, 7]])
    j = np.concatenate([rng.integers(-lim - 1, lim + 3, n - 8), [lim + 2, -lim - 1, -1, 0, -P, P, 5, 2 * P]])
    offs = rng.integers(0, P, (3, n))
    offs[:, :3] = [[0, P - 1, 0], [P - 1, 0, 0], [0, 0, P - 1]]
    ob = _points(bpy, {"i": i, "j": j, "o0": offs[0], "o1": offs[1], "o2": offs[2]})

    # the field group (as the builder declares it): fresh i, j, offsets per point
    def field(ops, s):
        vi, vj = (ops.mod(ops.input(x, -lim - 1, lim + 2), P) for x in s[:2])
        vo = [ops.input(x, 0, P - 1) for x in s[2:]]
        ins = [("i mod P", vi, 0, P - 1), ("j mod P", vj, 0, P - 1)]
        ins += [(f"offset {k}", o, 0, P - 1) for k, o in enumerate(vo)]
        return ops.group(lattice_nodes.FIELD_GROUP, lattice_nodes._field, ins, ["a", "b"])

    (a, b), ops = _evaluate(bpy, ob, ["i", "j", "o0", "o1", "o2"], field, 2)
    wa, wb = formula.deterministic_field(formula.NP, i, j, tuple(offs))
    assert len(ops.groups) == 1 and len(ops.nodes) == 2  # i mod P, j mod P and one Group node
    assert int(np.sum(a != wa)) == 0 and int(np.sum(b != wb)) == 0
    assert len(np.unique(wa)) == 45 and len(np.unique(wb)) == 45  # every field value occurs

    # the color group, C = 3: independent random fields anywhere in the range the field group gives
    out_group = ops.groups[0].node_tree
    field_range = tuple(json.loads(out_group[SUBGROUP_INFO])["ranges"][0])
    nf = 2 * (1 + len(formula.DET_NEIGHBOURS))  # (a, b) at the centre and at every stencil point
    fields = rng.integers(field_range[0], field_range[1] + 1, (nf, n))
    ob2 = _points(bpy, {"i": i, "j": j, **{f"f{k}": fields[k] for k in range(nf)}})

    def color(ops, s):
        vi, vj = (ops.mod(ops.input(x, -lim - 1, lim + 2), P) for x in s[:2])
        vf = [ops.input(x, *field_range) for x in s[2:]]
        ins = [("i mod P", vi, 0, P - 1), ("j mod P", vj, 0, P - 1)]
        for k, (dx, dy) in enumerate([(0, 0)] + list(formula.DET_NEIGHBOURS)):
            for part, v in zip("ab", vf[2 * k: 2 * k + 2]):
                ins.append((f"{part} at {dx:+d} {dy:+d}", v, *field_range))
        return ops.group(lattice_nodes.COLOR_GROUP.format(3), partial(lattice_nodes._color_from_field, 3), ins,
                         ["color"])

    (c,), _ = _evaluate(bpy, ob2, ["i", "j"] + [f"f{k}" for k in range(nf)], color, 1)
    want = formula.deterministic_from_field(formula.NP, i, j, 3, (fields[0], fields[1]),
                                            [(fields[2 * k], fields[2 * k + 1]) for k in range(1, nf // 2)])
    assert int(np.sum(c != want)) == 0 and set(np.unique(want)) == {0, 1, 2}


def test_grouped_build_is_smaller_than_inline_and_reused(bpy_clean):
    bpy = bpy_clean
    inline = bpy.data.node_groups.new("inline", "GeometryNodeTree")
    src = [inline.nodes.new("ShaderNodeValue").outputs[0] for _ in range(3)]
    ops = NodeOps(inline)
    ii, jj = (ops.input(s, -lattice_nodes.COORD_LIMIT_NODES, lattice_nodes.COORD_LIMIT_NODES) for s in src[:2])
    sn.cell_tile_index(ops, ii, jj, 2, "deterministic", ops.input(src[2], 0, lattice_nodes.SEED_MAX_NODES))
    n_inline = len(ops.nodes)

    counts = {}
    for name in ("grouped", "again"):
        tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
        s = [tree.nodes.new("ShaderNodeValue").outputs[0] for _ in range(3)]
        groups_before = len(bpy.data.node_groups)
        _, gops = sn.build_tile_index_nodes(tree, s[0], s[1], 2, "deterministic", s[2])
        shared = nested_groups(tree)
        counts[name] = (len(tree.nodes), len(bpy.data.node_groups) - groups_before)
    assert sorted(g.name for g in shared) == ["CT Deterministic Color C2 (geometry)", "CT Lattice Field (geometry)"]
    assert all(SUBGROUP_KEY in g for g in shared)
    assert counts["grouped"][1] == 2 and counts["again"][1] == 0  # the second build reuses both groups
    # every lattice point of the 4 corners' stencils hashed once ((i+1)-1 folded to i), 4 corner colors
    stencil = {(cx + dx, cy + dy) for cx in (0, 1) for cy in (0, 1) for dx, dy in [(0, 0), *formula.DET_NEIGHBOURS]}
    columns = {x for x, _ in stencil}
    assert len(gops.groups) == len(stencil) + 4
    top = counts["grouped"][0]
    assert top < n_inline / 6, (top, n_inline)
    # Math nodes run per point: within 3 % of the inline build plus what the inline build shares and
    # groups cannot see: the first hash round (6 nodes) of lattice points in one column
    per_point = len(gops.nodes) + sum(len(n.node_tree.nodes) - 2 for n in gops.groups)
    assert per_point < 1.03 * (n_inline + 6 * (len(stencil) - len(columns))), (per_point, n_inline)


def test_constant_offsets_fold(bpy_clean):
    tree = bpy_clean.data.node_groups.new("t", "ShaderNodeTree")
    ops = NodeOps(tree)
    x = ops.input(tree.nodes.new("ShaderNodeValue").outputs[0], -100, 100)
    x1 = ops.add(x, 1)
    assert ops.add(x1, -1) is x and ops.sub(x1, 1) is x and ops.add(ops.sub(x, 3), 3) is x
    assert ops.add(x1, 1) is ops.add(x, 2) and ops.value_range(ops.add(x1, 1)) == (-98, 102)
    assert len(ops.nodes) == 3  # x + 1, x + 2, x - 3


def test_shared_groups_go_with_the_last_tiling_group(bpy_clean, tmp_path):
    from test_shader_group import make_tileset

    from corner_tiles.addon import materials

    bpy = bpy_clean
    folder = make_tileset(tmp_path / "set", 2, tile_size=8)
    g1 = sn.build_tiling_group(folder, name="CT a", mode="deterministic", seed=3)
    g2 = sn.build_tiling_group(folder, name="CT b", mode="deterministic", seed=4)
    shared = nested_groups(g1)
    assert len(shared) == 2 and nested_groups(g2) == shared
    names = [g.name for g in shared]
    assert materials.remove_group_if_unused(g1)
    assert all(n in bpy.data.node_groups for n in names)  # still used by g2
    # rebuilding g2 in place as stochastic (no shared groups) drops them
    sn.build_tiling_group(folder, name="CT b", mode="stochastic", seed=4)
    assert not any(n in bpy.data.node_groups for n in names)
    assert [g.name for g in bpy.data.node_groups] == ["CT b"]


def test_saved_deterministic_live_group_renders_identically_without_the_addon(bpy_clean, tmp_path):
    from test_shader_group import _camera_scene, _emit_material, _plane, make_tileset, render_here_and_reloaded


    bpy = bpy_clean
    folder = make_tileset(tmp_path / "set", 3, tile_size=8)
    group = sn.build_tiling_group(folder, mode="deterministic", index_source="nodes", seed=5)
    assert len(nested_groups(group)) == 2
    ob = _plane(bpy, (-3.3, 1.7), (-2.3, 2.7))
    mat, _ = _emit_material(bpy, ob, group, "Tile Index", 8, 5)
    mat.node_tree.nodes["Emission"].inputs["Strength"].default_value = 1.0 / 81.0  # index 0..80 -> [0, 1]
    _camera_scene(bpy, ob, 48)
    here, there, _ = render_here_and_reloaded(bpy, tmp_path)
    assert len(np.unique(here)) > 10  # many tiles, not a flat color
    assert np.array_equal(here, there)
