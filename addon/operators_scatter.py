"""Operators of the 3D Viewport tab "Scatter": scatter layers on the active object.

A layer (``Object.corner_tiles_scatter.layers[k]``) names one geometry-nodes modifier made by
:func:`addon.scatter.add_scatter`. The operators add, remove and apply (realize) layers; editing a
layer's parameters in the panel updates its modifier (``properties`` update callbacks call
:func:`push_layer`).

* ``corner_tiles.scatter_add`` -- scatter the selected object (or the layer's instance) on the
  active object. Refused with a message when the estimated count is above the object's instance
  limit.
* ``corner_tiles.scatter_remove`` -- remove the active layer and its modifier.
* ``corner_tiles.scatter_apply`` -- realize the active layer's instances into the mesh.
"""

from __future__ import annotations

import bpy
from bpy.props import StringProperty

from ..core.errors import CornerTilesError


def _scatter():
    from . import scatter  # the scatter engineer's module (imported late: pulls in core + nodes)

    return scatter


# ----------------------------------------------------------------------------- helpers

def active_layer(ob):
    st = getattr(ob, "corner_tiles_scatter", None) if ob is not None else None
    if st is None or not len(st.layers):
        return None
    k = min(st.active_layer_index, len(st.layers) - 1)
    return st.layers[k]


def layer_modifier(ob, layer):
    return ob.modifiers.get(layer.modifier) if layer is not None and layer.modifier else None


def layer_instance(layer):
    return layer.instance_object if layer.instance_type == "OBJECT" else layer.instance_collection


def layer_density(ob, layer):
    """The ``density`` argument of ``add_scatter`` for the layer's density source."""
    src = layer.density_source
    if src == "CONSTANT":
        return float(layer.density)
    if src == "VERTEX_GROUP":
        if not layer.density_vertex_group:
            raise CornerTilesError(f"{ob.name}: choose the vertex group that holds the density")
        return ("VERTEX_GROUP", layer.density_vertex_group)
    if src == "IMAGE":
        if layer.density_image is None:
            raise CornerTilesError(f"{ob.name}: choose the image that holds the density")
        return layer.density_image
    if not layer.density_attribute:
        raise CornerTilesError(f"{ob.name}: choose the attribute that holds the density")
    return ("ATTRIBUTE", layer.density_attribute)


def layer_kwargs(ob, layer) -> dict:
    """Keyword arguments of ``scatter.add_scatter`` from a layer's settings."""
    return {
        "spacing": float(layer.spacing),
        "seed": int(layer.seed),
        "mode": layer.mode,
        "density": layer_density(ob, layer),
        "scale_range": (float(layer.scale_min), float(layer.scale_max)),
        "rotation": layer.rotation,
        "align": float(layer.align_to_normal),
        "viewport_percent": float(layer.viewport_percentage),
    }


def layer_count(ob, layer):
    """(instances of the layer's modifier or None, above the object's instance limit?)."""
    mod = layer_modifier(ob, layer)
    if mod is None:
        return None, False
    try:
        count = int(_scatter().scatter_instance_count(ob, mod))
    except (CornerTilesError, ImportError, AttributeError):
        return None, False
    return count, count > ob.corner_tiles_scatter.instance_limit


def estimate(ob, layer) -> int | None:
    try:
        return int(_scatter().estimate_count(ob, float(layer.spacing), layer_density(ob, layer)))
    except (ImportError, AttributeError):
        return None


_pushing = False


def push_layer(ob, layer) -> None:
    """Write a layer's settings into its modifier (update callback of the layer properties).

    ``add_scatter`` with the modifier's name updates that modifier in place. Errors (a half-chosen
    density source, say) leave the modifier as it was; the panel shows the layer as is.
    """
    global _pushing
    if _pushing:
        return
    mod = layer_modifier(ob, layer)
    if mod is None:
        mod_show = None
    else:
        mod_show = bool(layer.enabled)
        mod.show_viewport = mod_show
        mod.show_render = mod_show
    instance = layer_instance(layer)
    if mod is None or instance is None:
        return
    _pushing = True
    try:
        _scatter().add_scatter(ob, instance, name=mod.name, **layer_kwargs(ob, layer))
    except CornerTilesError as err:
        print(f"Corner Tiles: scatter layer {layer.name!r} not updated: {err}")
    finally:
        _pushing = False


def _selected_instance(context, target):
    for ob in context.selected_objects:
        if ob is not target:
            return ob
    return None


# ----------------------------------------------------------------------------- operators

class CORNER_TILES_OT_scatter_add(bpy.types.Operator):
    """Scatter the selected object on the active object as a new scatter layer"""

    bl_idname = "corner_tiles.scatter_add"
    bl_label = "Add Scatter Layer"
    bl_options = {"REGISTER", "UNDO"}

    instance: StringProperty(
        name="Instance",
        description="Object to scatter (empty: the selected object that is not the active one)",
        default="",
    )

    @classmethod
    def poll(cls, context):
        ob = context.object
        if ob is None:
            cls.poll_message_set("Select the object to scatter on first")
            return False
        if ob.type != "MESH":
            cls.poll_message_set(f"{ob.name} is not a mesh; scatter on a mesh object")
            return False
        if ob.library is not None:
            cls.poll_message_set(f"{ob.name} is linked from a library and cannot be changed")
            return False
        return True

    def execute(self, context):
        ob = context.object
        st = ob.corner_tiles_scatter
        if self.instance:
            instance = bpy.data.objects.get(self.instance)
            if instance is None:
                self.report({"ERROR"}, f"There is no object named {self.instance!r} to scatter")
                return {"CANCELLED"}
        else:
            instance = _selected_instance(context, ob)
            if instance is None:
                self.report({"ERROR"}, f"Select the object to scatter, then {ob.name} last (active)")
                return {"CANCELLED"}
        if instance is ob:
            self.report({"ERROR"}, f"{ob.name} cannot be scattered on itself")
            return {"CANCELLED"}
        # Defaults of a new layer, or the settings of the active layer as a starting point.
        template = active_layer(ob)
        global _pushing
        _pushing = True  # the layer's update callbacks must not run before its modifier exists
        try:
            layer = st.layers.add()
            if template is not None and template != layer:
                for key in ("mode", "spacing", "seed", "scale_min", "scale_max", "rotation",
                            "align_to_normal", "viewport_percentage"):
                    setattr(layer, key, getattr(template, key))
            layer.instance_type = "OBJECT"
            layer.instance_object = instance
            layer.name = instance.name
        finally:
            _pushing = False
        try:
            kwargs = layer_kwargs(ob, layer)
            n = estimate(ob, layer)
            if n is not None and n > st.instance_limit:
                raise CornerTilesError(
                    f"About {n:,} instances of {instance.name} would be scattered on {ob.name}, above the "
                    f"limit of {st.instance_limit:,}; increase the spacing or raise the limit")
            mod = _scatter().add_scatter(ob, instance, **kwargs)
        except CornerTilesError as err:
            st.layers.remove(len(st.layers) - 1)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        layer.modifier = mod.name
        st.active_layer_index = len(st.layers) - 1
        return {"FINISHED"}


class _LayerOperator:
    @classmethod
    def poll(cls, context):
        ob = context.object
        if ob is None or active_layer(ob) is None:
            cls.poll_message_set("The active object has no scatter layer")
            return False
        return True


class CORNER_TILES_OT_scatter_remove(_LayerOperator, bpy.types.Operator):
    """Remove the active scatter layer and its modifier"""

    bl_idname = "corner_tiles.scatter_remove"
    bl_label = "Remove Scatter Layer"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        ob = context.object
        st = ob.corner_tiles_scatter
        k = min(st.active_layer_index, len(st.layers) - 1)
        mod = layer_modifier(ob, st.layers[k])
        if mod is not None:
            try:
                _scatter().remove_scatter(ob, mod)
            except CornerTilesError as err:
                self.report({"ERROR"}, str(err))
                return {"CANCELLED"}
        st.layers.remove(k)
        st.active_layer_index = max(0, min(k, len(st.layers) - 1))
        return {"FINISHED"}


class CORNER_TILES_OT_scatter_apply(_LayerOperator, bpy.types.Operator):
    """Make the active scatter layer real: its instances become part of the mesh"""

    bl_idname = "corner_tiles.scatter_apply"
    bl_label = "Apply Scatter Layer"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        ob = context.object
        st = ob.corner_tiles_scatter
        k = min(st.active_layer_index, len(st.layers) - 1)
        mod = layer_modifier(ob, st.layers[k])
        if mod is None:
            self.report({"ERROR"}, f"The modifier of scatter layer {st.layers[k].name!r} is gone")
            return {"CANCELLED"}
        try:
            _scatter().apply_scatter(ob, mod)
        except CornerTilesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        st.layers.remove(k)
        st.active_layer_index = max(0, min(k, len(st.layers) - 1))
        return {"FINISHED"}


CLASSES = (
    CORNER_TILES_OT_scatter_add,
    CORNER_TILES_OT_scatter_remove,
    CORNER_TILES_OT_scatter_apply,
)
