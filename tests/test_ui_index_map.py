# SPDX-License-Identifier: GPL-3.0-or-later
"""Material panel operators on index-map tiling nodes (the default): new seeds rebuild the map
(undoable, nothing left behind), the "Live seed (slower render)" switch, and the panel's buttons."""

from __future__ import annotations


import numpy as np
import pytest

pytestmark = pytest.mark.blender

try:
    from test_ui_tileset import _configure, _data_state, _packed_example, _plane
    from test_ui_panels import _ctx, _draw
except ImportError:  # pragma: no cover - other import modes
    from tests.test_ui_tileset import _configure, _data_state, _packed_example, _plane
    from tests.test_ui_panels import _ctx, _draw


def _map_pixels(bpy, group):
    """The group's index map image as tile indices, row 0 = j mod P = 0 (Blender rows: bottom first)."""
    img = next(n.image for n in group.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image is not None
               and n.image.name.endswith("index map"))
    w, h = img.size
    px = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(px)
    return np.round(px.reshape(h, w, img.channels)[..., 0] * float(img["corner_tiles_scale"])).astype(np.int64)


def _tiling_node(bpy, addon, mat):
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    mat.node_tree.nodes.active = node
    return node


def _links(nt, node):
    return sorted((lk.from_socket.name, lk.to_node.name, lk.to_socket.name)
                  for lk in nt.links if lk.from_node == node or lk.to_node == node)


def test_seed_and_live_seed_operators_with_undo(ui):
    from corner_tiles.shader_nodes.lattice_nodes import index_map

    bpy, addon = ui
    ob, mat = _plane(bpy)
    s = _configure(bpy, _packed_example(bpy))  # stochastic: its index map builds in well under a second
    s.material_seed = 5
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    assert bpy.ops.corner_tiles.add_to_material(mode="STOCHASTIC", seed=5) == {"FINISHED"}
    node = _tiling_node(bpy, addon, mat)
    g5 = node.node_tree
    assert g5["corner_tiles_index_source"] == "map" and "Seed" not in node.inputs and s.node_group == g5
    assert np.array_equal(_map_pixels(bpy, g5), index_map(2, "stochastic", 5))
    links = _links(mat.node_tree, node)
    bpy.ops.ed.undo_push(message="material ready")
    before = _data_state(bpy)

    assert bpy.ops.corner_tiles.set_tiling_seed("EXEC_DEFAULT", True, seed=9) == {"FINISHED"}
    g9 = node.node_tree
    assert g9["corner_tiles_seed"] == "9" and _links(mat.node_tree, node) == links
    assert np.array_equal(_map_pixels(bpy, g9), index_map(2, "stochastic", 9))
    state = _data_state(bpy)
    assert len(state["node_groups"]) == 1 and state["node_group"] == g9.name  # seed 5's group went
    assert len(state["images"]) == len(before["images"]) and not any(".00" in n for n in state["images"])
    assert "corner_tiles_tileset_json" in g9
    assert all(i.users > 0 for i in bpy.data.images) and all(g.users > 0 for g in bpy.data.node_groups)
    after, mat_name = state, mat.name

    bpy.ops.ed.undo()
    assert _data_state(bpy) == before
    bpy.ops.ed.redo()
    assert _data_state(bpy) == after
    mat = bpy.data.materials[mat_name]
    node = _tiling_node(bpy, addon, mat)
    assert node.node_tree["corner_tiles_seed"] == "9"

    # no seed given (a script, or background mode where no dialog opens): refused, nothing changed
    with pytest.raises(RuntimeError, match="Give the seed to show"):
        bpy.ops.corner_tiles.set_tiling_seed("EXEC_DEFAULT", True)
    assert _data_state(bpy) == after
    # same seed again: nothing to do
    assert bpy.ops.corner_tiles.set_tiling_seed("EXEC_DEFAULT", True, seed=9) == {"FINISHED"}
    assert _data_state(bpy) == after

    # live seed on: the node math with a Seed input at the same seed; a new seed is only a value
    assert bpy.ops.corner_tiles.set_live_seed("EXEC_DEFAULT", True, live=True) == {"FINISHED"}
    assert node.node_tree["corner_tiles_index_source"] == "nodes" and node.inputs["Seed"].default_value == 9.0
    assert _links(mat.node_tree, node) == links
    live_group = node.node_tree
    assert bpy.ops.corner_tiles.set_tiling_seed("EXEC_DEFAULT", True, seed=4) == {"FINISHED"}
    assert node.node_tree == live_group and node.inputs["Seed"].default_value == 4.0
    value = mat.node_tree.nodes.new("ShaderNodeValue")
    mat.node_tree.links.new(value.outputs[0], node.inputs["Seed"])
    with pytest.raises(RuntimeError, match="Seed input of .* is connected"):
        bpy.ops.corner_tiles.set_tiling_seed("EXEC_DEFAULT", True, seed=3)
    mat.node_tree.nodes.remove(value)
    # and off again: the index map for seed 4, the live group removed
    assert bpy.ops.corner_tiles.set_live_seed("EXEC_DEFAULT", True, live=False) == {"FINISHED"}
    assert node.node_tree["corner_tiles_seed"] == "4" and len(bpy.data.node_groups) == 1
    assert np.array_equal(_map_pixels(bpy, node.node_tree), index_map(2, "stochastic", 4))


def test_add_to_material_live_seed_checkbox_and_panel(ui):
    bpy, addon = ui
    P = addon.panels
    ob, mat = _plane(bpy)
    s = _configure(bpy, _packed_example(bpy))
    s.material_live_seed = True
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy, object=ob))
    assert ("prop", "material_live_seed") in lay.log
    assert s.bl_rna.properties["material_live_seed"].name == "Live seed (slower render)"
    assert bpy.ops.corner_tiles.add_to_material(mode="STOCHASTIC", seed=2, live_seed=True) == {"FINISHED"}
    node = _tiling_node(bpy, addon, mat)
    assert node.node_tree["corner_tiles_index_source"] == "nodes" and node.inputs["Seed"].default_value == 2.0
    assert len(bpy.data.node_groups) == 1  # the build made this very group (same settings)

    # live node: Scale and Seed edited in place on the node, the switch offers the index map
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy, object=ob, active_node=node))
    assert [e for e in lay.log if e == ("prop", "default_value")] == [("prop", "default_value")] * 2
    assert "corner_tiles.set_live_seed" in lay.ops() and "corner_tiles.set_tiling_seed" not in lay.ops()

    # index map node: the seed is shown with buttons that rebuild it, and why
    assert bpy.ops.corner_tiles.set_live_seed(live=False) == {"FINISHED"}
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy, object=ob, active_node=node))
    assert [e for e in lay.log if e == ("prop", "default_value")] == [("prop", "default_value")]  # Scale only
    assert lay.ops().count("corner_tiles.set_tiling_seed") == 3 and "corner_tiles.set_live_seed" in lay.ops()
    assert "Seed baked in an index map: a new seed rebuilds it" in lay.texts()
