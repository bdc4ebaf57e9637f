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
3. the cell's tile ``t`` from ``shader_nodes.build_tile_index_nodes`` (the ``core.formula`` math),
   in a shared nested group ``CT Tile Index C<C> <tiling>`` (deterministic: Group nodes of the
   shared ``CT Lattice Field`` / ``CT Deterministic Color C<C>`` groups, see ``shader_nodes.ops``);
4. **Duplicate Elements** with amount ``count[t]``: the duplicate ``k`` takes vertex ``offset[t] + k``
   of the point-tile mesh (Sample Index), position ``(i + x, j + y) * L``;
5. keep points inside the footprint, raycast them down (-Z) onto the surface (UV mode: points over
   the UV bounding box mapped with Sample UV Surface), keep ``rank < density`` (times the viewport
   fraction in the viewport);
6. Instance on Points (Pick Instance for collections), scale and rotation random per stable id
   ``hash(i, j, k)``, aligned to the normal by a factor.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.formula import SEED_MAX_NODES
from ..core.points.hexagonal import tile_side_factor
from ..shader_nodes import schema
from ..shader_nodes.builders import NodeBuilder, by_id
from ..shader_nodes.compat import set_transform_matrix_mode, stable_id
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

    return code_digest(_build, set_transform_matrix_mode, tile_side_factor, schema, lattice_nodes)


def tile_index_builder_key() -> str:
    """The :data:`schema.BUILDER_KEY` of tile-index groups: the digest of this module's
    :func:`ensure_tile_index_group` and the lattice builder it calls."""
    from ..shader_nodes import lattice_nodes

    return code_digest(ensure_tile_index_group, lattice_nodes)


def group_name(pt, tiling: str) -> str:
    return f"{GROUP_PREFIX} {pointtiles_key(pt)} {tiling}"


def ensure_scatter_group(pt, tiling: str = "deterministic", rebuild: bool = False):
    """The scatter node group for point tile set ``pt`` and lattice mode ``tiling`` (built once)."""
    import bpy

    name = group_name(pt, tiling)
    ng = bpy.data.node_groups.get(name)
    if ng is not None and not rebuild and ng.get(schema.BUILDER_KEY) == scatter_builder_key():
        return ng
    tiles_ob = ensure_pointtiles_object(pt)
    if ng is None:
        ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    else:
        ng.nodes.clear()
        ng.interface.clear()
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


def tile_index_group_name(colors: int, tiling: str) -> str:
    return schema.TILE_INDEX_GROUP.format(colors=colors, tiling=tiling)


def ensure_tile_index_group(colors: int, tiling: str):
    """Node group (i, j, Seed) -> Tile: the lattice cell's tile index, ``core.formula`` as Math nodes.

    Built by ``shader_nodes.build_tile_index_nodes`` in a group of its own (node creation slows down
    with the size of the tree, so a small tree builds faster) and shared by every scatter group.
    """
    import bpy

    from ..shader_nodes import build_tile_index_nodes
    from ..shader_nodes.ops import nested_groups, remove_unused_groups

    name = tile_index_group_name(colors, tiling)
    ng = bpy.data.node_groups.get(name)
    if ng is not None and ng.get(schema.BUILDER_KEY) == tile_index_builder_key():
        return ng
    shared = []
    if ng is None:
        ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    else:
        shared = nested_groups(ng)
        ng.nodes.clear()
        ng.interface.clear()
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


def _build(ng, pt, tiling, tiles_ob):
    _interface(ng)
    b = NodeBuilder(ng)
    gin = b.node("NodeGroupInput", col=0)
    I = {s.name: s for s in gin.outputs if s.name}
    gout = b.node("NodeGroupOutput", col=40)

    # --- world-space target
    selfob = b.node("GeometryNodeSelfObject", col=1)
    selfinfo = b.node("GeometryNodeObjectInfo", selfob.outputs[0], transform_space="ORIGINAL")
    world = b.node("GeometryNodeTransform", I["Geometry"], col=2)
    set_transform_matrix_mode(world)
    b.link(selfinfo.outputs["Transform"], world.inputs["Transform"])
    target = world.outputs[0]
    inv = b.node("FunctionNodeInvertMatrix", selfinfo.outputs["Transform"])

    # --- footprint: world XY bounding box, or UV bounding box
    bbox = b.node("GeometryNodeBoundBox", target, col=3)
    uvattr = b.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_VECTOR")
    b.link(I["UV Map"], uvattr.inputs["Name"])
    uvstat = b.node("GeometryNodeAttributeStatistic", data_type="FLOAT_VECTOR", domain="CORNER")
    b.link(target, uvstat.inputs["Geometry"])
    b.link(uvattr.outputs["Attribute"], uvstat.inputs["Attribute"])
    lo = b.switch("VECTOR", I["UV Mode"], bbox.outputs["Min"], by_id(uvstat.outputs, "Min"))
    hi = b.switch("VECTOR", I["UV Mode"], bbox.outputs["Max"], by_id(uvstat.outputs, "Max"))
    x0, y0, _ = b.xyz(lo)
    x1, y1, _ = b.xyz(hi)

    # --- tile side L and the cell grid
    b.column(5)
    factor = tile_side_factor(pt.mean_points)
    L = b.math("MULTIPLY", I["Spacing"], factor)
    ci0 = b.math("SUBTRACT", b.math("FLOOR", b.math("DIVIDE", x0, L)), 1.0)
    cj0 = b.math("SUBTRACT", b.math("FLOOR", b.math("DIVIDE", y0, L)), 1.0)
    nx = b.math("SUBTRACT", b.math("ADD", b.math("FLOOR", b.math("DIVIDE", x1, L)), 2.0), ci0)
    ny = b.math("SUBTRACT", b.math("ADD", b.math("FLOOR", b.math("DIVIDE", y1, L)), 2.0), cj0)
    ncell = b.math("MINIMUM", b.math("MULTIPLY", nx, ny), float(MAX_CELLS))
    idx = b.node("GeometryNodeInputIndex").outputs[0]
    # (idx + 0.5) / nx is at least 0.5/nx away from a whole number: floor is exact in float32
    row = b.math("FLOOR", b.math("DIVIDE", b.math("ADD", idx, 0.5), nx))
    colm = b.math("SUBTRACT", idx, b.math("MULTIPLY", row, nx))
    cells = b.node("GeometryNodePoints", col=7)
    b.link(ncell, cells.inputs["Count"])
    b.link(b.combine(b.math("ADD", colm, ci0), b.math("ADD", row, cj0), 0.0), cells.inputs["Position"])

    # --- tile index per cell (the shared lattice builder: core.formula as Math nodes)
    pos = b.node("GeometryNodeInputPosition", col=8).outputs[0]
    ci, cj, _ = b.xyz(pos)
    tidx = b.node("GeometryNodeGroup", col=9)
    tidx.node_tree = ensure_tile_index_group(pt.colors, tiling)
    b.link(ci, tidx.inputs["i"])
    b.link(cj, tidx.inputs["j"])
    b.link(I["Seed"], tidx.inputs["Seed"])
    tsock = tidx.outputs["Tile"]
    b.column(10)
    tiles_info = b.node("GeometryNodeObjectInfo", transform_space="ORIGINAL")
    tiles_info.inputs["Object"].default_value = tiles_ob
    tiles_geo = tiles_info.outputs["Geometry"]
    t_int = b.math("ROUND", tsock)
    offset = b.sample_index(tiles_geo, b.named(ATTR_OFFSET, "INT"), t_int, "INT")
    count = b.sample_index(tiles_geo, b.named(ATTR_COUNT, "INT"), t_int, "INT")
    c1 = b.store(cells.outputs[0], ATTR_TILE, t_int, "INT")
    c2 = b.store(c1, ATTR_OFFSET, offset, "INT")
    dup = b.node("GeometryNodeDuplicateElements", c2, True, count, domain="POINT")

    # --- tile points of each cell
    b.column()
    k = dup.outputs["Duplicate Index"]
    # offset + k as a float sum: exact below 2^24 (point tile sets hold far fewer points)
    q = b.math("ADD", b.named(ATTR_OFFSET, "INT"), k)
    local = b.sample_index(tiles_geo, b.node("GeometryNodeInputPosition").outputs[0], q, "FLOAT_VECTOR")
    rank = b.sample_index(tiles_geo, b.named(ATTR_RANK, "FLOAT"), q, "FLOAT")
    cellpos = b.node("GeometryNodeInputPosition").outputs[0]
    pw = b.vmath("SCALE", b.vmath("ADD", cellpos, local), L)
    # stable id: hash of (i, j, k)
    cx, cy, _ = b.xyz(cellpos)
    g1 = b.store(dup.outputs["Geometry"], ATTR_RANK, rank, "FLOAT")
    g2 = b.store(g1, ATTR_ID, stable_id(b, cx, cy, k), "INT")
    setp = b.node("GeometryNodeSetPosition", g2, True, pw)

    # --- keep the points in the footprint
    b.column()
    px, py, _ = b.xyz(b.node("GeometryNodeInputPosition").outputs[0])
    inside = b.boolean("AND",
                       b.boolean("AND", b.compare("GREATER_EQUAL", px, x0), b.compare("LESS_THAN", px, x1)),
                       b.boolean("AND", b.compare("GREATER_EQUAL", py, y0), b.compare("LESS_THAN", py, y1)))
    clip = b.node("GeometryNodeDeleteGeometry", setp.outputs[0], b.boolean("NOT", inside), domain="POINT")
    pts = clip.outputs[0]

    # --- world mode: raycast down onto the surface
    b.column()
    zlo, zhi = b.xyz(bbox.outputs["Min"])[2], b.xyz(bbox.outputs["Max"])[2]
    ppos = b.node("GeometryNodeInputPosition").outputs[0]
    ppx, ppy, _ = b.xyz(ppos)
    src = b.combine(ppx, ppy, b.math("ADD", zhi, 1.0))
    ray = b.node("GeometryNodeRaycast", data_type="FLOAT")
    b.link(target, ray.inputs["Target Geometry"])
    b.link(I["Density"], ray.inputs["Attribute"])
    b.link(src, ray.inputs["Source Position"])
    ray.inputs["Ray Direction"].default_value = (0.0, 0.0, -1.0)
    b.link(b.math("ADD", b.math("SUBTRACT", zhi, zlo), 2.0), ray.inputs["Ray Length"])
    # density image over the footprint rectangle (core's density_rect convention)
    u_w = b.math("DIVIDE", b.math("SUBTRACT", ppx, x0), b.math("SUBTRACT", x1, x0))
    v_w = b.math("DIVIDE", b.math("SUBTRACT", ppy, y0), b.math("SUBTRACT", y1, y0))
    w_img = _image_density(b, I, b.combine(u_w, v_w, 0.0))
    w_dens = b.math("MULTIPLY", ray.outputs["Attribute"], w_img)
    # one raycast per point: capture everything it gives, then use the captured values
    w_geo = _place(b, pts, ray.outputs["Is Hit"], ray.outputs["Hit Position"], ray.outputs["Hit Normal"], w_dens)

    # --- UV mode: points over the UV box mapped with Sample UV Surface
    b.column()
    uvpos = b.node("GeometryNodeInputPosition").outputs[0]
    uvmap = b.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_VECTOR")
    b.link(I["UV Map"], uvmap.inputs["Name"])

    def sample_uv(value, data_type):
        n = b.node("GeometryNodeSampleUVSurface", data_type=data_type)
        b.link(target, n.inputs["Mesh"])
        b.set(n.inputs["Value"], value)
        b.link(uvmap.outputs["Attribute"], by_id(n.inputs, "Source UV Map"))
        b.link(uvpos, n.inputs["Sample UV"])
        return n

    s_pos = sample_uv(b.node("GeometryNodeInputPosition").outputs[0], "FLOAT_VECTOR")
    s_nrm = sample_uv(b.node("GeometryNodeInputNormal").outputs[0], "FLOAT_VECTOR")
    s_den = sample_uv(I["Density"], "FLOAT")
    u_img = _image_density(b, I, uvpos)
    u_dens = b.math("MULTIPLY", s_den.outputs["Value"], u_img)
    u_geo = _place(b, pts, s_pos.outputs["Is Valid"], s_pos.outputs["Value"],
                   b.vmath("NORMALIZE", s_nrm.outputs["Value"]), u_dens)

    placed = b.switch("GEOMETRY", I["UV Mode"], w_geo, u_geo)

    # --- density by rank (the viewport fraction on top, in the viewport only)
    b.column()
    vp = b.switch("FLOAT", b.node("GeometryNodeIsViewport").outputs[0], 1.0,
                  b.math("MULTIPLY", I["Viewport Percent"], 0.01))
    keep = b.compare("LESS_THAN", b.named(ATTR_RANK), b.math("MULTIPLY", b.named(schema.ATTR_DENSITY), vp))
    kept = b.node("GeometryNodeDeleteGeometry", placed, b.boolean("NOT", keep), domain="POINT").outputs[0]

    # --- instances
    b.column()
    pid = b.named(ATTR_ID, "INT")
    obinfo = b.node("GeometryNodeObjectInfo", I["Instance Object"], True, transform_space="ORIGINAL")
    colinfo = b.node("GeometryNodeCollectionInfo", I["Instance Collection"], True, True,
                     transform_space="ORIGINAL")
    inst_geo = b.switch("GEOMETRY", I["Use Collection"], obinfo.outputs["Geometry"], colinfo.outputs[0])
    rnd_scale = b.node("FunctionNodeRandomValue", data_type="FLOAT")
    b.link(I["Scale Min"], by_id(rnd_scale.inputs, "Min_001"))
    b.link(I["Scale Max"], by_id(rnd_scale.inputs, "Max_001"))
    b.link(pid, rnd_scale.inputs["ID"])
    b.link(I["Seed"], rnd_scale.inputs["Seed"])
    rnd_angle = b.node("FunctionNodeRandomValue", data_type="FLOAT")
    by_id(rnd_angle.inputs, "Min_001").default_value = 0.0
    by_id(rnd_angle.inputs, "Max_001").default_value = 2.0 * math.pi
    b.link(pid, rnd_angle.inputs["ID"])
    b.link(b.math("ADD", I["Seed"], 1.0), rnd_angle.inputs["Seed"])
    rnd_pick = b.node("FunctionNodeRandomValue", data_type="INT")
    by_id(rnd_pick.inputs, "Min_002").default_value = 0
    by_id(rnd_pick.inputs, "Max_002").default_value = 1 << 30
    b.link(pid, rnd_pick.inputs["ID"])
    b.link(b.math("ADD", I["Seed"], 2.0), rnd_pick.inputs["Seed"])

    align = b.node("FunctionNodeAlignRotationToVector", None, I["Align to Normal"],
                   b.named(schema.ATTR_NORMAL, "FLOAT_VECTOR"),
                   axis="Z", pivot_axis="AUTO")
    spin = b.node("FunctionNodeAxisAngleToRotation", (0.0, 0.0, 1.0), _value_out(rnd_angle, "FLOAT"))
    about_n = b.node("FunctionNodeRotateRotation", align.outputs[0], spin.outputs[0], rotation_space="LOCAL")
    about_z = b.node("FunctionNodeRotateRotation", align.outputs[0], spin.outputs[0], rotation_space="GLOBAL")
    rsw = b.node("GeometryNodeIndexSwitch", data_type="ROTATION")
    b.link(I["Rotation Mode"], rsw.inputs["Index"])
    b.link(align.outputs[0], rsw.inputs[1])
    b.link(about_n.outputs[0], rsw.inputs[2])
    if len([s for s in rsw.inputs if s.name != "Index"]) < 3:
        rsw.index_switch_items.new()
    b.link(about_z.outputs[0], rsw.inputs[3])

    iop = b.node("GeometryNodeInstanceOnPoints", kept, True, inst_geo)
    b.link(I["Use Collection"], iop.inputs["Pick Instance"])
    b.link(_weighted_pick(b, I, colinfo.outputs[0], pid, _value_out(rnd_pick, "INT")),
           iop.inputs["Instance Index"])
    b.link(rsw.outputs[0], iop.inputs["Rotation"])
    b.link(_value_out(rnd_scale, "FLOAT"), iop.inputs["Scale"])

    back = b.node("GeometryNodeTransform", iop.outputs[0])
    set_transform_matrix_mode(back)
    b.link(inv.outputs["Matrix"], back.inputs["Transform"])
    surface = b.switch("GEOMETRY", I["Keep Surface"], None, I["Geometry"])
    join = b.node("GeometryNodeJoinGeometry")
    b.link(back.outputs[0], join.inputs[0])
    b.link(surface, join.inputs[0])
    b.link(join.outputs[0], gout.inputs["Geometry"])
    b.finish()


def _place(b, pts, valid, position, normal, density):
    """Capture (valid, position, normal, density) on ``pts`` at once, drop the invalid, move the rest."""
    cap = b.node("GeometryNodeCaptureAttribute", domain="POINT")
    for typ, nm in (("BOOLEAN", "valid"), ("VECTOR", "position"), ("VECTOR", "normal"), ("FLOAT", "density")):
        cap.capture_items.new(typ, nm)
    b.link(pts, cap.inputs["Geometry"])
    vals = [s for s in cap.inputs if s.type not in ("GEOMETRY", "CUSTOM")]
    outs = [s for s in cap.outputs if s.type not in ("GEOMETRY", "CUSTOM")]
    for sock, v in zip(vals, (valid, position, normal, density)):
        b.link(v, sock)
    g = b.node("GeometryNodeDeleteGeometry", cap.outputs["Geometry"], b.boolean("NOT", outs[0]),
               domain="POINT").outputs[0]
    g = b.store(g, schema.ATTR_DENSITY, outs[3], "FLOAT")
    g = b.store(g, schema.ATTR_NORMAL, outs[2], "FLOAT_VECTOR")
    return b.node("GeometryNodeSetPosition", g, True, outs[1]).outputs[0]


def _weighted_pick(b, I, children, pid, uniform):
    """Instance index: uniform, or by the weights of the first children (Collection Info order).

    ``r`` uniform in [0, W) (W = sum of the weights of the existing children); the index is the
    number of cumulative weights at or below ``r``.
    """
    size = b.node("GeometryNodeAttributeDomainSize", component="INSTANCES")
    b.link(children, size.inputs[0])
    n = size.outputs["Instance Count"]
    cum = []
    total = 0.0
    for k in range(PICK_WEIGHTS):
        w = b.math("MULTIPLY", I[f"Weight {k + 1}"], b.math("GREATER_THAN", n, k + 0.5))
        total = w if k == 0 else b.math("ADD", total, w)
        cum.append(total)
    rnd = b.node("FunctionNodeRandomValue", data_type="FLOAT")
    by_id(rnd.inputs, "Min_001").default_value = 0.0
    b.link(total, by_id(rnd.inputs, "Max_001"))
    b.link(pid, rnd.inputs["ID"])
    b.link(b.math("ADD", I["Seed"], 3.0), rnd.inputs["Seed"])
    r = _value_out(rnd, "FLOAT")
    idx = None
    for c in cum[:-1]:
        step = b.math("GREATER_THAN", b.math("SUBTRACT", r, c), -1e-12)  # r >= c
        idx = step if idx is None else b.math("ADD", idx, step)
    return b.switch("INT", I["Use Weights"], uniform, idx)


def _value_out(random_node, data_type):
    """The Random Value output of ``data_type`` (identifiers differ between Blender versions)."""
    ident = {"FLOAT_VECTOR": "Value", "FLOAT": "Value_001", "INT": "Value_002", "BOOLEAN": "Value_003"}[data_type]
    for s in random_node.outputs:
        if s.identifier == ident:
            return s
    return random_node.outputs[0]


def _image_density(b, I, uv):
    """Mean of the density image's RGB at ``uv`` (Closest, clamped), or 1 without an image."""
    tex = b.node("GeometryNodeImageTexture", interpolation="Closest", extension="EXTEND")
    b.link(I["Density Image"], tex.inputs["Image"])
    b.link(uv, tex.inputs["Vector"])
    mean = b.vmath("DOT_PRODUCT", tex.outputs["Color"], (1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0), out=1)
    return b.switch("FLOAT", I["Use Density Image"], 1.0, mean)
