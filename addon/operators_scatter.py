# SPDX-License-Identifier: GPL-3.0-or-later
"""Operators of the 3D Viewport tab "Scatter": scatter layers on the active object.

A layer (``Object.corner_tiles_scatter.layers[k]``) names one geometry-nodes modifier made by
:func:`addon.api.add_scatter`. The operators add, remove and apply (realize) layers; editing a
layer's parameters in the panel updates its modifier's inputs (the ``properties`` update callbacks
call :func:`addon.layers.push_layer`).

* ``corner_tiles.scatter_add`` -- scatter the selected object (or the object named by ``instance``,
  or the objects of the collection named by ``collection``) on the active object, starting from the active
  layer's settings. Refused with a message when
  the expected count is above the object's instance limit.
* ``corner_tiles.scatter_remove`` -- remove the active layer and its modifier.
* ``corner_tiles.scatter_apply`` -- realize the active layer's instances into a new mesh object.
* ``corner_tiles.scatter_count`` -- evaluate and store the active layer's instance count.

The scatter itself goes through the scripting facade (``addon.api``), which keeps the layer list:
``add_scatter`` appends the layer entry, ``remove_scatter``/``apply_scatter`` drop it. What the panel
shows of a layer (its count, why it is empty) comes from ``addon.layers``, re-exported here for the
panels.
"""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, StringProperty

from ..core.errors import CornerTilesError
from ..core.tiling.formula import mode_name
from ..shader_nodes.schema import OBJECT_SCATTER
from .layers import copy_options, count_layer, layer_modifier, layer_options, quiet
from .layers import empty_reason, has_masks_or_culling, layer_count  # noqa: F401  (for the panels)
from .messages import report_error


def _api():
    from . import api  # the scripting facade (imported late: it pulls in core and the node builders)

    return api


# ----------------------------------------------------------------------------- helpers

def _active_index(st) -> int:
    """Index of the active layer in ``st.layers`` (the stored index, clamped to the list)."""
    return min(st.active_layer_index, len(st.layers) - 1)


def _select_after_removal(st, k: int) -> None:
    """The layer at ``k`` is gone: make its neighbour (or the first layer) active."""
    st.active_layer_index = max(0, min(k, len(st.layers) - 1))


def active_layer(ob):
    st = getattr(ob, OBJECT_SCATTER, None) if ob is not None else None
    if st is None or not len(st.layers):
        return None
    return st.layers[_active_index(st)]


def layer_density(ob, layer):
    """The ``density`` argument of ``add_scatter`` for the layer's density source."""
    src = layer.density_source
    if src == "CONSTANT":
        return float(layer.density)
    if src == "VERTEX_GROUP":
        if not layer.density_vertex_group:
            raise CornerTilesError(f"{ob.name}: choose the vertex group that holds the density")
        return layer.density_vertex_group
    if src == "IMAGE":
        if layer.density_image is None:
            raise CornerTilesError(f"{ob.name}: choose the image that holds the density")
        return layer.density_image
    if not layer.density_attribute:
        raise CornerTilesError(f"{ob.name}: choose the attribute that holds the density")
    return ("ATTRIBUTE", layer.density_attribute)


def layer_kwargs(ob, layer, with_density: bool = True) -> dict:
    """Keyword arguments of ``api.add_scatter`` from a layer's settings."""
    kw = {
        "spacing": float(layer.spacing),
        "seed": int(layer.seed),
        "mode": layer.mode,
        "scale_range": (float(min(layer.scale_min, layer.scale_max)), float(max(layer.scale_min, layer.scale_max))),
        "rotation": layer.rotation,
        "align": float(layer.align_to_normal),
        "viewport_percent": float(layer.viewport_percentage),
    }
    if with_density:
        kw["density"] = layer_density(ob, layer)
    return kw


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
    collection: StringProperty(
        name="Collection",
        description="Collection whose objects are scattered (instead of one object)",
        default="",
    )
    tiling: EnumProperty(
        name="Tiling",
        description="How the point tiles are chosen on the lattice (fixed once the layer exists)",
        items=(
            ("DETERMINISTIC", "Deterministic", "Sector field without clusters of equal tiles"),
            ("STOCHASTIC", "Stochastic", "Independent random corner colors (quicker to set up)"),
        ),
        default="DETERMINISTIC",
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
        if self.collection:
            instance = bpy.data.collections.get(self.collection)
            if instance is None:
                self.report({"ERROR"}, f"There is no collection named {self.collection!r} to scatter")
                return {"CANCELLED"}
        elif self.instance:
            instance = bpy.data.objects.get(self.instance)
            if instance is None:
                self.report({"ERROR"}, f"There is no object named {self.instance!r} to scatter")
                return {"CANCELLED"}
        else:
            instance = _selected_instance(context, ob)
            if instance is None:
                self.report({"ERROR"}, f"Select the object to scatter, then {ob.name} last (active)")
                return {"CANCELLED"}
        # A new layer starts from the active layer's settings (or the defaults).
        template = active_layer(ob)
        kwargs = {"spacing": 0.5, "seed": 0, "mode": "WORLD", "density": None, "scale_range": (1.0, 1.0),
                  "rotation": "NORMAL", "align": 1.0, "viewport_percent": 100.0}
        options = None
        if template is not None:
            kwargs.update(layer_kwargs(ob, template, with_density=False))
            options = layer_options(template)  # now: the new layer moves the others in memory
        try:
            with quiet():  # add_scatter fills in the new layer: no updates while it does
                mod = _api().add_scatter(ob, instance, name=f"Scatter {instance.name}",
                                         tiling=mode_name(self.tiling), max_instances=st.instance_limit,
                                         **kwargs)
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        layer = next((la for la in st.layers if la.modifier == mod.name), None)
        if layer is not None:
            if options is not None:
                copy_options(ob, options, layer)  # masks, culling and display too
            st.active_layer_index = list(st.layers).index(layer)
            try:
                count_layer(ob, layer)
            except CornerTilesError:
                pass
        return {"FINISHED"}


class CORNER_TILES_OT_scatter_count(bpy.types.Operator):
    """Count the instances of the active scatter layer (evaluates the scatter)"""

    bl_idname = "corner_tiles.scatter_count"
    bl_label = "Count Instances"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        ob = context.object
        if ob is None or layer_modifier(ob, active_layer(ob)) is None:
            cls.poll_message_set("The active object has no scatter layer with a modifier")
            return False
        return True

    def execute(self, context):
        ob = context.object
        try:
            n = count_layer(ob, active_layer(ob))
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        self.report({"INFO"}, f"{n:,} instances")
        return {"FINISHED"}


class _LayerOperator:
    """An operator on the active scatter layer of the active object."""

    @classmethod
    def poll(cls, context):
        ob = context.object
        if ob is None or active_layer(ob) is None:
            cls.poll_message_set("The active object has no scatter layer")
            return False
        return True

    @staticmethod
    def _active(context):
        """(object, its scatter settings, active layer index, the layer's modifier or None)."""
        ob = context.object
        st = ob.corner_tiles_scatter
        k = _active_index(st)
        return ob, st, k, layer_modifier(ob, st.layers[k])


class CORNER_TILES_OT_scatter_remove(_LayerOperator, bpy.types.Operator):
    """Remove the active scatter layer and its modifier"""

    bl_idname = "corner_tiles.scatter_remove"
    bl_label = "Remove Scatter Layer"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        ob, st, k, mod = self._active(context)
        if mod is None:  # its modifier was deleted by hand: only the list entry is left
            st.layers.remove(k)
        else:
            try:
                _api().remove_scatter(ob, mod)  # drops the layer entry too
            except (CornerTilesError, OSError) as err:
                return report_error(self, err)
        _select_after_removal(st, k)
        return {"FINISHED"}


class CORNER_TILES_OT_scatter_apply(_LayerOperator, bpy.types.Operator):
    """Make the active scatter layer real: its instances become a new mesh object, the modifier goes"""

    bl_idname = "corner_tiles.scatter_apply"
    bl_label = "Apply Scatter Layer"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        ob, st, k, mod = self._active(context)
        if mod is None:
            self.report({"ERROR"}, f"The modifier of scatter layer {st.layers[k].name!r} is gone")
            return {"CANCELLED"}
        try:
            real = _api().apply_scatter(ob, mod)  # removes the modifier and its layer entry
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        _select_after_removal(st, k)
        self.report({"INFO"}, f"Instances realized into {real.name}")
        return {"FINISHED"}


CLASSES = (
    CORNER_TILES_OT_scatter_add,
    CORNER_TILES_OT_scatter_count,
    CORNER_TILES_OT_scatter_remove,
    CORNER_TILES_OT_scatter_apply,
)
