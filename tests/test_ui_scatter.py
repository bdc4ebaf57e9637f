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
    n_first = st.layers[0].instance_count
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
