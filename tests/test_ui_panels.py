# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar panels' draw code, headless: no region exists in background mode, so each panel's
``draw`` runs against a recording layout that checks what Blender would check when drawing --
every ``prop`` names a real RNA property of its data, every operator exists and every property set
on an operator button is one of its properties, every icon is one of Blender's icons, every UIList
is registered. What the panels show (labels, warnings, progress) is asserted from the recording.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from corner_tiles.shader_nodes.compat import new_material  # noqa: E402  (4.x: materials get a node tree)

pytestmark = pytest.mark.blender


class _OpButton:
    def __init__(self, rna_props, idname):
        object.__setattr__(self, "_props", rna_props)
        object.__setattr__(self, "_idname", idname)

    def __setattr__(self, key, value):
        assert key in self._props, f"{self._idname} has no property {key!r}"
        object.__setattr__(self, key, value)


class Layout:
    """Records calls; checks names the way drawing in Blender would."""

    def __init__(self, bpy, log=None):
        object.__setattr__(self, "bpy", bpy)
        object.__setattr__(self, "log", [] if log is None else log)
        icons = bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys()
        object.__setattr__(self, "icons", set(icons))

    def __setattr__(self, key, value):  # use_property_split, alert, enabled...
        assert key in self.bpy.types.UILayout.bl_rna.properties, key
        object.__setattr__(self, key, value)

    def _icon(self, kw):
        if "icon" in kw:
            assert kw["icon"] in self.icons, kw["icon"]

    def _sub(self, *args, **kw):
        return Layout(self.bpy, self.log)

    row = column = box = split = _sub

    def separator(self, **kw):
        pass

    def _check_prop(self, data, name):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"

    def prop(self, data, name, **kw):
        self._check_prop(data, name)
        self._icon(kw)
        self.log.append(("prop", name))

    def prop_search(self, data, name, search_data, search_name, **kw):
        self._check_prop(data, name)
        self._check_prop(search_data, search_name)
        self.log.append(("prop_search", name))

    def template_ID(self, data, name, new="", open="", **kw):
        self._check_prop(data, name)
        for op in (new, open):
            if op:
                mod, fn = op.split(".")
                assert hasattr(getattr(self.bpy.ops, mod), fn), op
        self.log.append(("template_ID", name))

    def template_list(self, listtype, list_id, data, propname, active_data, active_propname, **kw):
        assert hasattr(self.bpy.types, listtype), listtype
        self._check_prop(data, propname)
        self._check_prop(active_data, active_propname)
        self.log.append(("template_list", listtype))

    def label(self, text="", **kw):
        self._icon(kw)
        self.log.append(("label", text))

    def progress(self, factor=0.0, type="BAR", text=""):
        assert 0.0 <= factor <= 1.0
        self.log.append(("progress", text))

    def operator(self, idname, text=None, **kw):
        self._icon(kw)
        mod, fn = idname.split(".")
        op = getattr(getattr(self.bpy.ops, mod), fn)
        rna = op.get_rna_type()
        self.log.append(("operator", idname))
        return _OpButton(rna.properties.keys(), idname)

    def texts(self):
        return [entry[1] for entry in self.log if entry[0] == "label"]

    def ops(self):
        return [entry[1] for entry in self.log if entry[0] == "operator"]


def _ctx(bpy, **kw):
    base = dict(scene=bpy.context.scene, window_manager=bpy.context.window_manager, object=bpy.context.object,
                preferences=bpy.context.preferences,
                space_data=SimpleNamespace(type="NODE_EDITOR", tree_type="ShaderNodeTree"), active_node=None)
    base.update(kw)
    return SimpleNamespace(**base)


def _draw(bpy, panel_cls, ctx):
    layout = Layout(bpy)
    panel_cls.draw(SimpleNamespace(layout=layout), ctx)
    return layout


def test_tileset_panels_draw(ui):
    bpy, addon = ui
    P = addon.panels
    ctx = _ctx(bpy)
    assert P.CORNER_TILES_PT_tileset.poll(ctx)
    assert not P.CORNER_TILES_PT_tileset.poll(_ctx(bpy, space_data=SimpleNamespace(type="NODE_EDITOR",
                                                                                   tree_type="GeometryNodeTree")))
    lay = _draw(bpy, P.CORNER_TILES_PT_tileset, ctx)
    assert ("template_ID", "image") in lay.log and "corner_tiles.build_tileset" in lay.ops()
    # tile size 0 -> the preferences' default, Auto: without an example it cannot say the size yet
    assert "Auto: from the example size" in lay.texts()
    s = bpy.context.scene.corner_tiles
    s.image = bpy.data.images.new("ex", 512, 384)
    assert "Auto: 96 px (from the example size)" in _draw(bpy, P.CORNER_TILES_PT_tileset, ctx).texts()
    s.image.scale(128, 128)
    assert "Auto: 32 px (from the example size)" in _draw(bpy, P.CORNER_TILES_PT_tileset, ctx).texts()

    s.source, s.tile_size = "FILE", 128
    lay = _draw(bpy, P.CORNER_TILES_PT_tileset, ctx)
    assert ("prop", "filepath") in lay.log and not any(t.startswith(("Default:", "Auto:")) for t in lay.texts())

    lay = _draw(bpy, P.CORNER_TILES_PT_tileset_channels, ctx)
    assert [e[1] for e in lay.log if e[0] == "prop"] == ["normal_image", "roughness_image", "height_image"]

    lay = _draw(bpy, P.CORNER_TILES_PT_material, ctx)
    assert "Build a tile set first" in lay.texts() and "corner_tiles.add_to_material" in lay.ops()


def test_tileset_panel_shows_progress_while_building(ui):
    bpy, addon = ui
    import threading

    P, jobs = addon.panels, addon.jobs
    gate = threading.Event()
    job = jobs.Job(lambda progress, cancel: gate.wait(10)).start()
    jobs.set_current(addon.operators_tileset.JOB_KIND, job)
    state = bpy.context.window_manager.corner_tiles_job
    state.progress, state.message = 0.4, "Tile centres..."
    try:
        lay = _draw(bpy, P.CORNER_TILES_PT_tileset, _ctx(bpy))
        assert ("progress", "Tile centres...") in lay.log
        assert "corner_tiles.cancel_build" in lay.ops() and "corner_tiles.build_tileset" not in lay.ops()
    finally:
        gate.set()
        job.wait(10)
        jobs.set_current(addon.operators_tileset.JOB_KIND, None)


def test_scatter_panel_draw_and_limit_warning(ui):
    bpy, addon = ui
    P = addon.panels
    me = bpy.data.meshes.new("ground")
    me.from_pydata([(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0)], [], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("ground", me)
    bpy.context.scene.collection.objects.link(ground)
    ctx = _ctx(bpy, object=ground)
    assert P.CORNER_TILES_PT_scatter.poll(ctx)
    lay = _draw(bpy, P.CORNER_TILES_PT_scatter, ctx)
    assert ("template_list", "CORNER_TILES_UL_scatter_layers") in lay.log
    assert lay.ops() == ["corner_tiles.scatter_add", "corner_tiles.scatter_remove", "corner_tiles.scatter_apply"]

    # a layer (no modifier needed to draw): every density source draws its own field
    st = ground.corner_tiles_scatter
    layer = st.layers.add()
    layer.name = "rocks"
    for src, field in (("CONSTANT", "density"), ("VERTEX_GROUP", "density_vertex_group"),
                       ("IMAGE", "density_image"), ("ATTRIBUTE", "density_attribute")):
        layer.density_source = src
        lay = _draw(bpy, P.CORNER_TILES_PT_scatter, ctx)
        names = [e[1] for e in lay.log if e[0] in ("prop", "prop_search")]
        assert field in names and "spacing" in names, src
    layer.density_source = "CONSTANT"

    # 100 m^2 at spacing 0.5: about 462 expected instances (2 / (sqrt 3 s^2) per unit area)
    layer.spacing = 0.5
    expected = addon.layers.estimate(ground, layer)
    assert expected == round(100 * 2 / (3 ** 0.5 * 0.25))
    lay = _draw(bpy, P.CORNER_TILES_PT_scatter, ctx)
    assert f"Instances: about {expected:,}" in lay.texts()
    assert not any(t.startswith("Above the limit") for t in lay.texts())
    st.instance_limit = 400
    lay = _draw(bpy, P.CORNER_TILES_PT_scatter, ctx)
    assert "Above the limit of 400: increase the spacing" in lay.texts()
    layer.instance_count = 321  # an exact count, as the operators store it
    lay = _draw(bpy, P.CORNER_TILES_PT_scatter, ctx)
    assert "Instances: 321" in lay.texts() and not any(t.startswith("Above") for t in lay.texts())

    # the UIList row
    row = Layout(bpy)
    P.CORNER_TILES_UL_scatter_layers.draw_item(None, ctx, row, st, layer, 0, st, "active_layer_index")
    assert ("prop", "name") in row.log and ("prop", "enabled") in row.log


def test_material_panel_edits_the_active_tiling_node(ui):
    bpy, addon = ui
    ng = bpy.data.node_groups.new("Corner Tiles test", "ShaderNodeTree")
    ng["corner_tiles_tileset"] = "/somewhere/tileset"
    ng["corner_tiles_mode"] = "stochastic"
    for name in ("Scale", "Seed"):
        ng.interface.new_socket(name=name, in_out="INPUT", socket_type="NodeSocketFloat")
    mat = new_material("m")
    node = mat.node_tree.nodes.new("ShaderNodeGroup")
    node.node_tree = ng
    lay = _draw(bpy, addon.panels.CORNER_TILES_PT_material, _ctx(bpy, active_node=node))
    assert "Active node: Corner Tiles test" in lay.texts() and "Mode: Stochastic" in lay.texts()
    assert [e for e in lay.log if e == ("prop", "default_value")] == [("prop", "default_value")] * 2

    plain = mat.node_tree.nodes.new("ShaderNodeGroup")
    plain.node_tree = bpy.data.node_groups.new("someone else's", "ShaderNodeTree")
    lay = _draw(bpy, addon.panels.CORNER_TILES_PT_material, _ctx(bpy, active_node=plain))
    assert not any(t.startswith("Active node") for t in lay.texts())


def test_more_examples_panel(ui):
    bpy, addon = ui
    P = addon.panels
    s = bpy.context.scene.corner_tiles
    lay = _draw(bpy, P.CORNER_TILES_PT_tileset_examples, _ctx(bpy))
    assert ("template_list", "CORNER_TILES_UL_examples") in lay.log
    assert "Colors are spread over all examples" in lay.texts()
    assert bpy.ops.corner_tiles.example_add() == {"FINISHED"}
    s.normal_image = bpy.data.images.new("n", 8, 8)
    lay = _draw(bpy, P.CORNER_TILES_PT_tileset_examples, _ctx(bpy))
    props = [e[1] for e in lay.log if e[0] == "prop"]
    assert props == ["normal_image"]  # only the maps the first example has
    row = Layout(bpy)
    P.CORNER_TILES_UL_examples.draw_item(None, None, row, s, s.extra_examples[0], 0, s, "active_extra_index")
    assert row.log == [("prop", "image")]
