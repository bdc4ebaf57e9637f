# SPDX-License-Identifier: GPL-3.0-or-later
"""Geometry-node builder of the tiled scatter: the whole region query of ``core.points.region`` as nodes.

Data kept in the .blend (no Python at evaluation time):

* a **point-tile mesh** (vertices only) per point tile set, held by a hidden object that no scene
  links (the node group's Object Info input keeps it alive). Vertex ``q`` has position
  ``(x_q, y_q, 0)`` (tile-local, in ``[0, 1)``), ``ct_rank`` (float) and ``ct_tile`` (int); the
  vertices are sorted by tile, and vertex ``t < C**4`` also carries the table entries
  ``ct_tile_offset`` / ``ct_tile_count`` of tile ``t``.
* a **node group** per (point tile set, tiling mode) that every scatter modifier of that kind shares.

Evaluation (world mode; everything in world space, results mapped back by the inverse object matrix):

1. footprint: the bounding box ``[x0, x1) x [y0, y1)`` of the target in world space, the tile side
   ``L = spacing * sqrt(sqrt(3) * n / 2)`` (``core.points.region.tile_side``);
2. one point per lattice cell over the footprint (one cell of margin), at ``(i, j, 0)``;
3. the cell's tile ``t`` from ``shader_nodes.build_tile_index_nodes`` (the ``core.tiling.formula`` math),
   in a shared nested group ``CT Tile Index C<C> <tiling>`` (deterministic: Group nodes of the
   shared ``CT Lattice Field`` / ``CT Deterministic Color C<C>`` groups, see ``shader_nodes.ops``);
4. **Duplicate Elements** with amount ``count[t]``: the duplicate ``k`` takes vertex ``offset[t] + k``
   of the point-tile mesh (Sample Index), position ``(i + x, j + y) * L``;
5. keep points inside the footprint, raycast them down (-Z) onto the surface (UV mode: points over
   the UV bounding box mapped with Sample UV Surface), keep ``rank < density`` (times the viewport
   fraction in the viewport);
6. Instance on Points (Pick Instance for collections), rotation, scale and object pick from
   ``core.instances`` (one instance model with the CLI): the id fields ``a = i + 2^22``,
   ``b = j + 2^22``, ``k`` (INT attributes ``ct_id_a/b/k``), their hash as exact float32 Math nodes
   in the shared nested group ``CT Instance Hash`` (``instance_hash`` through ``NodeOps``), the
   rotation about the up axis ``2 pi h / P^2``, the scale ``lo + (hi - lo) h / P^2``, the pick
   ``pick_from_lanes`` / weighted as ``weighted_picks``; aligned to the normal by a factor.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core.tiling.formula import SEED_MAX_NODES
from ..core.points.hexagonal import tile_side_factor
from ..shader_nodes import schema
from ..shader_nodes.builders import NodeBuilder, by_id
from ..core import instances as model
from ..shader_nodes.compat import active_camera, camera_nodes, set_transform_matrix_mode
from ..shader_nodes.ops import code_digest

GROUP_PREFIX = schema.SCATTER_GROUP_PREFIX
TILES_PREFIX = schema.POINT_TILES_PREFIX
ATTR_RANK = schema.ATTR_RANK
ATTR_TILE = schema.ATTR_TILE
ATTR_OFFSET = schema.ATTR_OFFSET
ATTR_COUNT = schema.ATTR_COUNT
ATTR_ID = schema.ATTR_ID
MAX_CELLS = 80_000  # clamp of the cell grid inside the tree (~10 M points), against runaway live edits

# Interface of the scatter group: (name, socket type, default, extra settings)
INPUTS = (
    ("Geometry", "NodeSocketGeometry", None, {}),
    ("Spacing", "NodeSocketFloat", 1.0, {"min_value": 1e-4, "subtype": "DISTANCE"}),
    ("Seed", "NodeSocketInt", 0, {"min_value": 0, "max_value": SEED_MAX_NODES}),
    ("UV Mode", "NodeSocketBool", False, {}),
    ("UV Map", "NodeSocketString", "UVMap", {}),
    ("Density", "NodeSocketFloat", 1.0, {"min_value": 0.0, "max_value": 1.0, "subtype": "FACTOR"}),
    ("Use Density Image", "NodeSocketBool", False, {}),
    ("Density Image", "NodeSocketImage", None, {}),
    ("Use Collection", "NodeSocketBool", False, {}),
    ("Instance Object", "NodeSocketObject", None, {}),
    ("Instance Collection", "NodeSocketCollection", None, {}),
    ("Scale Min", "NodeSocketFloat", 1.0, {"min_value": 0.0}),
    ("Scale Max", "NodeSocketFloat", 1.0, {"min_value": 0.0}),
    ("Rotation Mode", "NodeSocketInt", 1, {"min_value": 0, "max_value": 2}),
    ("Align to Normal", "NodeSocketFloat", 1.0, {"min_value": 0.0, "max_value": 1.0, "subtype": "FACTOR"}),
    ("Viewport Percent", "NodeSocketFloat", 100.0, {"min_value": 0.0, "max_value": 100.0,
                                                     "subtype": "PERCENTAGE"}),
    ("Keep Surface", "NodeSocketBool", True, {}),
    ("Use Weights", "NodeSocketBool", False, {}),
) + tuple((f"Weight {k + 1}", "NodeSocketFloat", 1.0, {"min_value": 0.0}) for k in range(8))
PICK_WEIGHTS = 8  # weighted picks for collections of up to this many children
ROTATION_MODES = {"NONE": 0, "NORMAL": 1, "Z": 2}
#: how the masks of a layer combine (the "Mask Combine" input)
MASK_COMBINE = {"MULTIPLY": 0, "MIN": 1, "MAX": 2}
#: viewport display of a layer (the "Display" input; renders always show FULL)
DISPLAY_MODES = {"FULL": 0, "BOUNDS": 1, "POINTS": 2, "PROXY": 3}
_ANGLE = {"subtype": "ANGLE"}
_DIST = {"subtype": "DISTANCE"}
# Masks, culling and display (issue #17), appended so the sockets above keep their identifiers.
# Every default switches the feature off: a scatter without them evaluates as before.
MASK_INPUTS = (
    ("Mask Combine", "NodeSocketInt", 0, {"min_value": 0, "max_value": 2}),
    ("Use Slope Mask", "NodeSocketBool", False, {}),
    ("Slope Min", "NodeSocketFloat", 0.0, {"min_value": 0.0, "max_value": math.pi, **_ANGLE}),
    ("Slope Max", "NodeSocketFloat", math.pi / 2, {"min_value": 0.0, "max_value": math.pi, **_ANGLE}),
    ("Slope Falloff", "NodeSocketFloat", 0.0, {"min_value": 0.0, "max_value": math.pi, **_ANGLE}),
    ("Use Altitude Mask", "NodeSocketBool", False, {}),
    ("Altitude Min", "NodeSocketFloat", -1e4, _DIST),
    ("Altitude Max", "NodeSocketFloat", 1e4, _DIST),
    ("Altitude Falloff", "NodeSocketFloat", 0.0, {"min_value": 0.0, **_DIST}),
    ("Use Facing Mask", "NodeSocketBool", False, {}),
    ("Facing Direction", "NodeSocketVector", (0.0, 0.0, 1.0), {}),
    ("Facing Angle", "NodeSocketFloat", math.pi / 4, {"min_value": 0.0, "max_value": math.pi, **_ANGLE}),
    ("Facing Falloff", "NodeSocketFloat", 0.0, {"min_value": 0.0, "max_value": math.pi, **_ANGLE}),
    ("Use Proximity Mask", "NodeSocketBool", False, {}),
    ("Proximity Collection", "NodeSocketCollection", None, {}),
    ("Proximity Min", "NodeSocketFloat", 0.0, {"min_value": 0.0, **_DIST}),
    ("Proximity Max", "NodeSocketFloat", 10.0, {"min_value": 0.0, **_DIST}),
    ("Proximity Falloff", "NodeSocketFloat", 0.0, {"min_value": 0.0, **_DIST}),
    ("Use Attribute Mask", "NodeSocketBool", False, {}),
    ("Mask Attribute", "NodeSocketString", "", {}),
    ("Mask to Scale", "NodeSocketFloat", 0.0, {"min_value": 0.0, "max_value": 1.0, "subtype": "FACTOR"}),
)
CULL_INPUTS = (
    ("Use Frustum Culling", "NodeSocketBool", False, {}),
    ("Use Distance Culling", "NodeSocketBool", False, {}),
    ("Use Scene Camera", "NodeSocketBool", True, {}),
    ("Camera", "NodeSocketObject", None, {}),
    ("Frustum Margin", "NodeSocketFloat", 0.0, {"min_value": 0.0, **_DIST}),
    ("Frustum Margin Fraction", "NodeSocketFloat", 0.0, {"min_value": 0.0, "max_value": 10.0}),
    ("Cull Distance", "NodeSocketFloat", 1000.0, {"min_value": 0.0, **_DIST}),
)
DISPLAY_INPUTS = (
    ("Display", "NodeSocketInt", 0, {"min_value": 0, "max_value": 3}),
    ("Proxy Object", "NodeSocketObject", None, {}),
)
#: the camera's projection for culling where geometry nodes cannot read it (Blender 4.2, no Camera
#: Info node): written by drivers the add-on puts on these modifier inputs (``compat.drive_camera``,
#: simple expressions: no Python at evaluation); unused where Camera Info exists (4.5+)
DRIVEN_CAMERA_INPUTS = (
    ("Driven Camera Scale X", "NodeSocketFloat", 0.0, {}),
    ("Driven Camera Scale Y", "NodeSocketFloat", 0.0, {}),
    ("Driven Camera Scale Fit", "NodeSocketFloat", 0.0, {}),
    ("Driven Camera Shift X", "NodeSocketFloat", 0.0, {}),
    ("Driven Camera Shift Y", "NodeSocketFloat", 0.0, {}),
    ("Driven Camera Orthographic", "NodeSocketFloat", 0.0, {}),
)
#: layers that avoid each other (issue #17, core.distribution's rules), appended after the above
AVOID_INPUTS = (
    ("Avoid Larger Layers", "NodeSocketBool", True, {}),
    ("Auto Radius", "NodeSocketBool", True, {}),
    ("Radius", "NodeSocketFloat", 0.25, {"min_value": 0.0, **_DIST}),
    ("Sites Seed", "NodeSocketInt", 0, {"min_value": 0, "max_value": SEED_MAX_NODES}),
    ("Sites Members", "NodeSocketInt", 1, {"min_value": 1, "max_value": 64}),
    ("Sites Member", "NodeSocketInt", 0, {"min_value": 0, "max_value": 63}),
)
#: larger layers a layer avoids at most (scatters above it in the stack)
MAX_AVOIDED = 8
INPUTS = INPUTS + MASK_INPUTS + CULL_INPUTS + DISPLAY_INPUTS + DRIVEN_CAMERA_INPUTS + AVOID_INPUTS
#: the value a hard mask edge divides by (a falloff of 0 gives 0 or 1 but for 1e-9 of a unit)
HARD_EDGE = 1e-9


# ----------------------------------------------------------------------------- point-tile data

def pointtiles_key(pt) -> str:
    """Names the data: colors, method and a digest of the arrays (a rebuilt set gets new data-blocks,
    files made with the old one keep theirs)."""
    import hashlib

    h = hashlib.sha1()
    for a in (pt.offsets.astype(np.int64), pt.x.astype(np.float64), pt.y.astype(np.float64),
              pt.rank.astype(np.float64)):
        h.update(np.ascontiguousarray(a).tobytes())
    return f"C{pt.colors} {pt.method} {h.hexdigest()[:8]}"


def ensure_pointtiles_object(pt):
    """The hidden object holding point tile set ``pt`` as a vertex mesh (created once per file)."""
    import bpy

    name = f"{TILES_PREFIX} {pointtiles_key(pt)}"
    ob = bpy.data.objects.get(name)
    if ob is not None and ob.type == "MESH" and ob.data is not None and len(ob.data.vertices) == pt.x.size:
        return ob
    n = int(pt.x.size)
    me = bpy.data.meshes.new(name)
    me.vertices.add(n)
    co = np.zeros((n, 3), np.float32)
    co[:, 0] = pt.x
    co[:, 1] = pt.y
    me.vertices.foreach_set("co", co.ravel())
    tiles = np.repeat(np.arange(pt.tiles, dtype=np.int32), np.diff(pt.offsets).astype(np.int64))
    off = np.zeros(n, np.int32)
    cnt = np.zeros(n, np.int32)
    off[:pt.tiles] = pt.offsets[:-1]
    cnt[:pt.tiles] = np.diff(pt.offsets)
    for attr, typ, vals in ((ATTR_RANK, "FLOAT", pt.rank.astype(np.float32)), (ATTR_TILE, "INT", tiles),
                            (ATTR_OFFSET, "INT", off), (ATTR_COUNT, "INT", cnt)):
        a = me.attributes.new(attr, typ, "POINT")
        a.data.foreach_set("value", vals)
    me.update()
    if ob is not None:  # stale: replace its data
        old = ob.data
        ob.data = me
        if old.users == 0:
            bpy.data.meshes.remove(old)
    else:
        ob = bpy.data.objects.new(name, me)
    ob.hide_viewport = True
    ob.hide_render = True
    ob[schema.POINTTILES_KEY] = pointtiles_key(pt)
    ob[schema.TILE_SIDE_KEY] = tile_side_factor(pt.mean_points)
    return ob


# ----------------------------------------------------------------------------- the group

def scatter_builder_key() -> str:
    """The :data:`schema.BUILDER_KEY` of scatter groups: ``shader_nodes.ops.code_digest`` of the code
    that builds them (this module, the node builder, the version differences of ``compat``, the
    tile side, the schema names, and the tile-index builder of the nested group). A stored key that
    differs (other code, or the int version numbers of files saved before) means: build the group
    again, and with it the nested tile-index group."""
    from ..shader_nodes import lattice_nodes

    return code_digest(_build, set_transform_matrix_mode, camera_nodes, active_camera, tile_side_factor, schema,
                       lattice_nodes, model)


def tile_index_builder_key() -> str:
    """The :data:`schema.BUILDER_KEY` of tile-index groups: the digest of this module's
    :func:`ensure_tile_index_group` and the lattice builder it calls."""
    from ..shader_nodes import lattice_nodes

    return code_digest(ensure_tile_index_group, lattice_nodes)


def group_name(pt, tiling: str) -> str:
    return f"{GROUP_PREFIX} {pointtiles_key(pt)} {tiling}"


def _current_group(name: str, key: str):
    """The file's geometry node group ``name`` if this code version built it (its
    :data:`schema.BUILDER_KEY` is ``key``), else None."""
    import bpy

    ng = bpy.data.node_groups.get(name)
    return ng if ng is not None and ng.get(schema.BUILDER_KEY) == key else None


def _empty_group(name: str):
    """The geometry node group ``name`` with no nodes and no sockets: new, or the file's stale one
    emptied in place (users of the group keep pointing at it)."""
    import bpy

    ng = bpy.data.node_groups.get(name)
    if ng is None:
        return bpy.data.node_groups.new(name, "GeometryNodeTree")
    ng.nodes.clear()
    ng.interface.clear()
    return ng


def ensure_scatter_group(pt, tiling: str = "deterministic", rebuild: bool = False):
    """The scatter node group for point tile set ``pt`` and lattice mode ``tiling`` (built once)."""
    import bpy

    name = group_name(pt, tiling)
    ng = None if rebuild else _current_group(name, scatter_builder_key())
    if ng is not None:
        return ng
    tiles_ob = ensure_pointtiles_object(pt)
    ng = _empty_group(name)
    try:
        _build(ng, pt, tiling, tiles_ob)
    except Exception:
        bpy.data.node_groups.remove(ng)
        raise
    ng[schema.BUILDER_KEY] = scatter_builder_key()
    ng[schema.POINTTILES_KEY] = pointtiles_key(pt)
    ng[schema.TILING_KEY] = tiling
    schema.stamp(ng)
    return ng


def _interface(ng):
    for name, typ, default, extra in INPUTS:
        s = ng.interface.new_socket(name=name, in_out="INPUT", socket_type=typ)
        if default is not None:
            s.default_value = default
        for k, v in extra.items():
            setattr(s, k, v)
    # "Density" is a field input: the modifier can feed it a vertex group or attribute by name
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    _interface_panels(ng)


#: closed panels of the modifier's inputs (made after every socket, so the sockets keep their identifiers)
INTERFACE_PANELS = (("Masks", MASK_INPUTS), ("Camera Culling", CULL_INPUTS), ("Viewport Display", DISPLAY_INPUTS),
                    ("Driven Camera (Blender 4.2)", DRIVEN_CAMERA_INPUTS), ("Layers", AVOID_INPUTS))


def _interface_panels(ng):
    """Group the masks, culling, display and driven-camera inputs into closed panels of the modifier."""
    sockets = {it.name: it for it in ng.interface.items_tree
               if getattr(it, "item_type", "SOCKET") == "SOCKET" and it.in_out == "INPUT"}
    for title, members in INTERFACE_PANELS:
        panel = ng.interface.new_panel(title, default_closed=True)
        for k, (name, *_rest) in enumerate(members):
            ng.interface.move_to_parent(sockets[name], panel, k)


def tile_index_group_name(colors: int, tiling: str) -> str:
    return schema.TILE_INDEX_GROUP.format(colors=colors, tiling=tiling)


def ensure_tile_index_group(colors: int, tiling: str):
    """Node group (i, j, Seed) -> Tile: the lattice cell's tile index, ``core.tiling.formula`` as Math nodes.

    Built by ``shader_nodes.build_tile_index_nodes`` in a group of its own (node creation slows down
    with the size of the tree, so a small tree builds faster) and shared by every scatter group.
    """
    import bpy

    from ..shader_nodes import build_tile_index_nodes
    from ..shader_nodes.ops import nested_groups, remove_unused_groups

    name = tile_index_group_name(colors, tiling)
    ng = _current_group(name, tile_index_builder_key())
    if ng is not None:
        return ng
    stale = bpy.data.node_groups.get(name)
    shared = nested_groups(stale) if stale is not None else []
    ng = _empty_group(name)
    for nm, typ in (("i", "NodeSocketFloat"), ("j", "NodeSocketFloat"), ("Seed", "NodeSocketInt")):
        ng.interface.new_socket(name=nm, in_out="INPUT", socket_type=typ)
    ng.interface.new_socket(name="Tile", in_out="OUTPUT", socket_type="NodeSocketFloat")
    gin = ng.nodes.new("NodeGroupInput")
    gin.location = (-300.0, 0.0)
    try:
        tsock, ops = build_tile_index_nodes(ng, gin.outputs["i"], gin.outputs["j"], colors, tiling,
                                            seed_socket=gin.outputs["Seed"])
    except Exception:
        bpy.data.node_groups.remove(ng)
        raise
    gout = ng.nodes.new("NodeGroupOutput")
    gout.location = (ops.width + 200.0, 0.0)
    ng.links.new(tsock, gout.inputs["Tile"])
    remove_unused_groups(shared)  # shared sub-formula groups of the old build, if unused now
    ng[schema.BUILDER_KEY] = tile_index_builder_key()
    return ng


# ----------------------------------------------------------------------------- nested groups (masks, culling)
# Built once per file and shared by every scatter group: node creation slows down with the size of
# the tree, so three small trees build much faster than one large one (see ensure_tile_index_group).

MASK_GROUP = schema.MASK_GROUP
CULL_GROUP = schema.CULL_GROUP
EARLY_CULL_GROUP = schema.EARLY_CULL_GROUP


def _mask_step(builder, inputs, geometry):
    return _masks(builder, inputs, geometry)


def _cull_step(builder, inputs, geometry):
    return _cull(builder, inputs, _camera(builder, inputs), geometry)


def _early_cull_step(builder, inputs, geometry):
    return _pre_cull(builder, inputs, inputs["Bottom"], inputs["Top"], _camera(builder, inputs), geometry)


_MASK_SOCKETS = tuple((n, t) for n, t, *_ in MASK_INPUTS if n not in ("Mask to Scale", "Mask Attribute"))
_CULL_SOCKETS = tuple((n, t) for n, t, *_ in CULL_INPUTS + DRIVEN_CAMERA_INPUTS)
#: group name -> (the group's inputs besides Geometry, the step that builds its nodes)
NESTED_GROUPS = {
    MASK_GROUP: (_MASK_SOCKETS, _mask_step),
    CULL_GROUP: (_CULL_SOCKETS, _cull_step),
    EARLY_CULL_GROUP: (_CULL_SOCKETS + (("Bottom", "NodeSocketFloat"), ("Top", "NodeSocketFloat")), _early_cull_step),
}


def nested_builder_key() -> str:
    """The :data:`schema.BUILDER_KEY` of the masks and culling groups (this module, compat)."""
    return code_digest(_masks, set_transform_matrix_mode, schema)


def ensure_nested_group(name: str):
    """The shared masks / culling group ``name`` of :data:`NESTED_GROUPS` (built once per file)."""
    import bpy

    ng = _current_group(name, nested_builder_key())
    if ng is not None:
        return ng
    ng = _empty_group(name)
    sockets, step = NESTED_GROUPS[name]
    for nm, typ in (("Geometry", "NodeSocketGeometry"),) + sockets:
        ng.interface.new_socket(name=nm, in_out="INPUT", socket_type=typ)
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    try:
        builder = NodeBuilder(ng)
        group_in = builder.node("NodeGroupInput", col=0)
        inputs = {s.name: s for s in group_in.outputs if s.name}
        out = step(builder, inputs, inputs["Geometry"])
        group_out = builder.node("NodeGroupOutput", col=builder.col + 1)
        builder.link(out, group_out.inputs["Geometry"])
        builder.finish()
    except Exception:
        bpy.data.node_groups.remove(ng)
        raise
    ng[schema.BUILDER_KEY] = nested_builder_key()
    schema.stamp(ng)
    return ng


def _call_group(builder, name, inputs, geometry, **extra):
    """A Group node of the nested group ``name`` on ``geometry``: its inputs linked from the scatter
    group's inputs of the same names, or from ``extra``. Returns its Geometry output."""
    node = builder.node("GeometryNodeGroup")
    node.node_tree = ensure_nested_group(name)
    builder.link(geometry, node.inputs["Geometry"])
    for socket in node.inputs:
        if socket.name in extra:
            builder.link(extra[socket.name], socket)
        elif socket.name != "Geometry" and socket.name in inputs:
            builder.link(inputs[socket.name], socket)
    return node.outputs["Geometry"]


class _Target(NamedTuple):
    """The target surface in world space."""

    geometry: object  # the target's geometry transformed to world space
    bound_box: object  # its Bounding Box node (world XY footprint, Z range for the raycast)
    to_object: object  # the inverse of the object's matrix (results go back into object space)


class _Footprint(NamedTuple):
    """The rectangle ``[west, east) x [south, north)`` scattered over (world XY or UV)."""

    west: object
    south: object
    east: object
    north: object


def _build(ng, pt, tiling, tiles_ob):
    """The nodes of a scatter group: the steps of the module docstring, one function each.

    The steps run in this order, so every build makes (and names) the nodes in the same order.
    """
    _interface(ng)
    builder = NodeBuilder(ng)
    group_in = builder.node("NodeGroupInput", col=0)
    inputs = {s.name: s for s in group_in.outputs if s.name}
    group_out = builder.node("NodeGroupOutput", col=40)

    surface, above = _split_avoidance(builder, inputs)
    target = _world_target(builder, inputs, surface)
    footprint = _footprint(builder, inputs, target)
    tile_side = _tile_side(builder, inputs, pt)
    cells = _cell_grid(builder, footprint, tile_side)
    duplicates, tiles_geometry = _cell_tiles(builder, inputs, cells, pt, tiling, tiles_ob)
    tile_points = _tile_points(builder, duplicates, tiles_geometry, tile_side)
    tile_points = _sites_member(builder, inputs, tile_points)
    points = _clip_to_footprint(builder, tile_points, footprint)
    bottom = builder.math("SUBTRACT", builder.xyz(target.bound_box.outputs["Min"])[2], 1.0)
    top = builder.math("ADD", builder.xyz(target.bound_box.outputs["Max"])[2], 1.0)
    early = _call_group(builder, EARLY_CULL_GROUP, inputs, points, Bottom=bottom, Top=top)
    on_surface = _project_down(builder, inputs, target, footprint, early)
    by_uv = _map_by_uv(builder, inputs, target, points)
    placed = builder.switch("GEOMETRY", inputs["UV Mode"], on_surface, by_uv)
    masked = _call_group(builder, MASK_GROUP, inputs, placed)
    kept = _thin_by_rank(builder, inputs, masked, viewport=False)
    kept, passed_down = _avoid(builder, inputs, kept, above)
    shown = _thin_by_rank(builder, inputs, kept, viewport=True)
    visible = _call_group(builder, CULL_GROUP, inputs, shown)
    instances = _instances(builder, inputs, visible)
    _output(builder, inputs, target, instances, group_out, surface, above, passed_down)
    builder.finish()


def _split_avoidance(builder, inputs):
    """The input geometry without, and the avoidance vertices of the scatters above (object space)."""
    separate = builder.node("GeometryNodeSeparateGeometry", inputs["Geometry"],
                            builder.compare("GREATER_THAN", builder.named(schema.ATTR_AVOID_SPACING), 0.0),
                            domain="POINT", col=1)
    return separate.outputs["Inverted"], separate.outputs["Selection"]


def _world_target(builder, inputs, surface) -> _Target:
    """The target's geometry in world space (and its bounding box), and the matrix back to object space."""
    self_object = builder.node("GeometryNodeSelfObject", col=1)
    self_info = builder.node("GeometryNodeObjectInfo", self_object.outputs[0], transform_space="ORIGINAL")
    world = builder.node("GeometryNodeTransform", surface, col=2)
    set_transform_matrix_mode(world)
    builder.link(self_info.outputs["Transform"], world.inputs["Transform"])
    inverse = builder.node("FunctionNodeInvertMatrix", self_info.outputs["Transform"])
    bound_box = builder.node("GeometryNodeBoundBox", world.outputs[0], col=3)
    return _Target(world.outputs[0], bound_box, inverse.outputs["Matrix"])


def _footprint(builder, inputs, target: _Target) -> _Footprint:
    """Step 1: the world XY bounding box of the target, or (UV mode) the bounding box of its UVs."""
    uv_attribute = builder.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_VECTOR")
    builder.link(inputs["UV Map"], uv_attribute.inputs["Name"])
    uv_range = builder.node("GeometryNodeAttributeStatistic", data_type="FLOAT_VECTOR", domain="CORNER")
    builder.link(target.geometry, uv_range.inputs["Geometry"])
    builder.link(uv_attribute.outputs["Attribute"], uv_range.inputs["Attribute"])
    low = builder.switch("VECTOR", inputs["UV Mode"], target.bound_box.outputs["Min"], by_id(uv_range.outputs, "Min"))
    high = builder.switch("VECTOR", inputs["UV Mode"], target.bound_box.outputs["Max"],
                          by_id(uv_range.outputs, "Max"))
    west, south, _ = builder.xyz(low)
    east, north, _ = builder.xyz(high)
    return _Footprint(west, south, east, north)


def _tile_side(builder, inputs, pt):
    """Step 1, the tile side ``L = spacing * sqrt(sqrt(3) * n / 2)`` (``core.points.region.tile_side``)."""
    builder.column(5)
    return builder.math("MULTIPLY", inputs["Spacing"], tile_side_factor(pt.mean_points))


def _cell_grid(builder, footprint: _Footprint, tile_side):
    """Step 2: one point per lattice cell over the footprint (one cell of margin), at (i, j, 0)."""
    def cell_of(coordinate):
        return builder.math("FLOOR", builder.math("DIVIDE", coordinate, tile_side))

    first_i = builder.math("SUBTRACT", cell_of(footprint.west), 1.0)
    first_j = builder.math("SUBTRACT", cell_of(footprint.south), 1.0)
    columns = builder.math("SUBTRACT", builder.math("ADD", cell_of(footprint.east), 2.0), first_i)
    rows = builder.math("SUBTRACT", builder.math("ADD", cell_of(footprint.north), 2.0), first_j)
    count = builder.math("MINIMUM", builder.math("MULTIPLY", columns, rows), float(MAX_CELLS))
    index = builder.node("GeometryNodeInputIndex").outputs[0]
    # (index + 0.5) / columns is at least 0.5/columns away from a whole number: floor is exact in float32
    row = builder.math("FLOOR", builder.math("DIVIDE", builder.math("ADD", index, 0.5), columns))
    column = builder.math("SUBTRACT", index, builder.math("MULTIPLY", row, columns))
    cells = builder.node("GeometryNodePoints", col=7)
    builder.link(count, cells.inputs["Count"])
    builder.link(builder.combine(builder.math("ADD", column, first_i), builder.math("ADD", row, first_j), 0.0),
                 cells.inputs["Position"])
    return cells.outputs[0]


def _cell_tiles(builder, inputs, cells, pt, tiling, tiles_ob):
    """Step 3 and the start of 4: each cell's tile (the shared tile-index group, core.tiling.formula as Math
    nodes), stored on the cell with the tile's first vertex, and the cell duplicated once per point
    of its tile. Returns (the duplicated points, the point-tile geometry)."""
    position = builder.node("GeometryNodeInputPosition", col=8).outputs[0]
    cell_i, cell_j, _ = builder.xyz(position)
    tile_index = builder.node("GeometryNodeGroup", col=9)
    tile_index.node_tree = ensure_tile_index_group(pt.colors, tiling)
    builder.link(cell_i, tile_index.inputs["i"])
    builder.link(cell_j, tile_index.inputs["j"])
    # equal-spacing layers share the sites of the first member (its seed keys the lattice)
    sites_seed = builder.switch("INT", builder.compare("GREATER_THAN", inputs["Sites Members"], 1.5), inputs["Seed"],
                                inputs["Sites Seed"])
    builder.link(sites_seed, tile_index.inputs["Seed"])
    builder.column(10)
    tiles_info = builder.node("GeometryNodeObjectInfo", transform_space="ORIGINAL")
    tiles_info.inputs["Object"].default_value = tiles_ob
    tiles_geometry = tiles_info.outputs["Geometry"]
    tile = builder.math("ROUND", tile_index.outputs["Tile"])
    offset = builder.sample_index(tiles_geometry, builder.named(ATTR_OFFSET, "INT"), tile, "INT")
    count = builder.sample_index(tiles_geometry, builder.named(ATTR_COUNT, "INT"), tile, "INT")
    with_tile = builder.store(cells, ATTR_TILE, tile, "INT")
    with_offset = builder.store(with_tile, ATTR_OFFSET, offset, "INT")
    duplicates = builder.node("GeometryNodeDuplicateElements", with_offset, True, count, domain="POINT")
    return duplicates, tiles_geometry


def _tile_points(builder, duplicates, tiles_geometry, tile_side):
    """Step 4: duplicate ``k`` of a cell takes vertex ``offset + k`` of the point-tile mesh, at world
    position ``(i + x, j + y) * L``, with its rank and the id fields ``(i + 2^22, j + 2^22, k)``."""
    builder.column()
    duplicate = duplicates.outputs["Duplicate Index"]
    # offset + k as a float sum: exact below 2^24 (point tile sets hold far fewer points)
    vertex = builder.math("ADD", builder.named(ATTR_OFFSET, "INT"), duplicate)
    local = builder.sample_index(tiles_geometry, builder.node("GeometryNodeInputPosition").outputs[0], vertex,
                                 "FLOAT_VECTOR")
    rank = builder.sample_index(tiles_geometry, builder.named(ATTR_RANK, "FLOAT"), vertex, "FLOAT")
    cell_position = builder.node("GeometryNodeInputPosition").outputs[0]
    world = builder.vmath("SCALE", builder.vmath("ADD", cell_position, local), tile_side)
    cell_i, cell_j, _ = builder.xyz(cell_position)
    geometry = builder.store(duplicates.outputs["Geometry"], ATTR_RANK, rank, "FLOAT")
    # the id fields of core.instances (exact integers below 2^23 in float32 and int32)
    for name, value in ((schema.ATTR_ID_A, builder.math("ADD", cell_i, float(model.CELL_OFFSET))),
                        (schema.ATTR_ID_B, builder.math("ADD", cell_j, float(model.CELL_OFFSET))),
                        (schema.ATTR_ID_K, duplicate)):
        geometry = builder.store(geometry, name, value, "INT")
    moved = builder.node("GeometryNodeSetPosition", geometry, True, world)
    return moved.outputs[0]


def _clip_to_footprint(builder, points, footprint: _Footprint):
    """Step 5, first part: keep the points inside the footprint."""
    builder.column()
    x, y, _ = builder.xyz(builder.node("GeometryNodeInputPosition").outputs[0])
    inside = builder.boolean(
        "AND",
        builder.boolean("AND", builder.compare("GREATER_EQUAL", x, footprint.west),
                        builder.compare("LESS_THAN", x, footprint.east)),
        builder.boolean("AND", builder.compare("GREATER_EQUAL", y, footprint.south),
                        builder.compare("LESS_THAN", y, footprint.north)))
    clip = builder.node("GeometryNodeDeleteGeometry", points, builder.boolean("NOT", inside), domain="POINT")
    return clip.outputs[0]


def _project_down(builder, inputs, target: _Target, footprint: _Footprint, points):
    """Step 5, world mode: raycast each point down (-Z) onto the surface, density there (and from
    the density image over the footprint rectangle, core's density_rect convention)."""
    builder.column()
    bottom = builder.xyz(target.bound_box.outputs["Min"])[2]
    top = builder.xyz(target.bound_box.outputs["Max"])[2]
    x, y, _ = builder.xyz(builder.node("GeometryNodeInputPosition").outputs[0])
    source = builder.combine(x, y, builder.math("ADD", top, 1.0))
    ray = builder.node("GeometryNodeRaycast", data_type="FLOAT")
    builder.link(target.geometry, ray.inputs["Target Geometry"])
    builder.link(inputs["Density"], ray.inputs["Attribute"])
    builder.link(source, ray.inputs["Source Position"])
    ray.inputs["Ray Direction"].default_value = (0.0, 0.0, -1.0)
    builder.link(builder.math("ADD", builder.math("SUBTRACT", top, bottom), 2.0), ray.inputs["Ray Length"])
    u = builder.math("DIVIDE", builder.math("SUBTRACT", x, footprint.west),
                     builder.math("SUBTRACT", footprint.east, footprint.west))
    v = builder.math("DIVIDE", builder.math("SUBTRACT", y, footprint.south),
                     builder.math("SUBTRACT", footprint.north, footprint.south))
    image = _image_density(builder, inputs, builder.combine(u, v, 0.0))
    density = builder.math("MULTIPLY", ray.outputs["Attribute"], image)
    mask_ray = builder.node("GeometryNodeRaycast", data_type="FLOAT")
    builder.link(target.geometry, mask_ray.inputs["Target Geometry"])
    builder.link(_mask_attribute(builder, inputs), mask_ray.inputs["Attribute"])
    builder.link(source, mask_ray.inputs["Source Position"])
    mask_ray.inputs["Ray Direction"].default_value = (0.0, 0.0, -1.0)
    builder.link(ray.inputs["Ray Length"].links[0].from_socket, mask_ray.inputs["Ray Length"])
    # (a Switch: the second raycast runs only with an attribute mask)
    attribute = builder.switch("FLOAT", inputs["Use Attribute Mask"], 1.0, mask_ray.outputs["Attribute"])
    # one raycast per point: capture everything it gives, then use the captured values
    return _place(builder, points, ray.outputs["Is Hit"], ray.outputs["Hit Position"], ray.outputs["Hit Normal"],
                  density, attribute)


def _map_by_uv(builder, inputs, target: _Target, points):
    """Step 5, UV mode: the points over the UV box mapped onto the surface with Sample UV Surface."""
    builder.column()
    uv = builder.node("GeometryNodeInputPosition").outputs[0]
    uv_map = builder.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_VECTOR")
    builder.link(inputs["UV Map"], uv_map.inputs["Name"])

    def sample_uv(value, data_type):
        sample = builder.node("GeometryNodeSampleUVSurface", data_type=data_type)
        builder.link(target.geometry, sample.inputs["Mesh"])
        builder.set(sample.inputs["Value"], value)
        builder.link(uv_map.outputs["Attribute"], by_id(sample.inputs, "Source UV Map"))
        builder.link(uv, sample.inputs["Sample UV"])
        return sample

    position = sample_uv(builder.node("GeometryNodeInputPosition").outputs[0], "FLOAT_VECTOR")
    normal = sample_uv(builder.node("GeometryNodeInputNormal").outputs[0], "FLOAT_VECTOR")
    surface_density = sample_uv(inputs["Density"], "FLOAT")
    image = _image_density(builder, inputs, uv)
    density = builder.math("MULTIPLY", surface_density.outputs["Value"], image)
    attribute = builder.switch("FLOAT", inputs["Use Attribute Mask"], 1.0,
                               sample_uv(_mask_attribute(builder, inputs), "FLOAT").outputs["Value"])
    return _place(builder, points, position.outputs["Is Valid"], position.outputs["Value"],
                  builder.vmath("NORMALIZE", normal.outputs["Value"]), density, attribute)


def _mask_attribute(builder, inputs):
    """The target's attribute (or vertex group) named by the Mask Attribute input, as a float field."""
    node = builder.node("GeometryNodeInputNamedAttribute", data_type="FLOAT")
    builder.link(inputs["Mask Attribute"], node.inputs["Name"])
    return node.outputs["Attribute"]


def _clamp01(builder, value):
    return builder.math("MINIMUM", builder.math("MAXIMUM", value, 0.0), 1.0)


def _range_mask(builder, value, low, high, falloff):
    """1 inside ``[low, high]``, falling linearly to 0 over ``falloff`` outside it (a hard 0/1 edge
    for falloff 0): ``clamp(min(value - low, high - value) / falloff + 1, 0, 1)``."""
    inside = builder.math("MINIMUM", builder.math("SUBTRACT", value, low), builder.math("SUBTRACT", high, value))
    width = builder.math("MAXIMUM", falloff, HARD_EDGE)
    return _clamp01(builder, builder.math("ADD", builder.math("DIVIDE", inside, width), 1.0))


def _angle_to(builder, normal, direction):
    """The angle (radians) between the unit ``normal`` and ``direction``."""
    unit = builder.vmath("NORMALIZE", direction)
    cosine = builder.math("MINIMUM", builder.math("MAXIMUM", builder.vmath("DOT_PRODUCT", normal, unit, out=1),
                                                  -1.0), 1.0)
    return builder.math("ARCCOSINE", cosine)


def _proximity_distance(builder, inputs):
    """Distance from the point to the nearest object of the Proximity Collection (world space):
    faces of meshes, edges of meshes and of curves (converted to edges); 1e30 when there is none."""
    collection = builder.node("GeometryNodeCollectionInfo", inputs["Proximity Collection"], False, False,
                              transform_space="ORIGINAL")
    real = builder.node("GeometryNodeRealizeInstances", collection.outputs[0])
    curves = builder.node("GeometryNodeCurveToMesh", real.outputs[0])
    join = builder.node("GeometryNodeJoinGeometry")
    builder.link(curves.outputs[0], join.inputs[0])
    builder.link(real.outputs[0], join.inputs[0])
    position = builder.node("GeometryNodeInputPosition").outputs[0]
    distances = []
    for element, geometry in (("FACES", real.outputs[0]), ("EDGES", join.outputs[0]), ("POINTS", join.outputs[0])):
        near = builder.node("GeometryNodeProximity", target_element=element)
        builder.link(geometry, near.inputs[0])
        builder.link(position, by_id(near.inputs, "Source Position") if _has_id(near.inputs, "Source Position")
                     else near.inputs["Sample Position"])
        valid = near.outputs.get("Is Valid")
        distance = near.outputs["Distance"]
        distances.append(distance if valid is None else builder.switch("FLOAT", valid, 1e30, distance))
    return builder.math("MINIMUM", builder.math("MINIMUM", distances[0], distances[1]), distances[2])


def _has_id(sockets, identifier):
    return any(s.identifier == identifier for s in sockets)


def _masks(builder, inputs, placed):
    """Masks (issue #17): slope, altitude, facing, distance to objects, a named attribute, combined
    by Mask Combine (multiply / min / max), times the density, stored as ``ct_mask``. Without any
    mask ``ct_mask`` is the density itself (a Switch: the mask nodes are not evaluated)."""
    builder.column()
    normal = builder.named(schema.ATTR_NORMAL, "FLOAT_VECTOR")
    position = builder.node("GeometryNodeInputPosition").outputs[0]
    altitude = builder.xyz(position)[2]
    slope = _range_mask(builder, _angle_to(builder, normal, (0.0, 0.0, 1.0)), inputs["Slope Min"],
                        inputs["Slope Max"], inputs["Slope Falloff"])
    height = _range_mask(builder, altitude, inputs["Altitude Min"], inputs["Altitude Max"],
                         inputs["Altitude Falloff"])
    facing = _range_mask(builder, _angle_to(builder, normal, inputs["Facing Direction"]), -1.0,
                         inputs["Facing Angle"], inputs["Facing Falloff"])
    near = _range_mask(builder, _proximity_distance(builder, inputs), inputs["Proximity Min"],
                       inputs["Proximity Max"], inputs["Proximity Falloff"])
    attribute = _clamp01(builder, builder.named(schema.ATTR_MASK_ATTRIBUTE))
    masks = ((inputs["Use Slope Mask"], slope), (inputs["Use Altitude Mask"], height),
             (inputs["Use Facing Mask"], facing), (inputs["Use Proximity Mask"], near),
             (inputs["Use Attribute Mask"], attribute))
    builder.column()
    product = minimum = maximum = None
    for use, value in masks:
        one = builder.switch("FLOAT", use, 1.0, value)  # a mask that is off: 1 for multiply and min
        zero = builder.switch("FLOAT", use, 0.0, value)  # and 0 for max
        product = one if product is None else builder.math("MULTIPLY", product, one)
        minimum = one if minimum is None else builder.math("MINIMUM", minimum, one)
        maximum = zero if maximum is None else builder.math("MAXIMUM", maximum, zero)
    combine = builder.node("GeometryNodeIndexSwitch", data_type="FLOAT")
    builder.link(inputs["Mask Combine"], combine.inputs["Index"])
    _index_items(combine, 3)
    for k, value in enumerate((product, minimum, maximum)):
        builder.link(value, combine.inputs[k + 1])
    any_mask = None
    for use, _ in masks:
        any_mask = use if any_mask is None else builder.boolean("OR", any_mask, use)
    density = builder.named(schema.ATTR_DENSITY)
    value = builder.switch("FLOAT", any_mask, density, builder.math("MULTIPLY", density, combine.outputs[0]))
    return builder.store(placed, schema.ATTR_MASK, value, "FLOAT")


def _thin_by_rank(builder, inputs, placed, viewport: bool):
    """Step 5, last part: keep ``rank < mask`` (the density times the masks), or (``viewport``) times
    the viewport fraction in the viewport (what the layers below avoid is the full set)."""
    builder.column()
    if not viewport:
        keep = builder.compare("LESS_THAN", builder.named(ATTR_RANK), builder.named(schema.ATTR_MASK))
        return builder.node("GeometryNodeDeleteGeometry", placed, builder.boolean("NOT", keep),
                            domain="POINT").outputs[0]
    viewport = builder.switch("FLOAT", builder.node("GeometryNodeIsViewport").outputs[0], 1.0,
                              builder.math("MULTIPLY", inputs["Viewport Percent"], 0.01))
    keep = builder.compare("LESS_THAN", builder.named(ATTR_RANK),
                           builder.math("MULTIPLY", builder.named(schema.ATTR_MASK), viewport))
    thinned = builder.node("GeometryNodeDeleteGeometry", placed, builder.boolean("NOT", keep),
                           domain="POINT").outputs[0]
    # a fraction of 1 (renders, 100 % in the viewport) keeps every point that ``rank < mask`` kept
    # already: the (lazy) switch skips that delete pass instead of testing every point again
    return builder.switch("GEOMETRY", builder.compare("LESS_THAN", viewport, 1.0), placed, thinned)


class _Camera(NamedTuple):
    """The culling camera's sockets: the world-to-camera matrix, the projection's 16 values, the
    camera's location and whether there is one."""

    view: object
    projection: object  # the Separate Matrix outputs ("Column c Row r")
    location: object
    valid: object


def _camera(builder, inputs) -> _Camera:
    """The scene's active camera (Use Scene Camera) or the Camera input, for culling."""
    builder.column()
    driven = {n: inputs[n] for n, *_ in DRIVEN_CAMERA_INPUTS if n in inputs}
    chosen = camera_nodes(builder, inputs["Camera"], driven)
    active = camera_nodes(builder, active_camera(builder), driven)
    use_scene = inputs["Use Scene Camera"]
    transform = builder.switch("MATRIX", use_scene, chosen.transform, active.transform)
    location = builder.switch("VECTOR", use_scene, chosen.location, active.location)
    projection = builder.switch("MATRIX", use_scene, chosen.projection, active.projection)
    valid = builder.switch("BOOLEAN", use_scene, chosen.valid, active.valid)
    view = builder.node("FunctionNodeInvertMatrix", transform).outputs["Matrix"]
    return _Camera(view, builder.node("FunctionNodeSeparateMatrix", projection).outputs, location, valid)


def _outside(builder, inputs, camera: _Camera, position):
    """Five values linear in ``position``, each > 0 where the point lies outside one side of the
    widened view (right, left, top, bottom: ``|clip| <= (1 + f) w + margin |P[r][r]|``) and where
    it lies behind the camera (``-w``, outside for >= 0). Linear: a segment whose two ends are
    outside the same side lies outside it entirely."""
    cx, cy, cz = builder.xyz(builder.node("FunctionNodeTransformPoint", position, camera.view).outputs[0])
    p = camera.projection

    def row(r):  # clip coordinate r = P[r] . (cx, cy, cz, 1)
        terms = [builder.math("MULTIPLY", p[f"Column {c + 1} Row {r + 1}"], v) for c, v in enumerate((cx, cy, cz))]
        return builder.math("ADD", builder.math("ADD", terms[0], terms[1]),
                            builder.math("ADD", terms[2], p[f"Column 4 Row {r + 1}"]))

    clip_x, clip_y, clip_w = row(0), row(1), row(3)
    reach = builder.math("MULTIPLY", clip_w, builder.math("ADD", inputs["Frustum Margin Fraction"], 1.0))
    sides = []
    for clip, scale in ((clip_x, p["Column 1 Row 1"]), (clip_y, p["Column 2 Row 2"])):
        limit = builder.math("ADD", reach, builder.math("MULTIPLY", inputs["Frustum Margin"],
                                                        builder.math("ABSOLUTE", scale)))
        sides.append(builder.math("SUBTRACT", clip, limit))
        sides.append(builder.math("SUBTRACT", builder.math("MULTIPLY", clip, -1.0), limit))
    sides.append(builder.math("MULTIPLY", clip_w, -1.0))
    return sides


def _culled_by(builder, inputs, camera: _Camera, out_of_view, too_far, points):
    """Delete the points ``out_of_view`` (with frustum culling) or ``too_far`` (with distance
    culling), when there is a camera; both off, the points pass untouched (a Switch)."""
    out_of_view = builder.boolean("AND", inputs["Use Frustum Culling"], out_of_view)
    too_far = builder.boolean("AND", inputs["Use Distance Culling"], too_far)
    cull = builder.boolean("AND", camera.valid, builder.boolean("OR", out_of_view, too_far))
    culled = builder.node("GeometryNodeDeleteGeometry", points, cull, domain="POINT").outputs[0]
    use = builder.boolean("OR", inputs["Use Frustum Culling"], inputs["Use Distance Culling"])
    return builder.switch("GEOMETRY", use, points, culled)


def _pre_cull(builder, inputs, bottom, top, camera: _Camera, points):
    """World mode, before the raycast: drop the points that :func:`_cull` would drop wherever on
    the surface they land (a point lands somewhere on its vertical segment from ``bottom`` to
    ``top``, the target's Z range widened by 1): the segment is outside one side of the view at both ends, or its
    horizontal distance to the camera is beyond Cull Distance (resp. beyond the margin that keeps
    points near the camera). Only the cheap test runs on every point; :func:`_cull` decides after
    placement, so the result is the same as without this step, with fewer raycasts."""
    builder.column()
    x, y, _ = builder.xyz(builder.node("GeometryNodeInputPosition").outputs[0])
    low = _outside(builder, inputs, camera, builder.combine(x, y, bottom))
    high = _outside(builder, inputs, camera, builder.combine(x, y, top))
    outside = None
    for a, b in zip(low, high):
        side = builder.boolean("AND", builder.compare("GREATER_THAN", a, 0.0), builder.compare("GREATER_THAN", b, 0.0))
        outside = side if outside is None else builder.boolean("OR", outside, side)
    cam_x, cam_y, _ = builder.xyz(camera.location)
    across = builder.vmath("LENGTH", builder.combine(builder.math("SUBTRACT", x, cam_x),
                                                     builder.math("SUBTRACT", y, cam_y)), out=1)
    out_of_view = builder.boolean("AND", outside, builder.compare("GREATER_THAN", across, inputs["Frustum Margin"]))
    too_far = builder.compare("GREATER_THAN", across, inputs["Cull Distance"])
    return _culled_by(builder, inputs, camera, out_of_view, too_far, points)


def _cull(builder, inputs, camera: _Camera, points):
    """Camera culling (issue #17), in the viewport and at render: delete the points outside the
    camera's view (its frustum widened by Frustum Margin, in world units measured sideways at the
    point's depth, and by Frustum Margin Fraction of the view) and those farther from the camera
    than Cull Distance. The camera: the scene's active camera (Use Scene Camera), else the Camera
    input; Object Info and Camera Info evaluate per frame, so an animated camera culls frame by
    frame. Without a camera nothing is culled. Off (the default), the points pass untouched."""
    builder.column()
    position = builder.node("GeometryNodeInputPosition").outputs[0]
    sides = _outside(builder, inputs, camera, position)
    in_view = builder.compare("GREATER_THAN", builder.math("MULTIPLY", sides[-1], -1.0), 0.0)  # w > 0
    for side in sides[:-1]:
        in_view = builder.boolean("AND", in_view, builder.compare("LESS_EQUAL", side, 0.0))
    distance = builder.vmath("DISTANCE", position, camera.location, out=1)
    in_view = builder.boolean("OR", in_view, builder.compare("LESS_EQUAL", distance, inputs["Frustum Margin"]))
    too_far = builder.compare("GREATER_THAN", distance, inputs["Cull Distance"])
    return _culled_by(builder, inputs, camera, builder.boolean("NOT", in_view), too_far, points)


def instance_hash_builder_key() -> str:
    """The :data:`schema.BUILDER_KEY` of the instance-hash group: this module and ``core.instances``."""
    return code_digest(ensure_instance_hash_group, model)


#: the instance-hash group's outputs, in order (hashes in [0, P^2), the pick in [0, Count))
HASH_OUTPUTS = ("Rotation Hash", "Scale Hash", "Pick", "Weight Hash")


def ensure_instance_hash_group():
    """Node group (a, b, k, Seed, Count) -> Rotation Hash, Scale Hash, Pick, Weight Hash:
    ``core.instances.instance_hash`` of the id fields for the four streams, emitted by
    ``shader_nodes.ops.NodeOps`` as Math nodes (exact integers in float32 on 4.2-5.x), and the
    uniform pick ``pick_from_lanes`` of ``Count`` objects. Shared by every scatter group (a small
    tree builds faster, as the tile-index group)."""
    import bpy

    from ..shader_nodes.ops import NodeOps

    name = schema.INSTANCE_HASH_GROUP
    ng = _current_group(name, instance_hash_builder_key())
    if ng is not None:
        return ng
    ng = _empty_group(name)
    for nm in ("a", "b", "k", "Seed", "Count"):
        ng.interface.new_socket(name=nm, in_out="INPUT", socket_type="NodeSocketInt")
    for nm in HASH_OUTPUTS:
        ng.interface.new_socket(name=nm, in_out="OUTPUT", socket_type="NodeSocketFloat")
    try:
        gin = ng.nodes.new("NodeGroupInput")
        gin.location = (-300.0, 0.0)
        ops = NodeOps(ng)
        a, b, k = (ops.input(gin.outputs[nm], 0, 2 ** bits - 1) for nm, bits in zip("abk", model.FIELD_BITS))
        seed = ops.input(gin.outputs["Seed"], 0, SEED_MAX_NODES)
        state = model.id_state(ops, model.seed_state(ops, seed), a, b, k)
        count = ops.input(gin.outputs["Count"], 1, model.MAX_PICK)
        values = (model.stream_hash(ops, state, model.STREAM_ROTATION),
                  model.stream_hash(ops, state, model.STREAM_SCALE),
                  model.pick_from_lanes(ops, *model.stream_lanes(ops, state, model.STREAM_PICK), count),
                  model.stream_hash(ops, state, model.STREAM_WEIGHT))
        gout = ng.nodes.new("NodeGroupOutput")
        gout.location = (ops.width + 200.0, 0.0)
        for nm, v in zip(HASH_OUTPUTS, values):
            ng.links.new(ops.socket(v), gout.inputs[nm])
        ops.finish()
    except Exception:
        bpy.data.node_groups.remove(ng)
        raise
    ng[schema.BUILDER_KEY] = instance_hash_builder_key()
    schema.stamp(ng)
    return ng


def _instance_hash(builder, inputs, count):
    """A Group node of the instance-hash group on the points' id fields: its outputs by name."""
    node = builder.node("GeometryNodeGroup")
    node.node_tree = ensure_instance_hash_group()
    for nm, attr in (("a", schema.ATTR_ID_A), ("b", schema.ATTR_ID_B), ("k", schema.ATTR_ID_K)):
        builder.link(builder.named(attr, "INT"), node.inputs[nm])
    builder.link(inputs["Seed"], node.inputs["Seed"])
    # Count: the collection's children (at least 1, at most MAX_PICK: the range the group is exact for)
    builder.link(builder.math("MINIMUM", builder.math("MAXIMUM", count, 1.0), float(model.MAX_PICK)),
                 node.inputs["Count"])
    return {nm: node.outputs[nm] for nm in HASH_OUTPUTS}


def _unit(builder, h):
    """``u = h / P^2`` as node math does it (``core.instances.rotation_float32``)."""
    return builder.math("DIVIDE", h, float(model.HASH_RANGE))


def _instances(builder, inputs, points):
    """Step 6: Instance on Points (Pick Instance for collections); rotation, scale and pick from
    ``core.instances`` (module docstring), aligned to the normal by a factor."""
    builder.column()
    object_info = builder.node("GeometryNodeObjectInfo", inputs["Instance Object"], True, transform_space="ORIGINAL")
    collection_info = builder.node("GeometryNodeCollectionInfo", inputs["Instance Collection"], True, True,
                                   transform_space="ORIGINAL")
    instance = builder.switch("GEOMETRY", inputs["Use Collection"], object_info.outputs["Geometry"],
                              collection_info.outputs[0])
    size = builder.node("GeometryNodeAttributeDomainSize", component="INSTANCES")
    builder.link(collection_info.outputs[0], size.inputs[0])
    children_count = size.outputs["Instance Count"]
    hashed = _instance_hash(builder, inputs, children_count)
    # the float steps of core.instances.rotation_float32 / scale_float32
    model_angle = builder.math("MULTIPLY", _unit(builder, hashed["Rotation Hash"]), 2.0 * math.pi)
    model_scale = builder.math("ADD", builder.math("MULTIPLY", _unit(builder, hashed["Scale Hash"]),
                                                   builder.math("SUBTRACT", inputs["Scale Max"], inputs["Scale Min"])),
                               inputs["Scale Min"])
    rotation = _rotation(builder, inputs, model_angle)
    # what exporters read: the model's rotation, the alignment applied, Blender's 24-bit id
    points = builder.store(points, schema.ATTR_ROTATION, model_angle, "FLOAT")
    points = builder.store(points, schema.ATTR_ALIGNMENT, inputs["Align to Normal"], "FLOAT")
    # Blender's int32 id (motion blur): h_rotation + P^2 (k mod 4) < 2^24, exact in float32
    k_mod_4 = builder.math("FLOORED_MODULO", builder.named(schema.ATTR_ID_K, "INT"), 4.0)
    blender_id = builder.math("ADD", hashed["Rotation Hash"],
                              builder.math("MULTIPLY", k_mod_4, float(model.HASH_RANGE)))
    points = builder.store(points, ATTR_ID, blender_id, "INT")
    display = _display(builder, inputs)
    shown = builder.node("GeometryNodeIndexSwitch", data_type="GEOMETRY")
    builder.link(display, shown.inputs["Index"])
    _index_items(shown, 4)
    bounds = builder.node("GeometryNodeBoundBox", instance)
    proxy = builder.node("GeometryNodeObjectInfo", inputs["Proxy Object"], True, transform_space="ORIGINAL")
    for k, geometry in enumerate((instance, builder.node("GeometryNodeMeshToCurve", bounds.outputs[0]).outputs[0],
                                  None, proxy.outputs["Geometry"])):
        if geometry is not None:
            builder.link(geometry, shown.inputs[k + 1])
    full = builder.compare("EQUAL", display, 0.0)
    # mask to scale: the scale times 1 + s (mask - 1) (exactly 1 for s = 0)
    by_mask = builder.math("ADD", builder.math("MULTIPLY", inputs["Mask to Scale"],
                                               builder.math("SUBTRACT", builder.named(schema.ATTR_MASK), 1.0)), 1.0)
    on_points = builder.node("GeometryNodeInstanceOnPoints", points, True, shown.outputs[0])
    builder.link(builder.boolean("AND", inputs["Use Collection"], full), on_points.inputs["Pick Instance"])
    builder.link(_weighted_pick(builder, inputs, children_count, hashed), on_points.inputs["Instance Index"])
    builder.link(rotation, on_points.inputs["Rotation"])
    builder.link(builder.math("MULTIPLY", model_scale, by_mask), on_points.inputs["Scale"])
    # points display: the points themselves, a tenth of the spacing in radius
    dots = builder.node("GeometryNodeSetPointRadius", points, True, builder.math("MULTIPLY", inputs["Spacing"], 0.1))
    return builder.switch("GEOMETRY", builder.compare("EQUAL", display, float(DISPLAY_MODES["POINTS"])),
                          on_points.outputs[0], dots.outputs[0])


def _index_items(node, count):
    """Give an Index Switch ``count`` items (its inputs end with a virtual ``__extend__`` socket)."""
    while len([s for s in node.inputs if s.name != "Index" and s.identifier != "__extend__"]) < count:
        node.index_switch_items.new()


def _display(builder, inputs):
    """The display mode in effect: the Display input in the viewport, FULL (0) at render."""
    return builder.switch("INT", builder.node("GeometryNodeIsViewport").outputs[0], 0, inputs["Display"])


def _rotation(builder, inputs, angle):
    """The instance rotation by Rotation Mode: aligned to the normal (by Align to Normal), turned by
    ``angle`` about the normal, or about world Z."""
    align = builder.node("FunctionNodeAlignRotationToVector", None, inputs["Align to Normal"],
                         builder.named(schema.ATTR_NORMAL, "FLOAT_VECTOR"), axis="Z", pivot_axis="AUTO")
    spin = builder.node("FunctionNodeAxisAngleToRotation", (0.0, 0.0, 1.0), angle)
    about_normal = builder.node("FunctionNodeRotateRotation", align.outputs[0], spin.outputs[0],
                                rotation_space="LOCAL")
    about_z = builder.node("FunctionNodeRotateRotation", align.outputs[0], spin.outputs[0], rotation_space="GLOBAL")
    by_mode = builder.node("GeometryNodeIndexSwitch", data_type="ROTATION")
    builder.link(inputs["Rotation Mode"], by_mode.inputs["Index"])
    builder.link(align.outputs[0], by_mode.inputs[1])
    builder.link(about_normal.outputs[0], by_mode.inputs[2])
    _index_items(by_mode, 3)  # (the virtual __extend__ socket is no item: mode Z was the identity before)
    builder.link(about_z.outputs[0], by_mode.inputs[3])
    return by_mode.outputs[0]


def _output(builder, inputs, target: _Target, instances, group_out, surface, above, passed_down):
    """The instances and this layer's avoidance vertices back in object space, joined with the
    surface (if Keep Surface) and the avoidance vertices of the scatters above (always)."""
    mine = builder.node("GeometryNodeJoinGeometry")
    builder.link(passed_down, mine.inputs[0])
    builder.link(instances, mine.inputs[0])
    back = builder.node("GeometryNodeTransform", mine.outputs[0])
    set_transform_matrix_mode(back)
    builder.link(target.to_object, back.inputs["Transform"])
    kept_surface = builder.switch("GEOMETRY", inputs["Keep Surface"], None, surface)
    join = builder.node("GeometryNodeJoinGeometry")
    builder.link(back.outputs[0], join.inputs[0])
    builder.link(above, join.inputs[0])
    builder.link(kept_surface, join.inputs[0])
    builder.link(join.outputs[0], group_out.inputs["Geometry"])


def _layer_radius(builder, inputs):
    """The radius in effect: Radius, or spacing / 4 (Auto Radius; ``core.distribution.Layer.r``)."""
    auto = builder.math("MULTIPLY", inputs["Spacing"], 0.25)
    return builder.switch("FLOAT", inputs["Auto Radius"], inputs["Radius"], auto)


def _sites_member(builder, inputs, points):
    """Layers of equal spacing share one set of sites (``core.distribution``): with Sites Members
    k > 1, the lattice is keyed by the Sites Seed (the first member's seed) and a site is this layer's
    iff ``core.instances.picks(id, Sites Seed, k)`` is its Sites Member index."""
    builder.column()
    node = builder.node("GeometryNodeGroup")
    node.node_tree = ensure_instance_hash_group()
    for nm, attr in (("a", schema.ATTR_ID_A), ("b", schema.ATTR_ID_B), ("k", schema.ATTR_ID_K)):
        builder.link(builder.named(attr, "INT"), node.inputs[nm])
    builder.link(inputs["Sites Seed"], node.inputs["Seed"])
    members = builder.math("MINIMUM", builder.math("MAXIMUM", inputs["Sites Members"], 1.0), 64.0)
    builder.link(members, node.inputs["Count"])
    shared = builder.compare("GREATER_THAN", inputs["Sites Members"], 1.5)
    other = builder.compare("NOT_EQUAL", node.outputs["Pick"], inputs["Sites Member"])
    mine = builder.node("GeometryNodeDeleteGeometry", points, other, domain="POINT").outputs[0]
    return builder.switch("GEOMETRY", shared, points, mine)  # lazy: no hash for a layer of its own


def _avoid(builder, inputs, kept, above):
    """Layers that avoid each other (``core.distribution``'s rule): drop a point closer (in XY) than
    ``radius(a) + radius(this)`` to a kept point of a scatter ``a`` above with a larger spacing
    (its avoidance vertices, one group per scatter). Returns (the kept points, this layer's
    avoidance vertices: the kept points at z = 0 with spacing, radius and layer number)."""
    builder.column()
    above_world = builder.node("GeometryNodeTransform", above)
    set_transform_matrix_mode(above_world)
    self_info = builder.node("GeometryNodeObjectInfo", builder.node("GeometryNodeSelfObject").outputs[0],
                             transform_space="ORIGINAL")
    builder.link(self_info.outputs["Transform"], above_world.inputs["Transform"])
    carriers = above_world.outputs[0]
    radius = _layer_radius(builder, inputs)
    x, y, _ = builder.xyz(builder.node("GeometryNodeInputPosition").outputs[0])
    flat = builder.combine(x, y, 0.0)
    layer = builder.named(schema.ATTR_AVOID_LAYER, "INT")
    blocked = None
    for slot in range(1, MAX_AVOIDED + 1):
        in_slot = builder.compare("EQUAL", layer, float(slot))
        stats = {}
        for name in (schema.ATTR_AVOID_SPACING, schema.ATTR_AVOID_RADIUS):
            stat = builder.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
            builder.link(carriers, stat.inputs["Geometry"])
            builder.link(in_slot, stat.inputs["Selection"])
            builder.link(builder.named(name), stat.inputs["Attribute"])
            stats[name] = stat.outputs["Max"]
        reach = builder.math("ADD", stats[schema.ATTR_AVOID_RADIUS], radius)
        larger = builder.compare("GREATER_THAN", stats[schema.ATTR_AVOID_SPACING], inputs["Spacing"])
        near = builder.node("GeometryNodeProximity", target_element="POINTS")
        builder.link(carriers, near.inputs[0])
        builder.link(layer, near.inputs["Group ID"])
        builder.set(near.inputs["Sample Group ID"], slot)
        builder.link(flat, near.inputs["Sample Position"])
        close = builder.compare("LESS_THAN", near.outputs["Distance"], reach)
        hit = builder.boolean("AND", builder.boolean("AND", larger, near.outputs["Is Valid"]),
                              builder.boolean("AND", close, builder.compare("GREATER_THAN", reach, 0.0)))
        blocked = hit if blocked is None else builder.boolean("OR", blocked, hit)
    avoided = builder.node("GeometryNodeDeleteGeometry", kept, blocked, domain="POINT").outputs[0]
    # lazy switches: nothing above (or avoidance off) costs no proximity query
    above_count = builder.node("GeometryNodeAttributeDomainSize", component="MESH")
    builder.link(carriers, above_count.inputs[0])
    any_above = builder.compare("GREATER_THAN", above_count.outputs["Point Count"], 0.5)
    kept = builder.switch("GEOMETRY", builder.boolean("AND", inputs["Avoid Larger Layers"], any_above), kept, avoided)
    # this layer's avoidance vertices: fresh points (no other attributes) at the kept points, z = 0
    size = builder.node("GeometryNodeAttributeDomainSize", component="POINTCLOUD")
    builder.link(kept, size.inputs[0])
    index = builder.node("GeometryNodeInputIndex").outputs[0]
    where = builder.sample_index(kept, flat, index, "FLOAT_VECTOR")
    fresh = builder.node("GeometryNodePoints")
    builder.link(size.outputs["Point Count"], fresh.inputs["Count"])
    builder.link(where, fresh.inputs["Position"])
    top = builder.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
    builder.link(carriers, top.inputs["Geometry"])
    builder.link(layer, top.inputs["Attribute"])
    mine = builder.math("ADD", top.outputs["Max"], 1.0)
    verts = builder.node("GeometryNodePointsToVertices", fresh.outputs[0]).outputs[0]
    verts = builder.store(verts, schema.ATTR_AVOID_SPACING, inputs["Spacing"], "FLOAT")
    verts = builder.store(verts, schema.ATTR_AVOID_RADIUS, radius, "FLOAT")
    verts = builder.store(verts, schema.ATTR_AVOID_LAYER, mine, "INT")
    return kept, verts


def _place(builder, points, valid, position, normal, density, attribute):
    """Capture (valid, position, normal, density, mask attribute) on ``points`` at once, drop the
    invalid, move the rest."""
    capture = builder.node("GeometryNodeCaptureAttribute", domain="POINT")
    for data_type, name in (("BOOLEAN", "valid"), ("VECTOR", "position"), ("VECTOR", "normal"),
                            ("FLOAT", "density"), ("FLOAT", "attribute")):
        capture.capture_items.new(data_type, name)
    builder.link(points, capture.inputs["Geometry"])
    values = [s for s in capture.inputs if s.type not in ("GEOMETRY", "CUSTOM")]
    captured = [s for s in capture.outputs if s.type not in ("GEOMETRY", "CUSTOM")]
    for socket, value in zip(values, (valid, position, normal, density, attribute)):
        builder.link(value, socket)
    geometry = builder.node("GeometryNodeDeleteGeometry", capture.outputs["Geometry"],
                            builder.boolean("NOT", captured[0]), domain="POINT").outputs[0]
    geometry = builder.store(geometry, schema.ATTR_DENSITY, captured[3], "FLOAT")
    geometry = builder.store(geometry, schema.ATTR_MASK_ATTRIBUTE, captured[4], "FLOAT")
    geometry = builder.store(geometry, schema.ATTR_NORMAL, captured[2], "FLOAT_VECTOR")
    return builder.node("GeometryNodeSetPosition", geometry, True, captured[1]).outputs[0]


def _weighted_pick(builder, inputs, children_count, hashed):
    """Instance index: uniform (``core.instances.picks``), or by the weights of the first children
    (Collection Info order, ``core.instances.weighted_picks``): the number of cumulative weights at
    or below ``r = u * W`` (``u`` of the weight stream, W = sum of the weights of the existing children).
    """
    cumulative = []
    total = 0.0
    for child in range(PICK_WEIGHTS):
        weight = builder.math("MULTIPLY", inputs[f"Weight {child + 1}"],
                              builder.math("GREATER_THAN", children_count, child + 0.5))
        total = weight if child == 0 else builder.math("ADD", total, weight)
        cumulative.append(total)
    draw = builder.math("MULTIPLY", _unit(builder, hashed["Weight Hash"]), total)
    index = None
    for threshold in cumulative[:-1]:
        step = builder.math("GREATER_THAN", builder.math("SUBTRACT", draw, threshold), -1e-12)  # draw >= threshold
        index = step if index is None else builder.math("ADD", index, step)
    return builder.switch("INT", inputs["Use Weights"], hashed["Pick"], index)


def _image_density(builder, inputs, uv):
    """Mean of the density image's RGB at ``uv`` (Closest, clamped), or 1 without an image."""
    texture = builder.node("GeometryNodeImageTexture", interpolation="Closest", extension="EXTEND")
    builder.link(inputs["Density Image"], texture.inputs["Image"])
    builder.link(uv, texture.inputs["Vector"])
    mean = builder.vmath("DOT_PRODUCT", texture.outputs["Color"], (1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0), out=1)
    return builder.switch("FLOAT", inputs["Use Density Image"], 1.0, mean)
