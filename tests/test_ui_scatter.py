# SPDX-License-Identifier: GPL-3.0-or-later
"""3D Viewport scatter operators headless (factory settings): add / edit / count / remove / apply
layers, undo and redo, bad inputs.

Operators are called with ``('EXEC_DEFAULT', True)`` so Blender pushes undo steps as the UI does.
"""

from __future__ import annotations

import sys

import pytest

pytestmark = pytest.mark.blender

# The stochastic tiling's scatter group builds in ~3 s, the deterministic one in ~14 s (measured
# here, bpy 5.0.1): the operators are the same for both.
FAST = "STOCHASTIC"


def _state(bpy):
    d = bpy.data
    return {
        "objects": sorted(o.name for o in d.objects),
        "meshes": sorted(m.name for m in d.meshes),
        "node_groups": sorted(g.name for g in d.node_groups),
        "modifiers": {o.name: [m.name for m in o.modifiers] for o in d.objects},
        "layers": {o.name: [(la.name, la.modifier) for la in o.corner_tiles_scatter.layers] for o in d.objects},
    }


def _grid(bpy, name="ground", size=4.0, faces=True):
    n = 4
    verts = [(size * i / n, size * j / n, 0.0) for j in range(n + 1) for i in range(n + 1)]
    polys = [(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
             for j in range(n) for i in range(n)] if faces else []
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], polys)
    if faces:
        me.uv_layers.new()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _rock(bpy):
    me = bpy.data.meshes.new("rock")
    s = 0.05
    me.from_pydata([(-s, -s, 0), (s, -s, 0), (0, s, 0), (0, 0, s)], [], [(0, 1, 2), (0, 1, 3), (1, 2, 3), (2, 0, 3)])
    ob = bpy.data.objects.new("rock", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


@pytest.fixture
def scene(bpy_clean):
    bpy = bpy_clean
    import corner_tiles

    corner_tiles.register()
    addon = sys.modules["corner_tiles.addon"]
    ground, rock = _grid(bpy), _rock(bpy)
    rock.select_set(True)
    ground.select_set(True)
    bpy.context.view_layer.objects.active = ground
    bpy.ops.ed.undo_push(message="scene ready")
    try:
        yield bpy, addon
    finally:
        corner_tiles.unregister()


def _input(mod, name):
    ident = next(it.identifier for it in mod.node_group.interface.items_tree
                 if getattr(it, "item_type", "SOCKET") == "SOCKET" and it.in_out == "INPUT" and it.name == name)
    return mod[ident]


def test_add_edit_count_undo_redo(scene):
    bpy, addon = scene
    before = _state(bpy)
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, tiling=FAST) == {"FINISHED"}  # the selected rock
    ground = bpy.data.objects["ground"]
    layers = ground.corner_tiles_scatter.layers
    assert len(layers) == 1
    layer = layers[0]
    mod = ground.modifiers[layer.modifier]
    assert layer.instance_object == bpy.data.objects["rock"]
    scatter = addon.api
    n_dense = scatter.scatter_instance_count(ground, mod)
    assert n_dense > 0 and layer.instance_count == n_dense
    after_add = _state(bpy)

    # editing the layer edits the live modifier; the stored count becomes outdated
    layer.spacing = 1.0
    assert _input(mod, "Spacing") == pytest.approx(1.0) and layer.instance_count == -1
    assert bpy.ops.corner_tiles.scatter_count("EXEC_DEFAULT", True) == {"FINISHED"}
    n_sparse = layer.instance_count
    assert 0 < n_sparse < n_dense and n_sparse == scatter.scatter_instance_count(ground, mod)
    layer.enabled = False
    assert not mod.show_viewport and not mod.show_render
    layer.enabled = True
    layer.density = 0.5
    assert _input(mod, "Density") == pytest.approx(0.5)

    # a second layer starts from the active layer's settings
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock", tiling=FAST) == {"FINISHED"}
    assert len(layers) == 2 and ground.corner_tiles_scatter.active_layer_index == 1
    assert layers[1].spacing == pytest.approx(1.0)
    after_second = _state(bpy)

    # undo steps: add, count, add (property edits from Python push none)
    bpy.ops.ed.undo()
    assert _state(bpy) == after_add
    bpy.ops.ed.undo()
    assert _state(bpy) == after_add
    bpy.ops.ed.undo()
    assert _state(bpy) == before
    for _ in range(3):
        bpy.ops.ed.redo()
    assert _state(bpy) == after_second
    ground = bpy.data.objects["ground"]
    assert [la.spacing for la in ground.corner_tiles_scatter.layers] == [pytest.approx(1.0)] * 2


def test_remove_and_apply(scene):
    bpy, addon = scene
    ground = bpy.data.objects["ground"]
    for _ in range(2):
        assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock", tiling=FAST) == {"FINISHED"}
    st = ground.corner_tiles_scatter
    first, second = st.layers[0].modifier, st.layers[1].modifier
    # two layers of equal spacing share one set of sites (issue #17): the first keeps its share
    from corner_tiles.addon.scatter import scatter_instance_count
    n_first = scatter_instance_count(ground, ground.modifiers[first])
    assert 0 < n_first < st.layers[0].instance_count
    with_two = _state(bpy)

    st.active_layer_index = 1
    assert bpy.ops.corner_tiles.scatter_remove("EXEC_DEFAULT", True) == {"FINISHED"}
    assert [la.modifier for la in st.layers] == [first] and second not in ground.modifiers
    bpy.ops.ed.undo()
    assert _state(bpy) == with_two
    ground = bpy.data.objects["ground"]
    st = ground.corner_tiles_scatter

    st.active_layer_index = 0
    objects = set(bpy.data.objects.keys())
    assert bpy.ops.corner_tiles.scatter_apply("EXEC_DEFAULT", True) == {"FINISHED"}
    new = [bpy.data.objects[n] for n in set(bpy.data.objects.keys()) - objects]
    assert len(new) == 1 and len(new[0].data.vertices) == 4 * n_first  # 4 vertices per rock
    assert [la.modifier for la in st.layers] == [second] and first not in ground.modifiers
    bpy.ops.ed.undo()
    assert _state(bpy) == with_two


def test_object_without_faces(scene):
    bpy, _addon = scene
    wire = _grid(bpy, "wire", faces=False)
    bpy.context.view_layer.objects.active = wire
    before = _state(bpy)
    with pytest.raises(RuntimeError, match="has no faces, so there is no surface to scatter on"):
        bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock", tiling=FAST)
    assert _state(bpy) == before


def test_bad_requests_are_refused_and_change_nothing(scene):
    bpy, _addon = scene
    ground = bpy.data.objects["ground"]
    before = _state(bpy)
    ground.corner_tiles_scatter.instance_limit = 10
    with pytest.raises(RuntimeError, match=r"more than the limit of 10"):
        bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock", tiling=FAST)
    assert _state(bpy) == before
    ground.corner_tiles_scatter.instance_limit = 1_000_000

    with pytest.raises(RuntimeError, match="There is no object named 'boulder' to scatter"):
        bpy.ops.corner_tiles.scatter_add(instance="boulder")
    with pytest.raises(RuntimeError, match="cannot scatter copies of itself"):
        bpy.ops.corner_tiles.scatter_add(instance="ground")
    bpy.data.objects["rock"].select_set(False)
    with pytest.raises(RuntimeError, match="Select the object to scatter, then ground last"):
        bpy.ops.corner_tiles.scatter_add()
    assert _state(bpy) == before

    with pytest.raises(RuntimeError, match="has no scatter layer"):
        bpy.ops.corner_tiles.scatter_remove()
    with pytest.raises(RuntimeError, match="has no scatter layer"):
        bpy.ops.corner_tiles.scatter_apply()
    empty = bpy.data.objects.new("empty", None)
    bpy.context.scene.collection.objects.link(empty)
    bpy.context.view_layer.objects.active = empty
    with pytest.raises(RuntimeError, match="empty is not a mesh"):
        bpy.ops.corner_tiles.scatter_add(instance="rock")
    assert _state(bpy) == {**before, "objects": sorted(before["objects"] + ["empty"]),
                           "modifiers": {**before["modifiers"], "empty": []},
                           "layers": {**before["layers"], "empty": []}}


def test_scatter_a_collection(scene):
    bpy, _addon = scene
    rocks = bpy.data.collections.new("Rocks")
    rocks.objects.link(bpy.data.objects["rock"])
    with pytest.raises(RuntimeError, match="There is no collection named 'Pebbles'"):
        bpy.ops.corner_tiles.scatter_add(collection="Pebbles")
    empty = bpy.data.collections.new("Empty")
    with pytest.raises(RuntimeError, match="the collection 'Empty' is empty: nothing to scatter"):
        bpy.ops.corner_tiles.scatter_add(collection=empty.name, tiling=FAST)
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, collection="Rocks", tiling=FAST) == {"FINISHED"}
    layer = bpy.data.objects["ground"].corner_tiles_scatter.layers[0]
    assert layer.instance_type == "COLLECTION" and layer.instance_collection == rocks
    assert layer.instance_count > 0


def test_panel_estimate_reads_the_mesh_once_and_follows_edits(scene, monkeypatch):
    """The panel's estimated count (drawn on every redraw) equals scatter.estimate_count, reads the
    vertices once per mesh state, and follows an edit that moves them."""
    bpy, addon = scene
    ops, sc = addon.layers, addon.scatter
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock") == {"FINISHED"}
    ob = bpy.data.objects["ground"]
    layer = ob.corner_tiles_scatter.layers[0]
    reads = []
    real = sc.world_footprint
    monkeypatch.setattr(sc, "world_footprint", lambda target: reads.append(target.name) or real(target))
    first = ops.estimate(ob, layer)
    assert first == sc.estimate_count(ob, layer.spacing, layer.density) > 0
    for _ in range(20):  # redraws
        assert ops.estimate(ob, layer) == first
    assert reads.count("ground") <= 2  # computed once (the estimate_count check above reads once more)
    for v in ob.data.vertices:  # the artist scales the mesh 2x in edit mode
        v.co.x *= 2.0
        v.co.y *= 2.0
    again = ops.estimate(ob, layer)
    assert again == sc.estimate_count(ob, layer.spacing, layer.density)
    assert 3.5 * first < again < 4.5 * first


def test_masks_culling_display_edit_the_modifier_with_undo(scene):
    """The layer's mask, culling and display settings (all off by default) are pushed into the
    modifier, undo restores both, and the panel draws every section."""
    import math

    bpy, addon = scene
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, tiling=FAST) == {"FINISHED"}
    ground = bpy.data.objects["ground"]
    layer = ground.corner_tiles_scatter.layers[0]
    mod = ground.modifiers[layer.modifier]
    n_full = layer.instance_count
    assert not addon.layers.has_masks_or_culling(layer) and layer.display == "FULL"
    for name in ("Use Slope Mask", "Use Altitude Mask", "Use Facing Mask", "Use Proximity Mask",
                 "Use Attribute Mask", "Use Frustum Culling", "Use Distance Culling"):
        assert _input(mod, name) is False or _input(mod, name) == 0, name
    assert _input(mod, "Display") == 0 and _input(mod, "Use Scene Camera")
    bpy.ops.ed.undo_push(message="before masks")
    layer.use_altitude_mask = True
    layer.altitude_min, layer.altitude_max = 1.0, 2.0  # the grid lies at z = 0: nothing is kept
    layer.display = "POINTS"
    assert _input(mod, "Use Altitude Mask") and _input(mod, "Altitude Max") == pytest.approx(2.0)
    assert _input(mod, "Display") == 2
    assert layer.instance_count == -1
    assert bpy.ops.corner_tiles.scatter_count("EXEC_DEFAULT", True) == {"FINISHED"}
    assert layer.instance_count == 0
    assert "masks or the camera culling" in addon.layers.empty_reason(ground, layer)
    layer.altitude_falloff = 2.0  # mask 0.5 at z = 0: about half, shown as points
    layer.slope_max = math.radians(10)
    assert bpy.ops.corner_tiles.scatter_count("EXEC_DEFAULT", True) == {"FINISHED"}
    assert 0.35 * n_full < layer.instance_count < 0.65 * n_full
    bpy.ops.ed.undo_push(message="masks set")

    def current():
        ob = bpy.data.objects["ground"]
        return ob, ob.corner_tiles_scatter.layers[0], ob.modifiers[ob.corner_tiles_scatter.layers[0].modifier]

    for _ in range(3):  # the two counts, then the edits themselves
        bpy.ops.ed.undo()
    ground, layer, mod = current()
    assert not layer.use_altitude_mask and not _input(mod, "Use Altitude Mask") and _input(mod, "Display") == 0
    for _ in range(3):
        bpy.ops.ed.redo()
    ground, layer, mod = current()
    assert layer.use_altitude_mask and _input(mod, "Altitude Falloff") == pytest.approx(2.0)
    assert layer.display == "POINTS" and _input(mod, "Display") == 2

    # the API keeps the layer in step; the panel draws the open sections
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    bpy.context.scene.collection.objects.link(cam)
    addon.api.set_culling(ground, mod, frustum=True, camera=cam, margin=1.5)
    addon.api.set_layer_masks(ground, mod, slope=(0, 30, 5), combine="MAX")
    addon.api.set_display(ground, mod, "BOUNDS")
    assert layer.use_frustum_culling and layer.cull_camera == cam and layer.frustum_margin == pytest.approx(1.5)
    assert layer.use_slope_mask and layer.slope_max == pytest.approx(math.radians(30)) and layer.mask_combine == "MAX"
    assert layer.display == "BOUNDS"
    layer.seed = 5  # a push from the layer keeps what the API set
    assert _input(mod, "Camera") == cam and not _input(mod, "Use Scene Camera") and _input(mod, "Mask Combine") == 2
    # a new layer starts from the active one's masks, culling and display too
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock", tiling=FAST) == {"FINISHED"}
    second = ground.corner_tiles_scatter.layers[1]
    mod2 = ground.modifiers[second.modifier]
    assert second.use_slope_mask and second.cull_camera == cam and second.display == "BOUNDS"
    assert _input(mod2, "Use Slope Mask") and _input(mod2, "Camera") == cam and _input(mod2, "Display") == 1
    ground.corner_tiles_scatter.active_layer_index = 0
    layer = ground.corner_tiles_scatter.layers[0]  # (adding a layer moved the first one in memory)

    from test_ui_panels import _ctx, _draw

    P = sys.modules["corner_tiles.addon.panels"]
    layer.show_masks = layer.show_culling = layer.show_display = True
    lay = _draw(bpy, P.CORNER_TILES_PT_scatter, _ctx(bpy, object=ground))
    drawn = {entry[1] for entry in lay.log}
    for prop in ("mask_combine", "slope_min", "altitude_falloff", "facing_direction", "proximity_collection",
                 "mask_attribute", "mask_to_scale", "cull_camera", "frustum_margin", "cull_distance", "display"):
        assert prop in drawn, prop
    layer.show_masks = False
    lay = _draw(bpy, P.CORNER_TILES_PT_scatter, _ctx(bpy, object=ground))
    assert "slope_min" not in {entry[1] for entry in lay.log}


def test_live_count_after_edits_pause(scene, monkeypatch):
    """After an edit the layer is counted again once edits pause (a timer in the UI; background
    mode runs no timers, so the callback is called here), unless the object is too large for it."""
    import time

    bpy, addon = scene
    layers = addon.layers
    assert bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, tiling=FAST) == {"FINISHED"}
    ground = bpy.data.objects["ground"]
    layer = ground.corner_tiles_scatter.layers[0]
    key = (ground.name, layer.modifier)
    layer.spacing = 0.8
    assert layer.instance_count == -1 and key not in layers._pending  # background: nothing scheduled
    layers._pending[key] = time.monotonic()
    assert 0 < layers._live_count(key) <= layers.LIVE_COUNT_DELAY  # edits have not paused yet: later
    assert layer.instance_count == -1
    layers._pending[key] = time.monotonic() - 1.0
    assert layers._live_count(key) is None and key not in layers._pending
    assert layer.instance_count == addon.api.scatter_instance_count(ground, ground.modifiers[layer.modifier]) > 0
    layer.spacing = 0.6
    monkeypatch.setattr(layers, "LIVE_COUNT_MAX", 10)  # a large object: no automatic count
    layers._pending[key] = time.monotonic() - 1.0
    assert layers._live_count(key) is None and layer.instance_count == -1
