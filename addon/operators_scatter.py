# SPDX-License-Identifier: GPL-3.0-or-later
"""Operators of the 3D Viewport tab "Scatter": scatter layers on the active object.

A layer (``Object.corner_tiles_scatter.layers[k]``) names one geometry-nodes modifier made by
:func:`addon.scatter.add_scatter`. The operators add, remove and apply (realize) layers; editing a
layer's parameters in the panel updates its modifier's inputs (``properties`` update callbacks call
:func:`push_layer`).

* ``corner_tiles.scatter_add`` -- scatter the selected object (or the object named by ``instance``,
  or the objects of the collection named by ``collection``) on the active object, starting from the active
  layer's settings. Refused with a message when
  the expected count is above the object's instance limit.
* ``corner_tiles.scatter_remove`` -- remove the active layer and its modifier.
* ``corner_tiles.scatter_apply`` -- realize the active layer's instances into a new mesh object.
* ``corner_tiles.scatter_count`` -- evaluate and store the active layer's instance count.

``addon.scatter`` keeps the layer list itself: ``add_scatter`` appends the layer entry,
``remove_scatter``/``apply_scatter`` drop it.
"""

from __future__ import annotations

import math

import bpy
from bpy.props import EnumProperty, StringProperty

from ..core.errors import CornerTilesError
from ..core.formula import mode_name
from ..core.points.hexagonal import expected_points, tile_side_factor
from ..shader_nodes.schema import OBJECT_SCATTER
from .messages import report_error


def _scatter():
    from . import scatter  # the scatter engineer's module (imported late: pulls in core + nodes)

    return scatter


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
        return layer.density_vertex_group
    if src == "IMAGE":
        if layer.density_image is None:
            raise CornerTilesError(f"{ob.name}: choose the image that holds the density")
        return layer.density_image
    if not layer.density_attribute:
        raise CornerTilesError(f"{ob.name}: choose the attribute that holds the density")
    return ("ATTRIBUTE", layer.density_attribute)


def layer_kwargs(ob, layer, with_density: bool = True) -> dict:
    """Keyword arguments of ``scatter.add_scatter`` from a layer's settings."""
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


def estimate(ob, layer) -> int | None:
    """Expected instance count of the layer (``scatter.estimate_count``), None if it cannot tell."""
    try:  # as scatter.estimate_count, with the footprint remembered instead of read from every vertex
        dens = float(layer.density) if layer.density_source == "CONSTANT" else 1.0
        return _scatter().count_in_footprint(_cached_footprint(ob, "WORLD"), float(layer.spacing), dens)
    except CornerTilesError:
        return None


def layer_count(ob, layer):
    """(count, exact?, above the object's instance limit?) for the panel.

    The exact count needs an evaluation (``scatter.scatter_instance_count``), which a panel must not
    run while drawing: it is stored in ``layer.instance_count`` by the operators (-1: not counted
    since the last change) and the estimate is shown meanwhile.
    """
    limit = ob.corner_tiles_scatter.instance_limit
    if layer.instance_count >= 0:
        return layer.instance_count, True, layer.instance_count > limit
    n = estimate(ob, layer)
    return n, False, n is not None and n > limit


def count_layer(ob, layer) -> int | None:
    """Evaluate and store the layer's instance count (not from a draw callback)."""
    mod = layer_modifier(ob, layer)
    if mod is None:
        return None
    n = int(_scatter().scatter_instance_count(ob, mod))
    _set_quietly(layer, "instance_count", n)
    return n


_pushing = False


def _set_quietly(layer, key, value):
    global _pushing
    old, _pushing = _pushing, True
    try:
        setattr(layer, key, value)
    finally:
        _pushing = old


def _modifier_inputs(mod) -> dict:
    return {it.name: it.identifier for it in mod.node_group.interface.items_tree
            if getattr(it, "item_type", "SOCKET") == "SOCKET" and it.in_out == "INPUT"}


_FOOTPRINTS: dict = {}  # mesh signature -> footprint, so redraws do not read every vertex again
_PROBES = 32  # vertices sampled into the signature


def _mesh_signature(ob, mode: str) -> tuple:
    """What a footprint depends on, read cheaply: the object, its mesh, the matrix, the vertex count,
    the UV map, and a sample of vertex positions (an edit that moves the mesh changes them)."""
    me = ob.data
    n = len(me.vertices)
    step = max(1, n // _PROBES)
    probe = tuple(tuple(me.vertices[k].co) for k in range(0, n, step))
    uv = me.uv_layers.active.name if mode == "UV" and me.uv_layers.active is not None else ""
    return (ob.as_pointer(), me.as_pointer(), mode, n, uv, tuple(map(tuple, ob.matrix_world)), probe)


def _cached_footprint(ob, mode: str):
    """(x0, y0, x1, y1) of the object in world XY or UV, remembered per mesh signature (panels draw
    often; reading every vertex each time made large meshes slow to draw). CornerTilesError if none."""
    if ob is None or ob.type != "MESH":
        raise CornerTilesError("not a mesh")
    key = _mesh_signature(ob, mode)
    rect = _FOOTPRINTS.get(key)
    if rect is None:
        rect = _scatter().world_footprint(ob) if mode == "WORLD" else _scatter().uv_footprint(ob)[:4]
        if len(_FOOTPRINTS) > 256:
            _FOOTPRINTS.clear()
        _FOOTPRINTS[key] = rect
    return rect


def _footprint(ob, layer):
    """(x0, y0, x1, y1) the layer scatters over (world XY or UV bounding box), None if unknown."""
    try:
        return _cached_footprint(ob, "WORLD" if layer.mode == "WORLD" else "UV")
    except CornerTilesError:
        return None


def _tile_side_factor(mod) -> float:
    """Tile side / spacing of the modifier's point tile set (stored on its point-tile object)."""
    from ..shader_nodes.schema import TILE_SIDE_KEY

    ng = mod.node_group if mod is not None else None
    for n in (ng.nodes if ng is not None else ()):
        ob = n.inputs["Object"].default_value if n.bl_idname == "GeometryNodeObjectInfo" else None
        if ob is not None and TILE_SIDE_KEY in ob:
            return float(ob[TILE_SIDE_KEY])
    from ..core.points.region import resolve_pointtiles

    pt = resolve_pointtiles(None, None)  # the bundled set every scatter uses by default
    return tile_side_factor(pt.mean_points)


def request_refusal(ob, layer) -> str | None:
    """Why the scatter cannot take the layer's settings (a sentence for the panel), or None.

    The same limits as ``scatter.add_scatter``: at most the object's Instance Limit of expected
    instances, and at most ``scatter_nodes.MAX_CELLS`` lattice cells (beyond them the node group
    would build nothing after seconds of work and gigabytes of memory)."""
    from . import scatter_nodes as sn

    rect = _footprint(ob, layer)
    if rect is None:
        return None
    s = float(layer.spacing)
    area = _scatter()._area(rect)
    dens = float(layer.density) if layer.density_source == "CONSTANT" else 1.0
    expected = expected_points(area, s) * dens
    limit = int(ob.corner_tiles_scatter.instance_limit)
    if expected > limit:
        return (f"Spacing {s:g} would make about {expected:,.0f} instances, more than the Instance Limit of "
                f"{limit:,}: not applied. Use a larger spacing (or raise the Instance Limit)")
    side = s * _tile_side_factor(layer_modifier(ob, layer))
    cells = (math.floor(rect[2] / side) - math.floor(rect[0] / side) + 3) * \
        (math.floor(rect[3] / side) - math.floor(rect[1] / side) + 3)
    if cells > sn.MAX_CELLS:
        return (f"Spacing {s:g} would need {cells:,} lattice cells, more than a scatter handles "
                f"({sn.MAX_CELLS:,}): not applied. Use a larger spacing or split the surface")
    return None


def empty_reason(ob, layer) -> str:
    """Why a layer makes no instances, for the panel."""
    if layer.density_source == "CONSTANT" and layer.density <= 0.0:
        return "No instances: Density is 0"
    if layer.viewport_percentage <= 0.0:
        return "No instances in the viewport: Viewport Display is 0% (renders keep them)"
    rect = _footprint(ob, layer)
    if rect is not None:
        w, h = rect[2] - rect[0], rect[3] - rect[1]
        expected = expected_points(_scatter()._area(rect), layer.spacing)
        if expected < 1.0 or layer.spacing > max(w, h):
            unit = "UV units" if layer.mode == "UV" else "m"
            return (f"No instances: the spacing ({layer.spacing:g}) is larger than the surface "
                    f"({w:.3g} x {h:.3g} {unit}); use a smaller spacing")
    if layer.mode == "WORLD":
        return "No instances: world mode drops points straight down; is the surface facing up?"
    return "No instances: check the density source and the UV map"


# layer properties that change how many instances a scatter makes: refused when too many
_SIZE_PROPS = ("spacing", "density", "mode")


def push_layer(ob, layer, changed: str | None = None) -> None:
    """Write a layer's settings into its modifier's inputs (update callback of the layer
    properties, so editing a layer in the panel edits the live scatter).

    Settings that are not complete yet (a density source without its vertex group, say) are left
    out; the modifier keeps its previous value for them. An edit of ``changed`` (spacing, density,
    mode) that would make more instances than the object's Instance Limit (or more lattice cells
    than the node group handles) is not applied: the property goes back to what the modifier has,
    and ``layer.status`` says why (the panel shows it).
    """
    if _pushing:
        return
    mod = layer_modifier(ob, layer)
    if mod is None or mod.node_group is None:
        return
    if changed in _SIZE_PROPS:
        why = request_refusal(ob, layer)
        if why is not None:
            _revert(ob, layer, mod, changed)
            _set_quietly(layer, "status", why)
            return
    if layer.status:
        _set_quietly(layer, "status", "")
    _set_quietly(layer, "instance_count", -1)  # outdated
    mod.show_viewport = bool(layer.enabled)
    mod.show_render = bool(layer.enabled)
    ids = _modifier_inputs(mod)

    def put(name, value):
        if name in ids:
            mod[ids[name]] = value

    put("Spacing", float(layer.spacing))
    put("Seed", int(layer.seed))
    put("UV Mode", layer.mode == "UV")
    put("Scale Min", float(min(layer.scale_min, layer.scale_max)))
    put("Scale Max", float(max(layer.scale_min, layer.scale_max)))
    put("Rotation Mode", {"NONE": 0, "NORMAL": 1, "Z": 2}[layer.rotation])
    put("Align to Normal", float(layer.align_to_normal))
    put("Viewport Percent", float(layer.viewport_percentage))
    instance = layer_instance(layer)
    if instance is not None and instance != ob:
        use_coll = layer.instance_type == "COLLECTION"
        put("Use Collection", use_coll)
        put("Instance Collection" if use_coll else "Instance Object", instance)
    dens = ids.get("Density")
    src = layer.density_source
    attr = (layer.density_vertex_group if src == "VERTEX_GROUP" else
            layer.density_attribute if src == "ATTRIBUTE" else "")
    if src == "CONSTANT":
        put("Density", float(layer.density))
    if dens is not None and (src in ("CONSTANT", "IMAGE") or attr):
        mod[dens + "_use_attribute"] = bool(attr)
        if attr:
            mod[dens + "_attribute_name"] = attr
        else:
            put("Density", float(layer.density) if src == "CONSTANT" else 1.0)
    if src == "IMAGE" and layer.density_image is not None:
        put("Use Density Image", True)
        put("Density Image", layer.density_image)
    elif src != "IMAGE":
        put("Use Density Image", False)
    ob.update_tag()


def _revert(ob, layer, mod, changed: str) -> None:
    """Put ``layer.<changed>`` back to the value its modifier still has (no update pushed)."""
    ids = _modifier_inputs(mod)
    if changed == "spacing":
        _set_quietly(layer, "spacing", float(mod[ids["Spacing"]]))
    elif changed == "density":
        _set_quietly(layer, "density", float(mod[ids["Density"]]))
    elif changed == "mode":
        _set_quietly(layer, "mode", "UV" if bool(mod[ids["UV Mode"]]) else "WORLD")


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
        global _pushing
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
        if template is not None:
            kwargs.update(layer_kwargs(ob, template, with_density=False))
        _pushing = True  # add_scatter fills in the new layer: no updates while it does
        try:
            mod = _scatter().add_scatter(ob, instance, name=f"Scatter {instance.name}",
                                         tiling=mode_name(self.tiling), max_instances=st.instance_limit,
                                         **kwargs)
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        finally:
            _pushing = False
        layer = next((la for la in st.layers if la.modifier == mod.name), None)
        if layer is not None:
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
                _scatter().remove_scatter(ob, mod)  # drops the layer entry too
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
            real = _scatter().apply_scatter(ob, mod)  # removes the modifier and its layer entry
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
