# SPDX-License-Identifier: GPL-3.0-or-later
"""Sidebar panels: Shader Editor tab "Corner Tiles" (tile sets) and 3D Viewport tab "Scatter".

Panels only draw: every change to the file goes through an operator (undo, error reports) or a
property (Blender records those itself).
"""

from __future__ import annotations

import bpy

from ..core.tiling.formula import SEED_MAX_NODES, mode_name
from ..shader_nodes.schema import OBJECT_SCATTER, index_source_of, mode_of, seed_of
from . import jobs, operators_scatter, operators_tileset, preferences


def _is_shader_editor(context) -> bool:
    space = context.space_data
    return space is not None and space.type == "NODE_EDITOR" and space.tree_type == "ShaderNodeTree"


def _property_column(layout):
    """A column of properties with their labels on the left (no animation decorators)."""
    col = layout.column()
    col.use_property_split = True
    col.use_property_decorate = False
    return col


# ----------------------------------------------------------------------------- Shader Editor

class _ShaderEditorTab:
    """Where the tile-set panels live: the Shader Editor sidebar, tab "Corner Tiles"."""

    bl_space_type = "NODE_EDITOR"
    bl_region_type = "UI"
    bl_category = "Corner Tiles"


class _ShaderEditorTabPanel(_ShaderEditorTab):
    """A top-level panel of the tab: shown in shader node trees once the add-on's settings exist."""

    @classmethod
    def poll(cls, context):
        return _is_shader_editor(context) and hasattr(context.scene, "corner_tiles")


class _TileSetSubPanel(_ShaderEditorTab):
    """A sub-panel of Tile Set, closed until opened."""

    bl_parent_id = "CORNER_TILES_PT_tileset"
    bl_options = {"DEFAULT_CLOSED"}


def tile_size_note(context, settings) -> str:
    """The line under a Tile Size of 0: the preferences' size, or what Auto picks for the chosen
    examples (from their sizes: Blender image sizes, file headers cached; nothing heavy)."""
    pref = preferences.default_tile_size(context)
    if pref > 0:
        return f"Default: {pref} px (preferences)"
    auto = operators_tileset.auto_tile_size(operators_tileset.settings_examples(settings))
    return f"Auto: {auto} px (from the example size)" if auto else "Auto: from the example size"


class CORNER_TILES_PT_tileset(_ShaderEditorTabPanel, bpy.types.Panel):
    bl_label = "Tile Set"

    def draw(self, context):
        layout = self.layout
        s = context.scene.corner_tiles
        layout.row().prop(s, "source", expand=True)
        if s.source == "IMAGE":
            layout.template_ID(s, "image", new="image.new", open="image.open")
        else:
            layout.prop(s, "filepath", text="")

        col = _property_column(layout)
        col.prop(s, "colors")
        sub = col.column(align=True)
        sub.prop(s, "tile_size", text="Tile Size")
        if s.tile_size == 0:
            sub.label(text=tile_size_note(context, s), icon="PREFERENCES")
        col.prop(s, "gutter")
        col.prop(s, "seed")

        state = context.window_manager.corner_tiles_job
        if jobs.current(operators_tileset.JOB_KIND) is not None:
            row = layout.row(align=True)
            row.progress(factor=state.progress, type="BAR", text=state.message or "Building...")
            row.operator("corner_tiles.cancel_build", text="", icon="CANCEL")
        else:
            layout.operator("corner_tiles.build_tileset", icon="TEXTURE")
            if state.message:
                layout.label(text=state.message, icon="INFO")


class CORNER_TILES_PT_tileset_channels(_TileSetSubPanel, bpy.types.Panel):
    bl_label = "Channel Maps"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.corner_tiles
        layout.label(text="Same size as the example; cut with the same seams")
        for _name, prop in operators_tileset.CHANNEL_PROPS:
            layout.prop(s, prop)


class CORNER_TILES_UL_examples(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        layout.prop(item, "image", text="", icon="IMAGE_DATA")


class CORNER_TILES_PT_tileset_examples(_TileSetSubPanel, bpy.types.Panel):
    bl_label = "More Examples"

    def draw(self, context):
        layout = self.layout
        s = context.scene.corner_tiles
        row = layout.row()
        row.template_list("CORNER_TILES_UL_examples", "", s, "extra_examples", s, "active_extra_index", rows=2)
        col = row.column(align=True)
        col.operator("corner_tiles.example_add", text="", icon="ADD")
        col.operator("corner_tiles.example_remove", text="", icon="REMOVE")
        if not len(s.extra_examples):
            layout.label(text="Colors are spread over all examples", icon="INFO")
            return
        item = s.extra_examples[min(s.active_extra_index, len(s.extra_examples) - 1)]
        needed = [prop for _name, prop in operators_tileset.CHANNEL_PROPS if getattr(s, prop) is not None]
        if needed:
            col = _property_column(layout)
            for prop in needed:
                col.prop(item, prop)


class CORNER_TILES_PT_material(_ShaderEditorTabPanel, bpy.types.Panel):
    bl_label = "Material"

    def draw(self, context):
        layout = self.layout
        s = context.scene.corner_tiles
        if s.node_group is not None:
            layout.label(text=s.node_group.name, icon="NODETREE")
        elif s.tileset_dir:
            layout.label(text=bpy.path.basename(s.tileset_dir.rstrip("/\\")), icon="FILE_FOLDER")
        else:
            layout.label(text="Build a tile set first", icon="INFO")
        col = _property_column(layout)
        col.prop(s, "material_mode")
        col.prop(s, "material_scale")
        col.prop(s, "material_seed")
        if s.material_mode == "SEMI_STOCHASTIC":
            col.label(text="Seed always live (node math): maps do not repeat", icon="INFO")
            _draw_probability(layout, s)
        else:
            col.prop(s, "material_live_seed")
        op = layout.operator("corner_tiles.add_to_material", icon="MATERIAL")
        op.mode = s.material_mode
        op.scale = s.material_scale
        op.seed = s.material_seed
        op.live_seed = s.material_live_seed

        node = operators_tileset.active_tiling_node(context)
        if node is not None:
            tree = node.node_tree
            box = layout.box()
            box.label(text=f"Active node: {tree.name}", icon="NODE")
            mode = mode_of(tree, "?")
            box.label(text=f"Mode: {mode.capitalize()}")
            row = box.row(align=True)
            for key, text, _desc in operators_tileset.TILING_MODE_ITEMS:
                sub = row.row(align=True)
                sub.enabled = mode != mode_name(key)
                sub.operator("corner_tiles.set_tiling_mode", text=text).mode = key
            if mode == "semi-stochastic":
                box.label(text="Colors follow its probability map (packed in the group)", icon="IMAGE_DATA")
            live = index_source_of(tree) == "nodes"
            for name in ("Scale", "Seed"):
                sock = node.inputs.get(name)
                if sock is not None and not sock.is_linked:
                    box.prop(sock, "default_value", text=name)
            if not live:
                # the seed is baked into the index map: each change rebuilds it (an undoable step)
                seed = seed_of(tree)
                row = box.row(align=True)
                row.operator("corner_tiles.set_tiling_seed", text="", icon="TRIA_LEFT").seed = max(seed - 1, 0)
                row.operator("corner_tiles.set_tiling_seed", text=f"Seed: {seed}")
                nxt = row.operator("corner_tiles.set_tiling_seed", text="", icon="TRIA_RIGHT")
                nxt.seed = min(seed + 1, SEED_MAX_NODES)
                box.label(text="Seed baked in an index map: a new seed rebuilds it", icon="INFO")
            row = box.row()
            row.enabled = mode != "semi-stochastic"
            row.operator("corner_tiles.set_live_seed", text="Live seed (slower render)",
                         icon="CHECKBOX_HLT" if live else "CHECKBOX_DEHLT", emboss=False).live = not live


def _draw_probability(layout, s) -> None:
    """The semi-stochastic inputs: weight image(s) and the lattice rectangle they cover."""
    box = layout.box()
    box.label(text="Paint where each corner color goes: brighter = more likely", icon="INFO")
    box.row().prop(s, "probability_source", expand=True)
    colors = s.tileset_colors or s.colors
    if s.probability_source == "CHANNELS":
        box.template_ID(s, "probability_image", new="image.new", open="image.open")
        chans = "RGBA"[: min(colors, 4)]
        box.label(text=f"Channels {', '.join(chans)} = colors {', '.join(str(k) for k in range(len(chans)))}")
    else:
        for prop in operators_tileset.PROBABILITY_IMAGE_PROPS[: min(colors, 4)]:
            box.label(text=prop.replace("probability_image_", "Color "))
            box.template_ID(s, prop, new="image.new", open="image.open")
    col = _property_column(box)
    col.prop(s, "probability_fit_uv")
    if s.probability_fit_uv:
        col.label(text=f"Covers lattice cells 0..{s.material_scale:g} (UV 0..1)")
    else:
        col.prop(s, "probability_min")
        col.prop(s, "probability_max")


# ----------------------------------------------------------------------------- 3D Viewport

class CORNER_TILES_UL_scatter_layers(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        ob = data.id_data
        mod = ob.modifiers.get(item.modifier) if item.modifier else None
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False, icon="PARTICLES" if mod is not None else "ERROR")
        row.prop(item, "enabled", text="", emboss=False,
                 icon="HIDE_OFF" if item.enabled else "HIDE_ON")


class CORNER_TILES_PT_scatter(bpy.types.Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Scatter"
    bl_label = "Scatter Layers"

    @classmethod
    def poll(cls, context):
        return context.object is not None and hasattr(context.object, OBJECT_SCATTER)

    def draw(self, context):
        layout = self.layout
        ob = context.object
        st = ob.corner_tiles_scatter
        row = layout.row()
        row.template_list("CORNER_TILES_UL_scatter_layers", "", st, "layers", st, "active_layer_index", rows=3)
        col = row.column(align=True)
        col.operator("corner_tiles.scatter_add", text="", icon="ADD")
        col.operator("corner_tiles.scatter_remove", text="", icon="REMOVE")
        col.separator()
        col.operator("corner_tiles.scatter_apply", text="", icon="CHECKMARK")

        layer = operators_scatter.active_layer(ob)
        if layer is None:
            layout.label(text="Select the object to scatter, then this one, and press +", icon="INFO")
            return
        col = _property_column(layout)
        col.prop(layer, "instance_type")
        col.prop(layer, "instance_object" if layer.instance_type == "OBJECT" else "instance_collection")
        col.prop(layer, "mode")
        col.prop(layer, "spacing")
        col.prop(layer, "seed")
        col.prop(layer, "density_source")
        if layer.density_source == "CONSTANT":
            col.prop(layer, "density")
        elif layer.density_source == "VERTEX_GROUP":
            col.prop_search(layer, "density_vertex_group", ob, "vertex_groups", text="Vertex Group")
        elif layer.density_source == "IMAGE":
            col.prop(layer, "density_image")
        else:
            col.prop(layer, "density_attribute")
        sub = col.column(align=True)
        sub.prop(layer, "scale_min")
        sub.prop(layer, "scale_max", text="Max")
        col.prop(layer, "rotation")
        col.prop(layer, "align_to_normal")
        col.prop(layer, "viewport_percentage")
        if hasattr(layer, "auto_radius"):  # avoidance of the larger layers above (issue #17)
            row = col.row(align=True)
            row.prop(layer, "auto_radius")
            sub = row.row(align=True)
            sub.enabled = not layer.auto_radius
            sub.prop(layer, "radius")
        _draw_layer_options(layout, context, ob, layer)

        count, exact, over = operators_scatter.layer_count(ob, layer)
        box = layout.box()
        row = box.row()
        if count is None:
            row.label(text="Instances: unknown", icon="QUESTION")
        elif exact:
            row.label(text=f"Instances: {count:,}", icon="OUTLINER_OB_POINTCLOUD")
        else:
            row.label(text=f"Instances: about {count:,}", icon="OUTLINER_OB_POINTCLOUD")
        row.operator("corner_tiles.scatter_count", text="", icon="FILE_REFRESH")
        if not exact and count is not None and operators_scatter.has_masks_or_culling(layer):
            box.label(text="(estimate before masks and culling: refresh to count)", icon="INFO")
        if layer.status:  # the last edit was refused (too many instances): say why
            warn = box.row()
            warn.alert = True
            warn.label(text=layer.status, icon="ERROR")
        if count == 0 and layer.enabled:
            box.label(text=operators_scatter.empty_reason(ob, layer), icon="INFO")
        if over:
            warn = box.row()
            warn.alert = True
            warn.label(text=f"Above the limit of {st.instance_limit:,}: increase the spacing", icon="ERROR")
        box.prop(st, "instance_limit")


def _sub_panel(layout, show: str, title: str, layer, toggles=()):
    """A collapsible section (the layer's ``show`` property opens it, closed by default); its body,
    or None when closed. The header says how many of ``toggles`` are on."""
    box = layout.box()
    on = sum(bool(getattr(layer, t)) for t in toggles)
    opened = bool(getattr(layer, show))
    box.prop(layer, show, text=f"{title} ({on} on)" if toggles else title, emboss=False,
             icon="DOWNARROW_HLT" if opened else "RIGHTARROW")
    return box if opened else None


def _range_rows(col, layer, use: str, names, extra=()):
    col.prop(layer, use)
    sub = col.column(align=True)
    sub.active = bool(getattr(layer, use))
    for name in extra:
        sub.prop(layer, name)
    for name in names:
        sub.prop(layer, name)


def _draw_layer_options(layout, context, ob, layer):
    """Masks, culling and display of the active layer (issue #17), each a closed section."""
    body = _sub_panel(layout, "show_masks", "Masks", layer,
                      ("use_slope_mask", "use_altitude_mask", "use_facing_mask", "use_proximity_mask",
                       "use_attribute_mask"))
    if body is not None:
        col = _property_column(body)
        col.prop(layer, "mask_combine")
        _range_rows(col, layer, "use_slope_mask", ("slope_min", "slope_max", "slope_falloff"))
        _range_rows(col, layer, "use_altitude_mask", ("altitude_min", "altitude_max", "altitude_falloff"))
        _range_rows(col, layer, "use_facing_mask", ("facing_angle", "facing_falloff"), ("facing_direction",))
        _range_rows(col, layer, "use_proximity_mask", ("proximity_min", "proximity_max", "proximity_falloff"),
                    ("proximity_collection",))
        col.prop(layer, "use_attribute_mask")
        sub = col.column()
        sub.active = layer.use_attribute_mask
        sub.prop_search(layer, "mask_attribute", ob, "vertex_groups", text="Vertex Group")
        col.prop(layer, "mask_to_scale")
    body = _sub_panel(layout, "show_culling", "Camera Culling", layer,
                      ("use_frustum_culling", "use_distance_culling"))
    if body is not None:
        col = _property_column(body)
        col.prop(layer, "cull_camera", text="Camera")
        if layer.cull_camera is None:
            cam = context.scene.camera
            col.label(text=f"Scene camera: {cam.name}" if cam else "The scene has no camera: nothing is culled",
                      icon="CAMERA_DATA" if cam else "INFO")
        _range_rows(col, layer, "use_frustum_culling", ("frustum_margin", "frustum_margin_fraction"))
        _range_rows(col, layer, "use_distance_culling", ("cull_distance",))
    body = _sub_panel(layout, "show_display", "Viewport Display", layer)
    if body is not None:
        col = _property_column(body)
        col.prop(layer, "display")
        if layer.display == "PROXY":
            col.prop(layer, "proxy_object")
        col.label(text="Renders always show the instances", icon="RENDER_STILL")


CLASSES = (
    CORNER_TILES_PT_tileset,
    CORNER_TILES_PT_tileset_channels,
    CORNER_TILES_UL_examples,
    CORNER_TILES_PT_tileset_examples,
    CORNER_TILES_PT_material,
    CORNER_TILES_UL_scatter_layers,
    CORNER_TILES_PT_scatter,
)
