# SPDX-License-Identifier: GPL-3.0-or-later
"""Scatter layers kept in step with their modifiers (internal to the add-on).

A layer (``Object.corner_tiles_scatter.layers[k]``, ``addon.properties``) names one geometry-nodes
modifier made by :func:`addon.scatter.add_scatter`. This module is what reads and writes a layer
for the UI:

* :func:`push_layer` -- write a layer's settings into its modifier (the ``properties`` update
  callbacks call it, so editing a layer in the panel edits the live scatter), refusing an edit
  that would make too many instances (:func:`request_refusal`);
* :func:`estimate`, :func:`layer_count`, :func:`count_layer` -- the expected and the evaluated
  instance count (the panel shows them; the operators store the evaluated one);
* :func:`empty_reason` -- why a layer makes no instances;
* :func:`quiet` -- a ``with`` block in which layer edits are not pushed (while ``add_scatter``
  fills in a new layer).

It imports ``addon.scatter`` (and below), never the operators, panels or ``addon.api``: the
properties and the operators both use it (docs/architecture.md, "Layers").
"""

from __future__ import annotations

import contextlib

from ..core.errors import CornerTilesError
from ..core.points.hexagonal import expected_points, tile_side_factor
from ..shader_nodes.schema import OBJECT_SCATTER


def _scatter():
    from . import scatter  # imported late: it pulls in core and the node builders

    return scatter


# ----------------------------------------------------------------------------- a layer and its modifier

def layer_modifier(ob, layer):
    """The geometry-nodes modifier a layer names, or None."""
    return ob.modifiers.get(layer.modifier) if layer is not None and layer.modifier else None


def layer_instance(layer):
    """The object or collection a layer scatters."""
    return layer.instance_object if layer.instance_type == "OBJECT" else layer.instance_collection


_pushing = False


@contextlib.contextmanager
def quiet():
    """Layer edits inside the block are not pushed to the modifiers (no update callbacks run)."""
    global _pushing
    old, _pushing = _pushing, True
    try:
        yield
    finally:
        _pushing = old


def _set_quietly(layer, key, value):
    with quiet():
        setattr(layer, key, value)


def _modifier_inputs(mod) -> dict:
    return {it.name: it.identifier for it in mod.node_group.interface.items_tree
            if getattr(it, "item_type", "SOCKET") == "SOCKET" and it.in_out == "INPUT"}


# ----------------------------------------------------------------------------- footprints and counts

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
    limit = getattr(ob, OBJECT_SCATTER).instance_limit
    if layer.instance_count >= 0:
        return layer.instance_count, True, layer.instance_count > limit
    n = estimate(ob, layer)
    return n, False, n is not None and n > limit


_OPTION_TOGGLES = ("use_slope_mask", "use_altitude_mask", "use_facing_mask", "use_proximity_mask",
                   "use_attribute_mask", "use_frustum_culling", "use_distance_culling")


def has_masks_or_culling(layer) -> bool:
    """Whether a mask or culling is on (the estimate then counts more than the scatter makes)."""
    return any(getattr(layer, t) for t in _OPTION_TOGGLES)


#: the live count: after an edit, the layer is counted again once edits pause for this long (s) ...
LIVE_COUNT_DELAY = 0.4
#: ... if the object's scatters are expected to make at most this many instances in all (counting a
#: layer evaluates the object once without its other scatters and once with them)
LIVE_COUNT_MAX = 300_000
_pending: dict = {}  # (object name, modifier name) -> time of the last edit


def schedule_count(ob, layer) -> None:
    """Count ``layer`` again shortly after the last edit (a timer: the panel's *Instances* becomes
    exact without a click), when the object is small enough for that to stay cheap
    (:data:`LIVE_COUNT_MAX`). Without a running event loop (background mode) nothing happens."""
    import time

    import bpy

    if bpy.app.background:
        return
    key = (ob.name, layer.modifier)
    first = key not in _pending
    _pending[key] = time.monotonic()
    if first:
        bpy.app.timers.register(lambda: _live_count(key), first_interval=LIVE_COUNT_DELAY)


def _live_count(key):
    """Timer callback: count the layer if edits paused, else look again later (None: done)."""
    import time

    import bpy

    last = _pending.get(key)
    if last is None:
        return None
    wait = LIVE_COUNT_DELAY - (time.monotonic() - last)
    if wait > 0:
        return wait
    del _pending[key]
    ob = bpy.data.objects.get(key[0])
    settings = getattr(ob, OBJECT_SCATTER, None) if ob is not None else None
    layer = next((ly for ly in settings.layers if ly.modifier == key[1]), None) if settings else None
    if layer is None or layer.instance_count >= 0 or not layer.enabled:
        return None
    total = sum(estimate(ob, ly) or 0 for ly in settings.layers if ly.enabled)
    if total <= LIVE_COUNT_MAX:
        try:
            count_layer(ob, layer)
        except CornerTilesError:
            pass
    return None


def count_layer(ob, layer) -> int | None:
    """Evaluate and store the layer's instance count (not from a draw callback)."""
    mod = layer_modifier(ob, layer)
    if mod is None:
        return None
    n = int(_scatter().scatter_instance_count(ob, mod))
    _set_quietly(layer, "instance_count", n)
    return n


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
    limit = int(getattr(ob, OBJECT_SCATTER).instance_limit)
    if expected > limit:
        return (f"Spacing {s:g} would make about {expected:,.0f} instances, more than the Instance Limit of "
                f"{limit:,}: not applied. Use a larger spacing (or raise the Instance Limit)")
    cells = _scatter().lattice_cells(rect, s * _tile_side_factor(layer_modifier(ob, layer)))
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
    if has_masks_or_culling(layer):
        return "No instances: the masks or the camera culling remove them all (check their ranges)"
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


# ----------------------------------------------------------------------------- layer -> modifier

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
            _revert(layer, mod, changed)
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
    _push_options(layer, put)
    if hasattr(layer, "auto_radius"):
        put("Auto Radius", bool(layer.auto_radius))
        put("Radius", float(layer.radius))
    _scatter().update_camera_drivers(ob, mod)  # Blender 4.2 only (no Camera Info node)
    ob.update_tag()
    schedule_count(ob, layer)
    _scatter().sync_layers(ob)  # last: it may reorder the layer list (moving layers in memory)


def _push_options(layer, put) -> None:
    """Write the layer's masks, culling and display into its modifier (``put(input, value)``)."""
    from . import scatter_nodes as sn
    from .scatter import LAYER_PROPS

    for name, prop in LAYER_PROPS.items():
        value = getattr(layer, prop)
        if name == "Mask Attribute" and not value:
            continue
        put(name, tuple(value) if name == "Facing Direction" else value)
    put("Use Attribute Mask", bool(layer.use_attribute_mask and layer.mask_attribute))
    put("Mask Combine", sn.MASK_COMBINE[layer.mask_combine])
    camera = layer.cull_camera if layer.cull_camera is not None and layer.cull_camera.type == "CAMERA" else None
    put("Use Scene Camera", camera is None)
    put("Camera", camera)
    display = layer.display
    if display == "PROXY" and layer.proxy_object is None:
        display = "BOUNDS"  # a proxy display without a proxy object yet shows bounds
    put("Display", sn.DISPLAY_MODES[display])


def _option_props():
    from .scatter import LAYER_PROPS

    return (*LAYER_PROPS.values(), "mask_combine", "cull_camera", "display")


def layer_options(layer) -> dict:
    """The layer's masks, culling and display settings as {property: value} (read them before the
    layer list grows: adding a layer moves the others in memory, older references then crash)."""
    return {prop: (tuple(v) if prop == "facing_direction" else v)
            for prop in _option_props() for v in (getattr(layer, prop),)}


def copy_options(ob, options: dict, layer) -> None:
    """Give ``layer`` the settings ``options`` (:func:`layer_options` of another layer) and push them."""
    with quiet():
        for prop, value in options.items():
            setattr(layer, prop, value)
    push_layer(ob, layer)


def _revert(layer, mod, changed: str) -> None:
    """Put ``layer.<changed>`` back to the value its modifier still has (no update pushed)."""
    ids = _modifier_inputs(mod)
    if changed == "spacing":
        _set_quietly(layer, "spacing", float(mod[ids["Spacing"]]))
    elif changed == "density":
        _set_quietly(layer, "density", float(mod[ids["Density"]]))
    elif changed == "mode":
        _set_quietly(layer, "mode", "UV" if bool(mod[ids["UV Mode"]]) else "WORLD")
