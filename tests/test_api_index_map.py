# SPDX-License-Identifier: GPL-3.0-or-later
"""Tiling materials default to the index map (fast render); the live-seed node math stays an option.

Baked ``Tile Index`` outputs are compared with ``core`` exactly (EMIT bake, Closest lookups); seed
changes swap the material's group without leaving unused groups or images behind.
"""

from __future__ import annotations

import numpy as np
import pytest
from corner_tiles.shader_nodes.compat import new_material  # noqa: E402  (4.x: materials get a node tree)

pytestmark = pytest.mark.blender

try:  # the synthetic tile set and bake helpers of the shader tests
    from test_shader_group import bake, expected_tiles, make_tileset, _plane
except ImportError:  # pragma: no cover - other import modes
    from tests.test_shader_group import bake, expected_tiles, make_tileset, _plane

CELLS, K = 64, 4
UV0 = (-32.0, 5.5)  # i in [-2048, -1984): crosses the map's period boundary at i = -2039


@pytest.fixture(scope="module")
def tileset(tmp_path_factory):
    return make_tileset(tmp_path_factory.mktemp("tileset") / "c2", 2)


@pytest.fixture
def api(bpy_clean):
    from corner_tiles.addon import api
    return api


def _show_tile_index(bpy, mat, gnode):
    """Route the node's Tile Index to an Emission shader on the output, on the "Tiling" UV map."""
    nt = mat.node_tree
    em = next((n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission"), None) or nt.nodes.new("ShaderNodeEmission")
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    nt.links.new(gnode.outputs["Tile Index"], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    gnode.inputs["Vector"].links[0].from_node.uv_map = "Tiling"


def _baked(bpy, ob, mat):
    return bake(bpy, ob, mat, CELLS * K)[..., 0]


def _want(mode, seed):
    return expected_tiles(2, mode, seed, UV0, float(CELLS), CELLS, K).astype(np.float32)


def _unused(bpy):
    """Node groups and images an orphan purge would remove (besides the bake target)."""
    return ([g.name for g in bpy.data.node_groups if g.users == 0]
            + [i.name for i in bpy.data.images if i.users == 0 and i.name != "bake"])


def test_index_map_is_periodic_for_deterministic_and_stochastic():
    from corner_tiles.shader_nodes.lattice_nodes import is_periodic

    for colors in (2, 3, 4):
        for mode in ("deterministic", "stochastic"):
            for seed in (0, 11, 2 ** 24 - 1):
                assert is_periodic(colors, mode, seed), (colors, mode, seed)


def test_default_material_uses_the_map_and_seed_changes_swap_it(api, bpy_clean, tileset):
    bpy = bpy_clean
    ob = _plane(bpy, UV0, (UV0[0] + 1, UV0[1] + 1))
    node = api.add_tiling_material(ob, tileset, scale=CELLS, seed=3)  # deterministic, index map
    group = node.node_tree
    assert group["corner_tiles_index_source"] == "map" and group["corner_tiles_mode"] == "deterministic"
    assert "Seed" not in node.inputs and group["corner_tiles_seed"] == "3"
    assert api.tiling_node_settings(node) == {"tileset_dir": str(tileset.resolve()), "mode": "deterministic",
                                              "live_seed": False, "seed": 3}
    mat = ob.active_material
    _show_tile_index(bpy, mat, node)
    got = _baked(bpy, ob, mat)
    assert np.array_equal(got, _want("deterministic", 3)), int(np.sum(got != _want("deterministic", 3)))

    # a new seed through the API: the same node, its links kept, the old group and images gone
    links = sorted((lk.from_socket.name, lk.to_node.name, lk.to_socket.name) for lk in mat.node_tree.links
                   if lk.from_node == node or lk.to_node == node)
    old_name = group.name
    node2 = api.add_tiling_material(ob, tileset, scale=CELLS, seed=8)
    assert node2 == node and node.node_tree["corner_tiles_seed"] == "8"
    assert sorted((lk.from_socket.name, lk.to_node.name, lk.to_socket.name) for lk in mat.node_tree.links
                  if lk.from_node == node or lk.to_node == node) == links
    assert old_name not in bpy.data.node_groups and not any(i.name.startswith(old_name) for i in bpy.data.images)
    assert len([g for g in bpy.data.node_groups if "corner_tiles_tileset" in g]) == 1
    assert ".001" not in "".join(g.name for g in bpy.data.node_groups) + "".join(i.name for i in bpy.data.images)
    node.inputs["Vector"].links[0].from_node.uv_map = "Tiling"
    got8 = _baked(bpy, ob, mat)
    assert np.array_equal(got8, _want("deterministic", 8)) and not np.array_equal(got8, got)
    assert _unused(bpy) == []
    counts = (len(bpy.data.node_groups), len(bpy.data.images))
    bpy.data.images.remove(bpy.data.images["bake"])
    bpy.data.orphans_purge(do_recursive=True)
    assert (len(bpy.data.node_groups), len(bpy.data.images) + 1) == counts  # nothing was unused


def test_live_seed_variant_and_switching_between_the_two(api, bpy_clean, tileset):
    bpy = bpy_clean
    ob = _plane(bpy, UV0, (UV0[0] + 1, UV0[1] + 1))
    node = api.add_tiling_material(ob, tileset, mode="stochastic", scale=CELLS, seed=5, live_seed=True)
    assert node.node_tree["corner_tiles_index_source"] == "nodes" and node.inputs["Seed"].default_value == 5.0
    mat = ob.active_material
    _show_tile_index(bpy, mat, node)
    assert np.array_equal(_baked(bpy, ob, mat), _want("stochastic", 5))
    live_group = node.node_tree
    # a live seed changes on the node only: same group
    assert api.update_tiling_node(node, seed=6) == live_group and node.inputs["Seed"].default_value == 6.0
    assert np.array_equal(_baked(bpy, ob, mat), _want("stochastic", 6))

    # to the index map, same seed: the picture stays, the group is swapped, the live one removed
    live_name = live_group.name
    group = api.update_tiling_node(node, live_seed=False)
    assert group["corner_tiles_index_source"] == "map" and group["corner_tiles_seed"] == "6"
    assert "Seed" not in node.inputs and live_name not in bpy.data.node_groups
    assert node.outputs["Tile Index"].links[0].to_node.bl_idname == "ShaderNodeEmission"
    assert np.array_equal(_baked(bpy, ob, mat), _want("stochastic", 6))
    # a shared map group is not rebuilt for one node: the other material keeps its seed
    other = new_material("other")
    node_b = api.add_tiling_material(other, tileset, mode="stochastic", scale=CELLS, seed=6)
    assert node_b.node_tree == group
    api.update_tiling_node(node, seed=9)
    assert node_b.node_tree == group and group["corner_tiles_seed"] == "6"
    assert node.node_tree["corner_tiles_seed"] == "9"
    assert np.array_equal(_baked(bpy, ob, mat), _want("stochastic", 9))
    # and back to live: the Seed input appears with the current seed
    api.update_tiling_node(node, live_seed=True)
    assert node.inputs["Seed"].default_value == 9.0 and node.node_tree["corner_tiles_index_source"] == "nodes"
    assert np.array_equal(_baked(bpy, ob, mat), _want("stochastic", 9))
    assert _unused(bpy) == []


def test_bad_seed_and_semi_stochastic(api, bpy_clean, tileset):
    from corner_tiles.core.errors import CornerTilesError
    from corner_tiles.addon import materials

    assert materials.index_source("semi-stochastic") == "nodes"
    assert materials.index_source("deterministic") == "map" and materials.index_source("stochastic", True) == "nodes"
    mat = new_material("m")
    for bad, why in ((-1, "from 0 to 16,777,215"), (2 ** 24, "from 0 to 16,777,215"), (1.5, "a whole number"),
                     ("x", "a whole number"), (True, "a whole number")):  # core.validate.node_seed's words
        with pytest.raises(CornerTilesError, match=f"seed must be {why}, not"):
            api.add_tiling_material(mat, tileset, seed=bad)
    assert len(bpy_clean.data.node_groups) == 0
