# SPDX-License-Identifier: GPL-3.0-or-later
"""Scatter API: tiled blue-noise instances on a mesh as a live geometry-nodes modifier.

Public functions (scripts and the UI operators call these through ``addon.api``; tests directly):

* :func:`add_scatter` -- add a scatter modifier to a mesh object, returns the ``NodesModifier``; its
  arguments are checked once into a frozen :class:`ScatterSettings`, which the steps read;
* :func:`remove_scatter` -- remove it again (and the shared data when nothing uses it any more);
* :func:`apply_scatter` -- realize the instances into a new mesh object, remove the modifier;
* :func:`scatter_instance_count` -- number of instances the modifier makes (evaluated);
* :func:`estimate_count` -- expected number of instances before building anything.

The node group (:mod:`.scatter_nodes`) does all the work at evaluation time from data stored in the
file, so a saved .blend shows the same instances in a Blender without this add-on.

Conventions: world mode scatters over the object's world-space XY bounding box ``[x0, x1) x [y0, y1)``
exactly like ``core.points.region.points_in_region(pt, x0, y0, x1, y1, spacing, seed, tiling)``, then
drops every point straight down (-Z) onto the surface. UV mode does the same over the UV bounding
box, with ``spacing`` in UV units, and maps the points with Sample UV Surface.
"""

from __future__ import annotations

import contextlib
import math
import re
import warnings
from dataclasses import dataclass
from typing import Any

import bpy

from ..core import validate
from ..core.errors import CornerTilesError
from ..core.points.hexagonal import expected_points, tile_side_factor
from ..shader_nodes.compat import (clear_camera_drivers, drive_camera, evaluated_instance_count,
                                   evaluated_point_count, has_camera_info)
from ..shader_nodes.ops import nested_groups, remove_unused_groups
from . import scatter_nodes as sn
from .limits import check_spacing

DEFAULT_LIMIT = 2_000_000  # refuse (unless force=True) above this many expected instances
MODES = ("WORLD", "UV")
ROTATIONS = tuple(sn.ROTATION_MODES)


# ----------------------------------------------------------------------------- helpers

def _inputs(ng) -> dict:
    return {it.name: it.identifier for it in ng.interface.items_tree
            if getattr(it, "item_type", "SOCKET") == "SOCKET" and it.in_out == "INPUT"}


def _check_target(target):
    if not isinstance(target, bpy.types.Object) or target.type != "MESH":
        what = getattr(target, "name", repr(target))
        raise CornerTilesError(f"the scatter target must be a mesh object, not {what!r}")
    if len(target.data.polygons) == 0:
        raise CornerTilesError(f"the mesh of {target.name!r} has no faces, so there is no surface to scatter on")


def _check_spacing(spacing) -> float:
    return check_spacing(spacing)  # core.validate.spacing, within the range of the panel's Spacing field


def _number(what, value, lo, hi) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CornerTilesError(f"{what} must be a number from {lo:g} to {hi:g}, not {value!r}") from None
    if not lo <= v <= hi:
        raise CornerTilesError(f"{what} must be a number from {lo:g} to {hi:g}, not {value!r}")
    return v


def world_footprint(target):
    """World-space XY bounding box (x0, y0, x1, y1) of the target's vertices."""
    import numpy as np

    me = target.data
    n = len(me.vertices)
    if n == 0:
        raise CornerTilesError(f"the mesh of {target.name!r} has no vertices")
    co = np.empty(3 * n, np.float64)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(target.matrix_world, np.float64)
    w = co @ m[:3, :3].T + m[:3, 3]
    return float(w[:, 0].min()), float(w[:, 1].min()), float(w[:, 0].max()), float(w[:, 1].max())


def uv_footprint(target, uv_map: str | None = None):
    import numpy as np

    me = target.data
    layer = me.uv_layers.get(uv_map) if uv_map else me.uv_layers.active
    if layer is None:
        raise CornerTilesError(
            f"{target.name!r} has no UV map{f' named {uv_map!r}' if uv_map else ''}; UV mode needs UVs "
            "(unwrap the mesh, or use world mode)")
    uv = np.empty(2 * len(layer.data), np.float64)
    layer.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    return float(uv[:, 0].min()), float(uv[:, 1].min()), float(uv[:, 0].max()), float(uv[:, 1].max()), layer.name


def _area(rect) -> float:
    """Area of the rectangle; 0 when one side is negligible next to the other (a vertical wall)."""
    x0, y0, x1, y1 = rect[:4]
    w, h = max(0.0, x1 - x0), max(0.0, y1 - y0)
    if min(w, h) <= 1e-7 * max(w, h):
        return 0.0
    return w * h


def estimate_count(target, spacing, density=1.0) -> int:
    """Expected instance count of a world-mode scatter: footprint area * 2 / (sqrt(3) spacing^2) * density."""
    _check_target(target)
    return count_in_footprint(world_footprint(target), spacing, density)


def count_in_footprint(rect, spacing, density=1.0) -> int:
    """Expected instance count over the footprint ``rect`` (x0, y0, x1, y1) at ``spacing`` and a
    constant ``density`` (a vertex group, image or attribute counts as 1)."""
    s = _check_spacing(spacing)
    d = float(density) if isinstance(density, (int, float)) else 1.0
    return int(round(expected_points(_area(rect), s) * d))


def _resolve_pointtiles(pointtiles):
    from ..core.points.region import resolve_pointtiles
    return resolve_pointtiles(pointtiles, None)


def is_scatter_modifier(mod) -> bool:
    ng = getattr(mod, "node_group", None)
    return getattr(mod, "type", "") == "NODES" and ng is not None and ng.name.startswith(sn.GROUP_PREFIX)


# ----------------------------------------------------------------------------- the options object

#: lattice color modes a scatter takes (semi-stochastic needs probability maps: tiling materials only)
TILINGS = ("deterministic", "stochastic")
#: where the density of a scatter comes from (the layer's ``density_source`` items)
DENSITY_SOURCES = ("CONSTANT", "VERTEX_GROUP", "ATTRIBUTE", "IMAGE")


@dataclass(frozen=True)
class ScatterSettings:
    """The checked arguments of one :func:`add_scatter` call, built once by :meth:`from_arguments`
    and read by the steps that make the scatter (:func:`_make_scatter`, :func:`_add_layer`).

    ``density`` is the argument as given; ``density_source`` says what it is (one of
    :data:`DENSITY_SOURCES`), with the constant in ``density_value`` (1.0 unless CONSTANT), the
    vertex group or attribute name in ``density_attribute`` and the image in ``density_image``.
    ``pick_weights``: one weight per child in :func:`pick_order`, or None (even picks).
    """

    instance: Any  # bpy.types.Object or bpy.types.Collection
    use_collection: bool
    spacing: float
    seed: int
    mode: str  # one of MODES
    tiling: str  # one of TILINGS
    density: Any
    density_source: str
    density_value: float
    density_attribute: str | None
    density_image: Any
    scale_min: float
    scale_max: float
    rotation: str  # one of ROTATIONS
    align: float
    viewport_percent: float
    keep_surface: bool
    pick_weights: tuple[float, ...] | None
    name: str | None
    pointtiles: Any
    uv_map: str | None
    max_instances: int | None
    force: bool

    @classmethod
    def from_arguments(cls, target, instance, spacing=1.0, seed=0, mode="WORLD", density=None,
                       scale_range=(1.0, 1.0), rotation="NORMAL", align=1.0, viewport_percent=100.0, name=None, *,
                       tiling="deterministic", pointtiles=None, uv_map=None, keep_surface=True,
                       max_instances=DEFAULT_LIMIT, force=False, weights=None) -> ScatterSettings:
        """Check the arguments of :func:`add_scatter` (same names and defaults) in the order it
        always did; the first bad one raises a :class:`CornerTilesError` naming it."""
        _check_target(target)
        s = _check_spacing(spacing)
        seed_i = validate.node_seed(seed, "the scatter seed")
        mode = str(mode).upper()
        if mode not in MODES:
            raise CornerTilesError(f"unknown scatter mode {mode!r}; use 'WORLD' or 'UV'")
        rotation = str(rotation).upper()
        if rotation not in ROTATIONS:
            raise CornerTilesError(f"unknown rotation {rotation!r}; use one of {', '.join(ROTATIONS)}")
        use_collection = _checked_instance(target, instance)
        pick_weights = tuple(_pick_weights(instance, weights)) if weights is not None else None
        smin, smax = _checked_scale_range(scale_range)
        align = _number("align", align, 0.0, 1.0)
        viewport_percent = _number("viewport_percent", viewport_percent, 0.0, 100.0)
        source, value, attribute, image = _checked_density(target, density)
        return cls(instance=instance, use_collection=use_collection, spacing=s, seed=seed_i, mode=mode,
                   tiling=_checked_tiling(tiling), density=density, density_source=source, density_value=value,
                   density_attribute=attribute, density_image=image, scale_min=smin, scale_max=smax,
                   rotation=rotation, align=align, viewport_percent=viewport_percent, keep_surface=keep_surface,
                   pick_weights=pick_weights, name=name, pointtiles=pointtiles, uv_map=uv_map,
                   max_instances=max_instances, force=force)

    @property
    def constant_fraction(self) -> float:
        """The share of the points kept everywhere (a vertex group, image or attribute counts as 1)."""
        return self.density_value if self.density_source == "CONSTANT" else 1.0


def _checked_instance(target, instance) -> bool:
    """True when ``instance`` is a collection (its children are scattered), False for an object."""
    if isinstance(instance, bpy.types.Object):
        if instance == target:
            raise CornerTilesError(f"{target.name!r} cannot scatter copies of itself")
        return False
    if isinstance(instance, bpy.types.Collection):
        if len(instance.all_objects) == 0:
            raise CornerTilesError(f"the collection {instance.name!r} is empty: nothing to scatter")
        if target.name in instance.all_objects:
            raise CornerTilesError(f"the collection {instance.name!r} holds the target {target.name!r} itself")
        return True
    raise CornerTilesError(f"the instance must be an object or a collection, not {instance!r}")


def _checked_scale_range(scale_range) -> tuple[float, float]:
    try:
        smin, smax = (float(v) for v in scale_range)
    except (TypeError, ValueError):
        raise CornerTilesError(f"scale_range must be two numbers (min, max), not {scale_range!r}") from None
    if not (0 <= smin <= smax) or not math.isfinite(smax):
        raise CornerTilesError(f"scale_range must satisfy 0 <= min <= max, not {scale_range!r}")
    return smin, smax


def _checked_density(target, density) -> tuple[str, float, str | None, Any]:
    """(source, constant value, vertex group or attribute name, image) of a ``density`` argument."""
    if density is None:
        return "CONSTANT", 1.0, None, None
    if isinstance(density, bool):
        raise CornerTilesError("density must be a number, a vertex group, an image or ('ATTRIBUTE', name), "
                               f"not {density!r}")
    if isinstance(density, (int, float)):
        value = float(density)
        if not 0.0 <= value <= 1.0:
            raise CornerTilesError(f"a constant density must be from 0 to 1, not {density!r}")
        return "CONSTANT", value, None, None
    if isinstance(density, str):
        if density not in target.vertex_groups:
            raise CornerTilesError(f"{target.name!r} has no vertex group named {density!r}")
        return "VERTEX_GROUP", 1.0, density, None
    if isinstance(density, bpy.types.Image):
        if density.size[0] == 0 or density.size[1] == 0:
            raise CornerTilesError(f"the density image {density.name!r} has no pixels (missing file?)")
        return "IMAGE", 1.0, None, density
    if isinstance(density, (tuple, list)) and len(density) == 2 and str(density[0]).upper() == "ATTRIBUTE":
        aname = str(density[1])
        if target.data.attributes.get(aname) is None:
            raise CornerTilesError(f"the mesh of {target.name!r} has no attribute named {aname!r}")
        return "ATTRIBUTE", 1.0, aname, None
    raise CornerTilesError(f"density must be None, a number, a vertex group name, an image or "
                           f"('ATTRIBUTE', name), not {density!r}")


def _checked_tiling(tiling) -> str:
    """The one name of the lattice color mode (``core.validate.tiling_mode``), one of :data:`TILINGS`."""
    t = validate.tiling_mode(tiling, "the scatter tiling")
    if t not in TILINGS:
        raise CornerTilesError(f"the scatter tiling must be {' or '.join(TILINGS)}, not {tiling!r}: a "
                               f"{t} tiling needs probability maps, which only tiling materials take")
    return t


# ----------------------------------------------------------------------------- API

def add_scatter(target, instance, spacing=1.0, seed=0, mode="WORLD", density=None, scale_range=(1.0, 1.0),
                rotation="NORMAL", align=1.0, viewport_percent=100.0, name=None, *,
                tiling="deterministic", pointtiles=None, uv_map=None, keep_surface=True,
                max_instances=DEFAULT_LIMIT, force=False, weights=None, masks=None, culling=None, display=None,
                radius=None):
    """Add a tiled scatter of ``instance`` (object or collection) on mesh object ``target``.

    ``density``: None (all points), a float in [0, 1], a vertex-group name, a ``bpy.types.Image``
    (world mode: stretched over the footprint, row 0 at the south edge; UV mode: over the UVs), or
    ``("ATTRIBUTE", name)`` (a float attribute of the mesh). A point is kept iff its rank < density.
    ``tiling``: lattice color mode ("deterministic" | "stochastic"); ``pointtiles``: a point tile
    set, a path or None (bundled C=2 FPO set). Requests above ``max_instances`` expected instances
    raise unless ``force=True`` (then only a warning). ``weights`` (collections only): how often
    each child is picked, a mapping ``{object name: weight}`` (missing names: 1) or a sequence in
    :func:`pick_order`; at most 8 children. ``masks``, ``culling``, ``display``: keyword dicts of
    :func:`set_layer_masks`, :func:`set_culling` and :func:`set_display` (None: off / FULL).
    Returns the ``NodesModifier``.

    The steps: check the arguments (:class:`ScatterSettings`), find the footprint, refuse a request
    too large for the limit or the node group, then make the modifier and its layer, removing
    everything made on any failure.
    """
    settings = ScatterSettings.from_arguments(
        target, instance, spacing, seed, mode, density, scale_range, rotation, align, viewport_percent, name,
        tiling=tiling, pointtiles=pointtiles, uv_map=uv_map, keep_surface=keep_surface,
        max_instances=max_instances, force=force, weights=weights)
    options = _options(target, masks, culling, display)
    rect, uv_name = _scatter_footprint(target, settings)
    _check_instance_limit(target, settings, rect)
    pt = _resolve_pointtiles(settings.pointtiles)
    _check_lattice_cells(target, settings, rect, pt)
    radius = _check_radius(radius)
    with _nothing_left_on_failure(target):
        mod = _make_scatter(target, settings, pt, uv_name)
        if options:
            _write_options(target, mod, options)
        set_radius(target, mod, radius)
        sync_layers(target)
        return mod


def _check_radius(radius):
    if radius is None:
        return None
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not math.isfinite(radius) or radius < 0:
        raise CornerTilesError(f"the radius must be None (spacing / 4) or a number >= 0, not {radius!r}")
    return float(radius)


# ----------------------------------------------------------------------------- the ecosystem (issue #17)

def _spacing_of(mod) -> float:
    return float(mod[_inputs(mod.node_group)["Spacing"]])


def set_radius(obj, mod, radius=None) -> None:
    """The avoidance radius of scatter ``mod``: None for spacing / 4 (``core.distribution.Layer.r``),
    or a distance >= 0 (0: the layer neither blocks nor is blocked by a zero-radius partner)."""
    _check_mod(obj, mod)
    radius = _check_radius(radius)
    ids = _inputs(mod.node_group)
    if "Auto Radius" not in ids:
        raise CornerTilesError(f"{mod.name!r} was made by an older add-on without layer avoidance: re-add the scatter")
    mod[ids["Auto Radius"]] = radius is None
    if radius is not None:
        mod[ids["Radius"]] = radius
    layer = _layer_of(obj, mod)
    if layer is not None and hasattr(layer, "auto_radius"):
        mod_name, layer.modifier = layer.modifier, ""  # naming no modifier: no callback pushes (_store_options)
        try:
            layer.auto_radius = radius is None
            if radius is not None:
                layer.radius = radius
        finally:
            layer.modifier = mod_name
    obj.update_tag()


def _layer_of(obj, mod):
    settings = getattr(obj, sn.schema.OBJECT_SCATTER, None)
    if settings is None:
        return None
    return next((la for la in settings.layers if la.modifier == mod.name), None)


def ecosystem(obj) -> list:
    """The scatter modifiers of ``obj`` in their rank (``core.distribution``): larger spacing first,
    equal spacings in stack order (they share one set of sites)."""
    mods = [m for m in obj.modifiers if is_scatter_modifier(m) and "Sites Seed" in _inputs(m.node_group)]
    return sorted(mods, key=lambda m: -_spacing_of(m))  # stable: equal spacings keep their order


def sync_layers(obj) -> None:
    """Make the scatters of ``obj`` one ecosystem with the CLI's rules: the scatter modifiers take the
    stack positions they hold, in rank order (larger spacing first; a layer avoids the scatters
    above it), and each set of equal spacings shares the sites of its first member (Sites Seed,
    Sites Members, Sites Member), as ``core.distribution`` does for equal-spacing layers given
    in that order. The layer list follows the stack. Called after adding a scatter and after a
    spacing edit; an upper layer's instances never depend on the layers below it."""
    ranked = ecosystem(obj)
    if not ranked:
        return
    slots = [k for k, m in enumerate(obj.modifiers) if m in ranked]
    names = [m.name for m in ranked]
    for slot, name in zip(slots, names):
        at = [m.name for m in obj.modifiers].index(name)
        if at != slot:
            obj.modifiers.move(at, slot)
    k = 0
    while k < len(ranked):
        group = [ranked[k]]
        while k + len(group) < len(ranked) and _spacing_of(ranked[k + len(group)]) == _spacing_of(ranked[k]):
            group.append(ranked[k + len(group)])
        head_seed = int(group[0][_inputs(group[0].node_group)["Seed"]])
        for member, mod in enumerate(group):
            ids = _inputs(mod.node_group)
            values = {"Sites Seed": head_seed, "Sites Members": len(group), "Sites Member": member}
            for key, value in values.items():
                if int(mod[ids[key]]) != value:
                    mod[ids[key]] = value
        k += len(group)
    settings = getattr(obj, sn.schema.OBJECT_SCATTER, None)
    if settings is not None:  # the layer list in stack order (by name: moving items moves them in memory)
        for target_index, name in enumerate(names):
            at = next((i for i, la in enumerate(settings.layers) if la.modifier == name), None)
            if at is not None and at != target_index and target_index < len(settings.layers):
                active = settings.layers[settings.active_layer_index].modifier if settings.layers else ""
                settings.layers.move(at, target_index)
                settings.active_layer_index = next(
                    (i for i, la in enumerate(settings.layers) if la.modifier == active), 0)
    obj.update_tag()


def _options(target, masks, culling, display) -> dict:
    """The checked input values of add_scatter's ``masks``, ``culling`` and ``display`` dicts."""
    out = {}
    for what, value, fn in (("masks", masks, lambda kw: mask_inputs(target, **kw)),
                            ("culling", culling, lambda kw: culling_inputs(**kw)),
                            ("display", display, lambda kw: display_inputs(**kw))):
        if value is None:
            continue
        if not isinstance(value, dict):
            raise CornerTilesError(f"{what} must be a dict of keyword arguments, not {value!r}")
        try:
            out.update(fn(value))
        except TypeError as exc:
            raise CornerTilesError(f"{what}: {exc}") from None
    return out


def _scatter_footprint(target, settings: ScatterSettings):
    """((x0, y0, x1, y1), UV map name) the scatter covers: the world XY or the UV bounding box."""
    if settings.mode == "WORLD":
        rect = world_footprint(target)
        active = target.data.uv_layers.active
        uv_name = settings.uv_map or (active.name if active else "UVMap")
        where = "XY footprint"
    else:
        *rect, uv_name = uv_footprint(target, settings.uv_map)
        where = "UV bounding box"
    if not _area(rect) > 0:
        raise CornerTilesError(
            f"the {where} of {target.name!r} has zero area ({rect[0]:g}, {rect[1]:g}) - ({rect[2]:g}, {rect[3]:g}); "
            + ("world mode scatters over the XY extent: a vertical surface has none, use UV mode"
               if settings.mode == "WORLD" else "the UVs are degenerate"))
    return rect, uv_name


def _check_instance_limit(target, settings: ScatterSettings, rect) -> None:
    """Refuse (or with ``force`` only warn about) more expected instances than ``max_instances``."""
    s = settings.spacing
    expected = expected_points(_area(rect), s) * settings.constant_fraction
    if settings.max_instances is not None and expected > settings.max_instances:
        msg = (f"the scatter on {target.name!r} would make about {expected:,.0f} instances at spacing {s:g}, "
               f"more than the limit of {int(settings.max_instances):,}; use a larger spacing")
        if not settings.force:
            raise CornerTilesError(msg + " (or pass force=True)")
        warnings.warn(msg, RuntimeWarning, stacklevel=3)  # the caller of add_scatter


def lattice_cells(rect, side: float) -> int:
    """Lattice cells the node group visits over ``rect`` with tiles of ``side`` (one ring around)."""
    return (math.floor(rect[2] / side) - math.floor(rect[0] / side) + 3) * \
        (math.floor(rect[3] / side) - math.floor(rect[1] / side) + 3)


def _check_lattice_cells(target, settings: ScatterSettings, rect, pt) -> None:
    """Refuse more lattice cells than the node group handles (``scatter_nodes.MAX_CELLS``)."""
    s = settings.spacing
    cells = lattice_cells(rect, s * tile_side_factor(pt.mean_points))
    if cells > sn.MAX_CELLS:
        raise CornerTilesError(
            f"the scatter on {target.name!r} would need {cells:,} lattice cells at spacing {s:g}, more than "
            f"the node group handles ({sn.MAX_CELLS:,}, about {sn.MAX_CELLS * pt.mean_points:,.0f} instances); "
            "use a larger spacing or split the surface")


# data-block collections a scatter creates in (the order matters for removal: users first)
_MADE_BY_SCATTER = ("objects", "meshes", "node_groups")


@contextlib.contextmanager
def _nothing_left_on_failure(target):
    """On any exception inside: remove the modifiers, layers and data-blocks made inside, re-raise.

    A scatter makes a modifier, a layer entry, and (first time) a hidden point-tile object with its
    mesh and the shared node groups; a failure half-way would leave them in the artist's file.
    """
    before = {kind: {id_.as_pointer() for id_ in getattr(bpy.data, kind)} for kind in _MADE_BY_SCATTER}
    mods_before = {m.name for m in target.modifiers}
    try:
        yield
    except BaseException:
        for m in [m for m in target.modifiers if m.name not in mods_before]:
            _drop_layer(target, m.name)
            target.modifiers.remove(m)
        for kind in _MADE_BY_SCATTER:
            coll = getattr(bpy.data, kind)
            for id_ in [i for i in coll if i.as_pointer() not in before[kind]]:
                coll.remove(id_)
        raise


def _make_scatter(target, settings: ScatterSettings, pt, uv_name: str):
    """The modifier with the shared node group and its inputs set from ``settings``, and its layer."""
    ng = sn.ensure_scatter_group(pt, settings.tiling)
    mod = target.modifiers.new(settings.name or "Corner Tiles Scatter", "NODES")
    mod.node_group = ng
    _set_inputs(mod, settings, uv_name)
    _add_layer(target, mod, settings)
    target.update_tag()
    return mod


def _set_inputs(mod, settings: ScatterSettings, uv_name: str) -> None:
    ids = _inputs(mod.node_group)

    def put(key, value):
        mod[ids[key]] = value

    put("Spacing", settings.spacing)
    put("Seed", settings.seed)
    put("UV Mode", settings.mode == "UV")
    put("UV Map", uv_name)
    put("Density", settings.density_value)
    if settings.density_attribute is not None:
        mod[ids["Density"] + "_use_attribute"] = True
        mod[ids["Density"] + "_attribute_name"] = settings.density_attribute
    put("Use Density Image", settings.density_image is not None)
    if settings.density_image is not None:
        put("Density Image", settings.density_image)
    put("Use Collection", settings.use_collection)
    put("Instance Collection" if settings.use_collection else "Instance Object", settings.instance)
    put("Scale Min", settings.scale_min)
    put("Scale Max", settings.scale_max)
    put("Rotation Mode", sn.ROTATION_MODES[settings.rotation])
    put("Align to Normal", settings.align)
    put("Viewport Percent", settings.viewport_percent)
    put("Keep Surface", bool(settings.keep_surface))
    put("Use Weights", settings.pick_weights is not None)
    for k, w in enumerate(settings.pick_weights or ()):
        put(f"Weight {k + 1}", w)


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t.casefold() for t in re.split(r"(\d+)", name)]


def pick_order(collection) -> list:
    """The children of ``collection`` in the order the scatter picks them (Collection Info order:
    names sorted case-insensitively, numbers by value)."""
    return sorted(collection.objects, key=lambda o: _natural_key(o.name))


def _pick_weights(instance, weights) -> list[float]:
    if not isinstance(instance, bpy.types.Collection):
        raise CornerTilesError("pick weights need a collection to pick from, not a single object")
    if len(instance.children):
        raise CornerTilesError(
            f"weighted picks take a collection of objects only; {instance.name!r} has child collections")
    order = pick_order(instance)
    if len(order) > sn.PICK_WEIGHTS:
        raise CornerTilesError(f"weighted picks take at most {sn.PICK_WEIGHTS} objects; "
                               f"{instance.name!r} has {len(order)}")
    if isinstance(weights, dict):
        unknown = set(weights) - {o.name for o in order}
        if unknown:
            raise CornerTilesError(f"the collection {instance.name!r} has no object(s) {', '.join(sorted(unknown))}")
        ws = [weights.get(o.name, 1.0) for o in order]
    else:
        ws = list(weights)
        if len(ws) != len(order):
            raise CornerTilesError(f"give one weight per object of {instance.name!r} ({len(order)}), not {len(ws)}")
    try:
        ws = [float(w) for w in ws]
    except (TypeError, ValueError):
        raise CornerTilesError(f"pick weights must be numbers, not {weights!r}") from None
    if any(not math.isfinite(w) or w < 0 for w in ws) or not sum(ws) > 0:
        raise CornerTilesError(f"pick weights must be >= 0 with a positive sum, not {weights!r}")
    return ws


def _add_layer(target, mod, settings: ScatterSettings):
    """Record the scatter in the object's layer list when the add-on's properties are registered."""
    layers = getattr(target, sn.schema.OBJECT_SCATTER, None)
    if layers is None:
        return
    layer = layers.layers.add()
    layer.name = mod.name
    if settings.use_collection:
        layer.instance_type = "COLLECTION"
        layer.instance_collection = settings.instance
    else:
        layer.instance_type = "OBJECT"
        layer.instance_object = settings.instance
    layer.mode = settings.mode
    layer.spacing = settings.spacing
    layer.seed = settings.seed
    layer.density_source = settings.density_source
    if settings.density_source == "IMAGE":
        layer.density_image = settings.density_image
    elif settings.density_source == "VERTEX_GROUP":
        layer.density_vertex_group = settings.density_attribute
    elif settings.density_source == "ATTRIBUTE":
        layer.density_attribute = settings.density_attribute
    else:
        layer.density = settings.density_value
    layer.scale_min, layer.scale_max = settings.scale_min, settings.scale_max
    layer.rotation = settings.rotation
    layer.align_to_normal = settings.align
    layer.viewport_percentage = settings.viewport_percent
    layer.modifier = mod.name  # last: the layer's update callbacks push settings once it names its modifier
    layers.active_layer_index = len(layers.layers) - 1


def _drop_layer(obj, mod_name):
    settings = getattr(obj, sn.schema.OBJECT_SCATTER, None)
    if settings is None:
        return
    for k in range(len(settings.layers) - 1, -1, -1):
        if settings.layers[k].modifier == mod_name:
            settings.layers.remove(k)
    settings.active_layer_index = min(settings.active_layer_index, max(0, len(settings.layers) - 1))


def _check_mod(obj, mod):
    if not isinstance(obj, bpy.types.Object) or mod is None or obj.modifiers.get(getattr(mod, "name", "")) != mod:
        raise CornerTilesError(f"{getattr(mod, 'name', mod)!r} is not a modifier of {getattr(obj, 'name', obj)!r}")
    if not is_scatter_modifier(mod):
        raise CornerTilesError(f"the modifier {mod.name!r} of {obj.name!r} is not a Corner Tiles scatter")


def _purge_unused(ng):
    """Remove the shared group and its point-tile object once nothing uses them."""
    if ng is None or ng.users > 0 or ng.use_fake_user:
        return
    tiles = [n.inputs["Object"].default_value for n in ng.nodes
             if n.bl_idname == "GeometryNodeObjectInfo" and n.inputs["Object"].default_value is not None]
    nested = list({n.node_tree.name: n.node_tree for n in ng.nodes  # once each (a group may be used twice)
                   if n.bl_idname == "GeometryNodeGroup" and n.node_tree is not None}.values())
    # the shared sub-formula groups further down (deterministic mode: inside the tile-index group)
    shared = list({g.name: g for t in [ng] + nested for g in nested_groups(t)}.values())
    bpy.data.node_groups.remove(ng)
    for sub in nested:
        if sub.users == 0 and not sub.use_fake_user and sub not in shared:
            bpy.data.node_groups.remove(sub)
    remove_unused_groups(shared)
    for ob in tiles:
        if ob.name.startswith(sn.TILES_PREFIX) and ob.users == 0:
            me = ob.data
            bpy.data.objects.remove(ob)
            if me is not None and me.users == 0:
                bpy.data.meshes.remove(me)


def remove_scatter(obj, mod) -> None:
    """Remove scatter modifier ``mod`` from ``obj`` (shared data goes when nothing else uses it)."""
    _check_mod(obj, mod)
    ng = mod.node_group
    name = mod.name
    clear_camera_drivers(mod, _inputs(ng))  # Blender 4.2 culling: no drivers left pointing at nothing
    obj.modifiers.remove(mod)
    _drop_layer(obj, name)
    _purge_unused(ng)


def isolate(obj, mod, all_nodes: bool = False) -> list:
    """Make the viewport evaluation of ``obj`` show the instances of ``mod`` alone, as it makes them in
    its ecosystem: the scatters above it keep running (the layers ``mod`` avoids) with no instances
    of their own (Viewport Percent 0: what they pass down is their full kept set), the scatters
    below are switched off (with ``all_nodes``, every other geometry-nodes modifier below or not a
    scatter too). Returns what :func:`restore` puts back."""
    undo = []
    names = [m.name for m in obj.modifiers]
    at = names.index(mod.name)
    for k, m in enumerate(obj.modifiers):
        if m == mod or not m.show_viewport:
            continue
        if k < at and is_scatter_modifier(m):
            ident = _inputs(m.node_group).get("Viewport Percent")
            undo.append((m, ident, m[ident]))
            m[ident] = 0.0
        elif is_scatter_modifier(m) or (all_nodes and m.type == "NODES"):
            undo.append((m, None, True))
            m.show_viewport = False
    if undo:
        obj.update_tag()
    return undo


def restore(obj, undo) -> None:
    """Undo :func:`isolate`."""
    for m, ident, value in reversed(undo):
        if ident is None:
            m.show_viewport = value
        else:
            m[ident] = value
    if undo:
        obj.update_tag()


def _evaluated_instances(obj, mod):
    """Evaluated instance count of ``mod`` alone in its ecosystem (:func:`isolate`)."""
    undo = isolate(obj, mod)
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        n = evaluated_instance_count(obj, dg)
        if _display_mode(mod) == "POINTS":  # the viewport shows the points, not instances
            n += evaluated_point_count(obj, dg)
    finally:
        restore(obj, undo)
    return n


def _display_mode(mod) -> str:
    ident = _inputs(mod.node_group).get("Display")
    return DISPLAY_MODES[int(mod[ident])] if ident is not None else "FULL"


def scatter_instance_count(obj, mod) -> int:
    """Number of instances scatter modifier ``mod`` makes on ``obj`` (evaluated in the viewport depsgraph;
    with the POINTS display, the points it shows)."""
    _check_mod(obj, mod)
    if not mod.show_viewport:
        return 0
    return _evaluated_instances(obj, mod)


def _realize_group():
    name = sn.schema.REALIZE_GROUP
    ng = bpy.data.node_groups.get(name)
    if ng is not None:
        return ng
    ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi = ng.nodes.new("NodeGroupInput")
    go = ng.nodes.new("NodeGroupOutput")
    r = ng.nodes.new("GeometryNodeRealizeInstances")
    ng.links.new(gi.outputs[0], r.inputs["Geometry"])
    # without the avoidance vertices the scatters pass down the stack (issue #17)
    attr = ng.nodes.new("GeometryNodeInputNamedAttribute")
    attr.data_type = "FLOAT"
    attr.inputs["Name"].default_value = sn.schema.ATTR_AVOID_SPACING
    marked = ng.nodes.new("FunctionNodeCompare")
    marked.operation = "GREATER_THAN"
    ng.links.new(attr.outputs["Attribute"], marked.inputs[0])
    marked.inputs[1].default_value = 0.0
    drop = ng.nodes.new("GeometryNodeDeleteGeometry")
    drop.domain = "POINT"
    ng.links.new(r.outputs[0], drop.inputs["Geometry"])
    ng.links.new(marked.outputs[0], drop.inputs["Selection"])
    ng.links.new(drop.outputs[0], go.inputs[0])
    return ng


def apply_scatter(obj, mod):
    """Realize the instances of ``mod`` into a new mesh object (same world matrix); remove ``mod``.

    Returns the new object (linked to the collections of ``obj``); its mesh holds the instance
    geometry only (the target surface stays as it was). The instances are those the scatter makes
    with its masks and culling (for the camera at the current frame) and avoiding the scatters
    above it, shown FULL whatever its viewport display.
    """
    _check_mod(obj, mod)
    tmp = obj.copy()
    tmp.data = obj.data
    above = [m.name for m in obj.modifiers[:list(obj.modifiers).index(mod)]
             if is_scatter_modifier(m) and m.show_viewport]
    for m in list(tmp.modifiers):
        if m.name in above:  # the layers mod avoids: their kept points, no instances, no surface
            ids = _inputs(m.node_group)
            m[ids["Viewport Percent"]] = 0.0
            m[ids["Keep Surface"]] = False
        elif m.name != mod.name:
            tmp.modifiers.remove(m)
    tmod = tmp.modifiers[mod.name]
    tmod_inputs = _inputs(tmod.node_group)
    tmod[tmod_inputs["Keep Surface"]] = False
    if "Display" in tmod_inputs:  # the instances themselves, whatever the viewport display (masks, culling stay)
        tmod[tmod_inputs["Display"]] = sn.DISPLAY_MODES["FULL"]
    tmod.show_viewport = True
    real = tmp.modifiers.new("realize", "NODES")
    real.node_group = _realize_group()
    coll = obj.users_collection[0] if obj.users_collection else bpy.context.scene.collection
    coll.objects.link(tmp)
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        me = bpy.data.meshes.new_from_object(tmp.evaluated_get(dg), preserve_all_data_layers=True, depsgraph=dg)
    finally:
        bpy.data.objects.remove(tmp)
        rg = bpy.data.node_groups.get(sn.schema.REALIZE_GROUP)
        if rg is not None and rg.users == 0:
            bpy.data.node_groups.remove(rg)
    me.name = f"{obj.name} {mod.name}"
    out = bpy.data.objects.new(me.name, me)
    out.matrix_world = obj.matrix_world.copy()
    for c in obj.users_collection or [bpy.context.scene.collection]:
        c.objects.link(out)
    remove_scatter(obj, mod)
    return out


# ----------------------------------------------------------------------------- masks, culling, display (#17)

#: modifier input -> layer property (``addon.properties.CornerTilesScatterLayer``), for the inputs
#: whose values the layer holds as they are (the enums and the camera are translated by ``layers``)
LAYER_PROPS = {
    "Use Slope Mask": "use_slope_mask", "Slope Min": "slope_min", "Slope Max": "slope_max",
    "Slope Falloff": "slope_falloff",
    "Use Altitude Mask": "use_altitude_mask", "Altitude Min": "altitude_min", "Altitude Max": "altitude_max",
    "Altitude Falloff": "altitude_falloff",
    "Use Facing Mask": "use_facing_mask", "Facing Direction": "facing_direction", "Facing Angle": "facing_angle",
    "Facing Falloff": "facing_falloff",
    "Use Proximity Mask": "use_proximity_mask", "Proximity Collection": "proximity_collection",
    "Proximity Min": "proximity_min", "Proximity Max": "proximity_max", "Proximity Falloff": "proximity_falloff",
    "Use Attribute Mask": "use_attribute_mask", "Mask Attribute": "mask_attribute",
    "Mask to Scale": "mask_to_scale",
    "Use Frustum Culling": "use_frustum_culling", "Use Distance Culling": "use_distance_culling",
    "Frustum Margin": "frustum_margin", "Frustum Margin Fraction": "frustum_margin_fraction",
    "Cull Distance": "cull_distance",
    "Proxy Object": "proxy_object",
}
MASK_COMBINES = tuple(sn.MASK_COMBINE)
DISPLAY_MODES = tuple(sn.DISPLAY_MODES)
_BIG = 1e9  # the largest altitude / distance the API takes


def _range(what, value, lo, hi, unit=""):
    """(min, max, falloff) of a mask range given as (min, max) or (min, max, falloff)."""
    try:
        parts = [float(v) for v in value]
    except (TypeError, ValueError):
        raise CornerTilesError(f"{what} must be (min, max) or (min, max, falloff){unit}, not {value!r}") from None
    if len(parts) == 2:
        parts.append(0.0)
    if len(parts) != 3 or not all(math.isfinite(v) for v in parts):
        raise CornerTilesError(f"{what} must be (min, max) or (min, max, falloff){unit}, not {value!r}")
    low, high, falloff = parts
    if not (lo <= low <= high <= hi):
        raise CornerTilesError(f"{what} must satisfy {lo:g} <= min <= max <= {hi:g}{unit}, not {value!r}")
    if falloff < 0:
        raise CornerTilesError(f"the falloff of {what} must be >= 0, not {falloff!r}")
    return low, high, falloff


def mask_inputs(target, *, combine="MULTIPLY", slope=None, altitude=None, facing=None, proximity=None,
                attribute=None, scale=0.0) -> dict:
    """The modifier input values of a layer's masks (checked; see :func:`set_layer_masks`)."""
    combine = str(combine).upper()
    if combine not in MASK_COMBINES:
        raise CornerTilesError(f"unknown mask combine {combine!r}; use one of {', '.join(MASK_COMBINES)}")
    out = {"Mask Combine": sn.MASK_COMBINE[combine], "Mask to Scale": _number("the mask scale", scale, 0.0, 1.0)}
    out["Use Slope Mask"] = slope is not None
    if slope is not None:
        low, high, falloff = _range("the slope range (degrees)", slope, 0.0, 180.0, " in degrees")
        out.update({"Slope Min": math.radians(low), "Slope Max": math.radians(high),
                    "Slope Falloff": math.radians(min(falloff, 180.0))})
    out["Use Altitude Mask"] = altitude is not None
    if altitude is not None:
        low, high, falloff = _range("the altitude range", altitude, -_BIG, _BIG, " (world Z)")
        out.update({"Altitude Min": low, "Altitude Max": high, "Altitude Falloff": falloff})
    out["Use Facing Mask"] = facing is not None
    if facing is not None:
        try:
            direction, angle, *rest = facing
            direction = tuple(float(v) for v in direction)
            angle = float(angle)
            falloff = float(rest[0]) if rest else 0.0
        except (TypeError, ValueError):
            raise CornerTilesError("facing must be (direction (x, y, z), angle in degrees[, falloff in degrees]), "
                                   f"not {facing!r}") from None
        if len(direction) != 3 or not math.hypot(*direction) > 0 or len(rest) > 1:
            raise CornerTilesError(f"the facing direction must be a non-zero (x, y, z), not {facing!r}")
        if not (0 <= angle <= 180) or not (0 <= falloff <= 180):
            raise CornerTilesError(f"the facing angle and falloff must be from 0 to 180 degrees, not {facing!r}")
        out.update({"Facing Direction": direction, "Facing Angle": math.radians(angle),
                    "Facing Falloff": math.radians(falloff)})
    out["Use Proximity Mask"] = proximity is not None
    if proximity is not None:
        try:
            collection, *dist = proximity
        except TypeError:
            raise CornerTilesError(f"proximity must be (collection, min, max[, falloff]), not {proximity!r}") from None
        if not isinstance(collection, bpy.types.Collection):
            raise CornerTilesError(f"proximity needs a collection of objects or curves first, not {collection!r}")
        low, high, falloff = _range("the proximity range", dist, 0.0, _BIG, " (world units)")
        out.update({"Proximity Collection": collection, "Proximity Min": low, "Proximity Max": high,
                    "Proximity Falloff": falloff})
    out["Use Attribute Mask"] = attribute is not None
    if attribute is not None:
        name = str(attribute)
        if name not in target.vertex_groups and target.data.attributes.get(name) is None:
            raise CornerTilesError(f"the mesh of {target.name!r} has no vertex group or attribute named {name!r}")
        out["Mask Attribute"] = name
    return out


def culling_inputs(*, frustum=False, distance=None, camera=None, margin=0.0, margin_fraction=0.0) -> dict:
    """The modifier input values of a layer's camera culling (checked; see :func:`set_culling`)."""
    if camera is not None and (not isinstance(camera, bpy.types.Object) or camera.type != "CAMERA"):
        raise CornerTilesError(f"the culling camera must be a camera object or None (the scene camera), "
                               f"not {getattr(camera, 'name', camera)!r}")
    if not isinstance(frustum, bool):
        raise CornerTilesError(f"frustum must be True or False, not {frustum!r}")
    out = {"Use Frustum Culling": frustum, "Use Distance Culling": distance is not None,
           "Use Scene Camera": camera is None, "Camera": camera,
           "Frustum Margin": _number("the frustum margin", margin, 0.0, _BIG),
           "Frustum Margin Fraction": _number("the frustum margin fraction", margin_fraction, 0.0, 10.0)}
    if distance is not None:
        out["Cull Distance"] = _number("the cull distance", distance, 0.0, _BIG)
    return out


def display_inputs(mode="FULL", proxy=None) -> dict:
    """The modifier input values of a layer's viewport display (checked; see :func:`set_display`)."""
    mode = str(mode).upper()
    if mode not in DISPLAY_MODES:
        raise CornerTilesError(f"unknown display {mode!r}; use one of {', '.join(DISPLAY_MODES)}")
    if mode == "PROXY" and not isinstance(proxy, bpy.types.Object):
        raise CornerTilesError(f"the PROXY display needs a proxy object, not {proxy!r}")
    if proxy is not None and not isinstance(proxy, bpy.types.Object):
        raise CornerTilesError(f"the proxy must be an object, not {proxy!r}")
    return {"Display": sn.DISPLAY_MODES[mode], "Proxy Object": proxy}


def _write_options(obj, mod, values: dict) -> None:
    """Write checked input values into ``mod`` and (quietly) into its layer, if it has one."""
    ids = _inputs(mod.node_group)
    missing = [k for k in values if k not in ids]
    if missing:
        raise CornerTilesError(f"the scatter group of {mod.name!r} is from an older add-on and has no "
                               f"{', '.join(missing)} input; re-add the scatter")
    for key, value in values.items():
        if value is None and key in ("Camera", "Proxy Object", "Proximity Collection"):
            mod[ids[key]] = None
        elif value is not None:
            mod[ids[key]] = value
    layer = next((ly for ly in getattr(getattr(obj, sn.schema.OBJECT_SCATTER, None), "layers", ())
                  if ly.modifier == mod.name), None)
    if layer is not None:
        _store_options(layer, values)
    if "Use Frustum Culling" in values:
        update_camera_drivers(obj, mod)
    obj.update_tag()


def update_camera_drivers(obj, mod) -> None:
    """Blender 4.2 (no Camera Info node): drivers give the culling group the camera's projection
    (``compat.drive_camera``: simple expressions, evaluated without Python) while culling is on,
    from the chosen camera or the scene's; removed when it is off. Elsewhere nothing to do."""
    if has_camera_info():
        return
    ids = _inputs(mod.node_group)
    if "Use Frustum Culling" not in ids:
        return
    on = bool(mod[ids["Use Frustum Culling"]]) or bool(mod[ids["Use Distance Culling"]])
    if not on:
        clear_camera_drivers(mod, ids)
        return
    camera = None if bool(mod[ids["Use Scene Camera"]]) else mod[ids["Camera"]]
    scene = obj.users_scene[0] if obj.users_scene else bpy.context.scene
    drive_camera(mod, ids, camera, scene)


def _store_options(layer, values: dict) -> None:
    """Copy input values ``values`` ({input name: value}) into the layer's properties. The layer
    names no modifier meanwhile, so its update callbacks push nothing (as in :func:`_add_layer`)."""
    mod_name, layer.modifier = layer.modifier, ""
    try:
        for name, value in values.items():
            prop = LAYER_PROPS.get(name)
            if prop is not None:
                setattr(layer, prop, value)
        if "Mask Combine" in values:
            layer.mask_combine = MASK_COMBINES[int(values["Mask Combine"])]
        if "Display" in values:
            layer.display = DISPLAY_MODES[int(values["Display"])]
        if "Use Scene Camera" in values:
            layer.cull_camera = None if values["Use Scene Camera"] else values.get("Camera")
        layer.instance_count = -1
    finally:
        layer.modifier = mod_name


def set_layer_masks(obj, mod, *, combine="MULTIPLY", slope=None, altitude=None, facing=None, proximity=None,
                    attribute=None, scale=0.0):
    """Set the masks of scatter ``mod`` on ``obj`` (every mask not given is switched off).

    ``slope``: (min, max[, falloff]) in degrees from the surface normal to world +Z; ``altitude``:
    (min, max[, falloff]) of world Z; ``facing``: ((x, y, z), angle[, falloff]) -- the normal
    within ``angle`` degrees of the direction; ``proximity``: (collection, min, max[, falloff]),
    the world distance to the nearest mesh or curve of the collection; ``attribute``: a vertex group
    or float attribute of the target (clamped to 0..1). A range is 1 inside and falls linearly to 0
    over ``falloff`` outside (0: a hard edge). ``combine`` ("MULTIPLY", "MIN", "MAX") joins the masks;
    the result times the density is what a point's progressive rank must stay below, so a masked
    region is thinned the way density thins it (still blue noise). ``scale`` in [0, 1] drives the
    instance scale by the mask: scale x (1 + scale (mask - 1)). Returns ``mod``."""
    _check_mod(obj, mod)
    _write_options(obj, mod, mask_inputs(obj, combine=combine, slope=slope, altitude=altitude, facing=facing,
                                         proximity=proximity, attribute=attribute, scale=scale))
    return mod


def set_culling(obj, mod, *, frustum=False, distance=None, camera=None, margin=0.0, margin_fraction=0.0):
    """Set the camera culling of scatter ``mod`` on ``obj`` (viewport and render alike).

    ``frustum``: delete the instances outside the camera's view, widened by ``margin`` world units
    (measured sideways at the instance's depth; instances within ``margin`` of the camera stay) and
    by ``margin_fraction`` of the view; ``distance``: delete those farther from the camera than this
    (None: off). ``camera``: a camera object, or None for the scene camera (followed by the node
    tree, also when it changes). The camera's projection (lens, sensor, shift, the scene's aspect)
    is read by geometry nodes every frame, so animated cameras cull frame by frame and a saved file
    culls the same without the add-on. A scene without camera culls nothing. Returns ``mod``."""
    _check_mod(obj, mod)
    values = culling_inputs(frustum=frustum, distance=distance, camera=camera, margin=margin,
                            margin_fraction=margin_fraction)
    _write_options(obj, mod, values)
    return mod


def set_display(obj, mod, mode="FULL", proxy=None):
    """Set how scatter ``mod`` shows in the viewport: "FULL", "BOUNDS" (the instance's bounding box
    as wire edges; for a collection the box around all its children), "POINTS" (the points, radius
    a tenth of the spacing) or "PROXY" (``proxy`` instanced instead). Renders always show FULL.
    Returns ``mod``."""
    _check_mod(obj, mod)
    _write_options(obj, mod, display_inputs(mode, proxy))
    return mod


def scatter_options(obj, mod) -> dict:
    """The masks, culling and display inputs of scatter ``mod`` as {input name: value}."""
    _check_mod(obj, mod)
    ids = _inputs(mod.node_group)
    names = [n for n, *_ in sn.MASK_INPUTS + sn.CULL_INPUTS + sn.DISPLAY_INPUTS]
    out = {}
    for n in names:
        if n in ids:
            v = mod[ids[n]]
            out[n] = tuple(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
    return out
