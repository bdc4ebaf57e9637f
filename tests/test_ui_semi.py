# SPDX-License-Identifier: GPL-3.0-or-later
"""The semi-stochastic mode from the Shader Editor tab: the Material panel's probability inputs,
Add to Material / Set Tiling Mode with them (undo, redo, errors reported, file unchanged), the
baked tiling following the painted maps, Build Tile Set in this mode, and the panel's drawing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from corner_tiles.shader_nodes.compat import new_material  # noqa: E402  (4.x: materials get a node tree)

pytestmark = pytest.mark.blender

try:
    from test_api_semi import _bake_tile_index, _corner_mismatches, _gray_image, _plane
    from test_shader_group import make_tileset
    from test_ui_panels import _ctx, _draw
    from test_ui_tileset import _data_state, _packed_example
except ImportError:  # pragma: no cover - other import modes
    from tests.test_api_semi import _bake_tile_index, _corner_mismatches, _gray_image, _plane
    from tests.test_shader_group import make_tileset
    from tests.test_ui_panels import _ctx, _draw
    from tests.test_ui_tileset import _data_state, _packed_example

CELLS = 16


@pytest.fixture(scope="module")
def tileset(tmp_path_factory):
    return make_tileset(tmp_path_factory.mktemp("ui_semi") / "c2", 2)


def _left_right(bpy):
    left = np.zeros((8, 16))
    left[:, :8] = 1.0
    return left, _gray_image(bpy, "moss left", left), _gray_image(bpy, "moss right", 1.0 - left)


def _scene(bpy, tileset):
    ob = _plane(bpy)
    ob.data.materials.append(new_material("ground"))
    s = bpy.context.scene.corner_tiles
    s.tileset_dir = str(tileset)
    s.material_mode = "SEMI_STOCHASTIC"
    s.material_scale = CELLS
    s.material_seed = 4
    s.probability_source = "IMAGES"
    return ob, s


def _node(ob):
    nt = ob.active_material.node_tree
    node = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeGroup")
    nt.nodes.active = node
    return node


def test_add_to_material_semi_from_the_panel_settings_with_undo(ui, tileset):
    from corner_tiles.core.tiling import lattice

    bpy, addon = ui
    ob, s = _scene(bpy, tileset)
    left, img0, img1 = _left_right(bpy)
    s.probability_image_0 = img0
    bpy.ops.ed.undo_push(message="scene ready")
    before = _data_state(bpy)

    with pytest.raises(RuntimeError, match="choose a weight image for color 1"):
        bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC", scale=CELLS)
    assert _data_state(bpy) == before
    s.probability_source = "CHANNELS"
    with pytest.raises(RuntimeError, match="choose the Weights image"):
        bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC", scale=CELLS)
    s.probability_image = img0  # grayscale: one channel cannot hold two colors' weights
    with pytest.raises(RuntimeError, match="grayscale"):
        bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC", scale=CELLS)
    s.probability_source, s.probability_image = "IMAGES", None
    s.probability_image_1 = img1
    bpy.ops.ed.undo_push(message="maps chosen")
    before = _data_state(bpy)

    assert bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC", scale=CELLS,
                                                seed=4) == {"FINISHED"}
    group = _node(ob).node_tree
    name = group.name
    assert group["corner_tiles_mode"] == "semi-stochastic" and s.node_group == group
    packed = sorted(i.name for i in bpy.data.images if i.get("corner_tiles_group") == name)
    assert any(n.endswith("color weights") for n in packed)
    assert all(bpy.data.images[n].packed_file is not None for n in packed)
    after = _data_state(bpy)

    bpy.ops.ed.undo()
    assert _data_state(bpy) == before  # group and its packed images gone
    bpy.ops.ed.redo()
    assert _data_state(bpy) == after
    ob = bpy.data.objects["plane"]
    node = _node(ob)
    assert node.node_tree.name == name and node.inputs["Seed"].default_value == 4

    t = _bake_tile_index(bpy, ob, node, CELLS)  # the default extent: the UV square = cells 0..16
    pm = lattice.ProbabilityMap(np.stack([left, 1.0 - left]), (0, 0, CELLS, CELLS))
    bad, points, col, ii = _corner_mismatches(t, 2, pm, 4)
    assert bad == 0 and np.all(col[ii < 8] == 0) and np.all(col[ii >= 8] == 1)


def test_node_box_switches_modes_and_seeds_a_semi_node(ui, tileset):
    bpy, addon = ui
    ob, s = _scene(bpy, tileset)
    _left, img0, img1 = _left_right(bpy)
    s.probability_image_0, s.probability_image_1 = img0, img1
    s.probability_fit_uv = False
    s.probability_min, s.probability_max = (2.0, 0.0), (10.0, 8.0)
    addon.api.add_tiling_material(ob, tileset, mode="stochastic", scale=CELLS, live_seed=False)
    node = _node(ob)
    bpy.ops.ed.undo_push(message="stochastic node")
    before = _data_state(bpy)

    assert bpy.ops.corner_tiles.set_tiling_mode("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC") == {"FINISHED"}
    node = _node(bpy.data.objects["plane"])
    group = node.node_tree
    assert group["corner_tiles_mode"] == "semi-stochastic" and "Seed" in node.inputs
    assert len(bpy.data.node_groups) == len(before["node_groups"])  # the index-map group was removed
    # the extent of the panel (Extent Min / Max) was used: the same map as the API with that extent
    want = addon.materials.probability_digest(addon.api.probability_map([img0, img1], 2, (2, 0, 10, 8)))
    assert group["corner_tiles_probability"] == want

    with pytest.raises(RuntimeError, match="always use the live node math"):
        bpy.ops.corner_tiles.set_live_seed("EXEC_DEFAULT", True, live=False)
    assert bpy.ops.corner_tiles.set_tiling_seed("EXEC_DEFAULT", True, seed=99) == {"FINISHED"}
    assert node.inputs["Seed"].default_value == 99 and node.node_tree == group  # a live value only

    lay = _draw(bpy, addon.panels.CORNER_TILES_PT_material, _ctx(bpy, active_node=node))
    assert "Mode: Semi-stochastic" in lay.texts()
    assert "Colors follow its probability map (packed in the group)" in lay.texts()
    assert "corner_tiles.set_tiling_seed" not in lay.ops()  # live: the Seed input itself is shown

    bpy.ops.ed.undo()
    bpy.ops.ed.undo()
    assert _data_state(bpy) == before
    assert _node(bpy.data.objects["plane"]).node_tree["corner_tiles_mode"] == "stochastic"

    s = bpy.context.scene.corner_tiles
    s.probability_image_1 = None
    state = _data_state(bpy)
    with pytest.raises(RuntimeError, match="choose a weight image for color 1"):
        bpy.ops.corner_tiles.set_tiling_mode("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC")
    assert _data_state(bpy) == state


def test_material_panel_shows_the_probability_inputs(ui, tileset):
    bpy, addon = ui
    P = addon.panels
    s = bpy.context.scene.corner_tiles
    s.material_mode = "STOCHASTIC"
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy))
    assert ("prop", "material_live_seed") in lay.log and ("template_ID", "probability_image") not in lay.log

    s.material_mode, s.material_scale = "SEMI_STOCHASTIC", 6
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy))
    assert ("prop", "material_live_seed") not in lay.log
    assert ("template_ID", "probability_image") in lay.log and ("prop", "probability_source") in lay.log
    # no tile set built yet: the Colors setting (default 4) says which channels count
    assert "Channels R, G, B, A = colors 0, 1, 2, 3" in lay.texts()
    s.colors = 2
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy))
    assert "Channels R, G = colors 0, 1" in lay.texts() and "Covers lattice cells 0..6 (UV 0..1)" in lay.texts()
    assert "Paint where each corner color goes: brighter = more likely" in lay.texts()

    s.probability_source, s.colors, s.probability_fit_uv = "IMAGES", 3, False
    lay = _draw(bpy, P.CORNER_TILES_PT_material, _ctx(bpy))
    ids = [e[1] for e in lay.log if e[0] == "template_ID"]
    assert ids == ["probability_image_0", "probability_image_1", "probability_image_2"]
    assert ("prop", "probability_min") in lay.log and ("prop", "probability_max") in lay.log


def test_build_in_semi_mode_leaves_the_group_to_add_to_material(ui):
    bpy, addon = ui
    img = _packed_example(bpy)
    ob = _plane(bpy)
    ob.data.materials.append(new_material("ground"))
    s = bpy.context.scene.corner_tiles
    s.source, s.image, s.colors, s.tile_size, s.gutter = "IMAGE", img, 2, 32, 2
    s.material_mode, s.material_scale = "SEMI_STOCHASTIC", CELLS
    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    assert s.node_group is None and s.tileset_colors == 2 and Path(s.tileset_dir, "tileset.json").is_file()
    assert not list(bpy.data.node_groups)
    rgb = np.zeros((4, 4, 3))
    rgb[:, :, 0] = np.linspace(0, 1, 4)[None]  # color 0 grows to the east, color 1 everywhere
    rgb[:, :, 1] = 0.5
    w = bpy.data.images.new("weights", 4, 4, alpha=False)
    px = np.ones((4, 4, 4), np.float32)
    px[..., :3] = rgb[::-1]
    w.pixels.foreach_set(px.ravel())
    s.probability_source, s.probability_image = "CHANNELS", w
    assert bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="SEMI_STOCHASTIC",
                                                scale=CELLS) == {"FINISHED"}
    assert s.node_group is not None and s.node_group["corner_tiles_mode"] == "semi-stochastic"
