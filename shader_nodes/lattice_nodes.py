# SPDX-License-Identifier: GPL-3.0-or-later
"""Lattice math as nodes: corner colors and tile index of a cell, built from ``core.tiling.formula``.

Nothing here re-states the math: the color functions of :mod:`core.tiling.formula` are called with a
:class:`NodeOps` backend and so *build* the nodes. Works in shader trees and geometry-node trees
(only ``ShaderNodeMath`` is used, and Group nodes of shared groups made of it: the deterministic
mode, :func:`deterministic_color_nodes`), which is how the scatter reuses it.
"""

from __future__ import annotations

from ..core import validate

from ..core.tiling import formula
from ..core.errors import CornerTilesError
from ..core.tiling.tiles import check_colors
from .builders import NodeBuilder
from .ops import NodeOps, NodeValue
from .schema import SCALE_KEY

COORD_LIMIT_NODES = formula.COORD_LIMIT_NODES  # |i|, |j| node math evaluates exactly (core.tiling.formula)
SEED_MAX_NODES = formula.SEED_MAX_NODES

MODES = formula.MODES


def normalize_mode(mode: str) -> str:
    """The one name of a color mode (:func:`core.validate.tiling_mode`)."""
    return validate.tiling_mode(mode, "the color mode")


def color_function(mode: str, colors: int, seed=0, weights_fn=None):
    """``fn(ops) -> color_fn(i, j)``: the corner color function of ``core.tiling.formula`` for a backend.

    ``weights_fn(ops, i, j)`` gives the semi-stochastic integer weights (0..255 per color) at a
    lattice point; the other modes take none.
    """
    c = check_colors(colors)
    mode = normalize_mode(mode)
    if mode == "semi-stochastic" and weights_fn is None:
        raise CornerTilesError("the semi-stochastic mode needs a color probability map (weights)")

    def bind(ops):
        def color_fn(i, j):
            w = weights_fn(ops, i, j) if mode == "semi-stochastic" else None
            return formula.corner_color(ops, i, j, c, mode, seed, weights=w)
        return color_fn
    return bind


def cell_tile_index(ops, i, j, colors: int, mode: str, seed, weights_fn=None):
    """Tile index of cell (i, j) on any backend: ``core.tiling.formula.cell_tile_index``."""
    bind = color_function(mode, colors, seed, weights_fn)
    return formula.cell_tile_index(ops, i, j, colors, bind(ops))


def _seed_value(ops: NodeOps, seed_socket, depth: int = 0):
    if seed_socket is None:
        return 0
    if isinstance(seed_socket, (int, float)):
        s = int(seed_socket)
        if not 0 <= s <= SEED_MAX_NODES:
            raise CornerTilesError(f"seed {seed_socket} is out of range: node math takes seeds 0..{SEED_MAX_NODES}")
        return s
    return ops.input(seed_socket, 0, SEED_MAX_NODES, depth)


def build_tile_index_nodes(tree, i_socket, j_socket, colors: int, mode: str = "stochastic",
                           seed_socket=None, location=(0.0, 0.0), parent=None,
                           coord_limit: int = COORD_LIMIT_NODES, ops: NodeOps | None = None, weights_fn=None):
    """Add nodes computing the tile index of lattice cell (i, j) to ``tree``; return (socket, ops).

    ``i_socket``/``j_socket`` must carry whole numbers (e.g. the output of a Floor node) with
    ``|i|, |j| <= coord_limit``; ``seed_socket`` is a socket carrying a whole seed in 0..2**24-1 or
    a Python int (then the seed math is folded into constants at build time). Works in
    ShaderNodeTree and GeometryNodeTree. The returned socket's value equals
    ``cell_tile_index(core.tiling.formula.NP, i, j, colors, mode, seed)`` exactly.
    """
    ops = ops or NodeOps(tree, location=location, parent=parent, label="")
    i = ops.input(i_socket, -coord_limit, coord_limit)
    j = ops.input(j_socket, -coord_limit, coord_limit)
    seed = _seed_value(ops, seed_socket)
    if normalize_mode(mode) == "deterministic":
        color_fn = deterministic_color_nodes(ops, check_colors(colors), seed)
        t = formula.cell_tile_index(ops, i, j, check_colors(colors), color_fn)
    else:
        t = cell_tile_index(ops, i, j, colors, mode, seed, weights_fn)
    sock = ops.socket(t)
    ops.finish()
    return sock, ops


FIELD_GROUP = "CT Lattice Field"
COLOR_GROUP = "CT Deterministic Color C{}"


def _field(ops, i, j, o0, o1, o2):
    return formula.deterministic_field(ops, i, j, (o0, o1, o2))


def _color_from_field(colors, ops, i, j, *f):
    fields = [(f[2 * k], f[2 * k + 1]) for k in range(len(f) // 2)]
    return [formula.deterministic_from_field(ops, i, j, colors, fields[0], fields[1:])]


def deterministic_color_nodes(ops: NodeOps, colors: int, seed):
    """``color_fn(i, j)``: ``formula.deterministic_color`` as two shared node groups.

    Composed as ``core.tiling.lattice``'s grid evaluation composes it: the seed offsets once, the field of
    each lattice point once (Group node ``CT Lattice Field``: the 36 points of the 4 corners' 5x5
    stencils ``formula.DET_NEIGHBOURS``, shared by CSE), the color of each corner from its field stencil
    (``CT Deterministic Color C<C>``). Both read the lattice point only through ``i mod P`` and
    ``j mod P`` (the period of the tiling, see :func:`index_map`), so the groups take ``i mod P``
    and ``j mod P``, reduced once here for the 4 columns and 4 rows instead of once per group
    (inside, ``mod`` of a reduced value builds no node). Same formula functions, same values; the
    tree that builds the cell holds ~120 nodes (65 Math, 40 Group) instead of ~1,400 Math nodes,
    and the two groups are built once per file.
    """
    from functools import partial

    p = formula.P
    offsets = formula.hash_offsets(ops, seed, formula.STREAM_DETERMINISTIC)

    def field(i, j):
        inputs = [("i mod P", ops.mod(i, p), 0, p - 1), ("j mod P", ops.mod(j, p), 0, p - 1)]
        inputs += [(f"offset {k}", o, 0, p - 1) for k, o in enumerate(offsets)]
        return ops.group(FIELD_GROUP, _field, inputs, ["a", "b"])

    def color_fn(i, j):
        stencil = [((0, 0), field(i, j))]
        stencil += [((dx, dy), field(ops.add(i, dx), ops.add(j, dy))) for dx, dy in formula.DET_NEIGHBOURS]
        inputs = [("i mod P", ops.mod(i, p), 0, p - 1), ("j mod P", ops.mod(j, p), 0, p - 1)]
        for (dx, dy), ab in stencil:
            for part, v in zip("ab", ab):
                inputs.append((f"{part} at {dx:+d} {dy:+d}", v, *ops.value_range(v)))
        return ops.group(COLOR_GROUP.format(colors), partial(_color_from_field, colors), inputs, ["color"])[0]

    return color_fn


def value_socket(ops: NodeOps, v):
    """Socket of a backend value (Python numbers become constant nodes)."""
    return v.socket if isinstance(v, NodeValue) else ops.socket(v)


# ----------------------------------------------------------------------------- the index map

MAP_PNG_LEVEL = 1  # zlib level of the packed index map: 0.05 s instead of 0.35 s, ~10 % larger


def index_map(colors: int, mode: str, seed: int):
    """Tile indices of one full period of the tiling: (P, P) array, row = j mod P, column = i mod P.

    The hash of ``core.tiling.formula`` reads the lattice only through ``i mod P`` and ``j mod P``
    (P = 2039); when a color function keeps that period (checked by :func:`is_periodic`, else
    :class:`CornerTilesError`) this map holds the whole infinite tiling. Computed by
    ``core.tiling.lattice.tile_grid`` (numpy, the same formula; it works in cache-sized bands).
    """
    from ..core.tiling import lattice

    mode = normalize_mode(mode)
    if mode == "semi-stochastic":
        raise CornerTilesError("the index map cannot hold semi-stochastic tilings (their colors are not periodic)")
    p = formula.P
    c = check_colors(colors)
    seed = lattice.check_seed(seed)
    if not is_periodic(c, mode, seed):
        raise CornerTilesError(f"the {mode} tiling of core.tiling.formula is not periodic with period {p}, so an "
                               "index map cannot hold it; use index_source='nodes'")
    return lattice.tile_grid(0, 0, p, p, c, mode, seed)


def is_periodic(colors: int, mode: str, seed: int, samples: int = 4096) -> bool:
    """Check on random lattice points that the tiling repeats with period P in i and in j."""
    import numpy as np

    from ..core.tiling import lattice

    rng = np.random.default_rng(12345)
    i, j = rng.integers(-COORD_LIMIT_NODES, COORD_LIMIT_NODES - formula.P, (2, samples))
    base = lattice.cell_tiles(i, j, colors, mode, seed)
    return bool(np.array_equal(base, lattice.cell_tiles(i + formula.P, j, colors, mode, seed))
                and np.array_equal(base, lattice.cell_tiles(i, j + formula.P, colors, mode, seed)))


def make_index_map_image(bpy, name: str, colors: int, mode: str, seed: int):
    """A packed P x P image (8-bit gray for C <= 4, else 16-bit) holding the tile index map."""
    import os
    import tempfile

    import numpy as np

    from ..core.texture.imageio import png_bytes

    t = index_map(colors, mode, seed)
    top = 255 if colors ** 4 <= 256 else 65535
    arr = t[::-1, :, None].astype(np.uint8 if top == 255 else np.uint16)  # PNG rows: top (north) first
    fd, path = tempfile.mkstemp(suffix=".png", prefix="ct-index-")
    os.close(fd)
    try:
        with open(path, "wb") as fh:
            fh.write(png_bytes(arr, MAP_PNG_LEVEL))
        img = bpy.data.images.load(path, check_existing=False)
        img.name = name
        img.colorspace_settings.name = "Non-Color"
        img.alpha_mode = "CHANNEL_PACKED"
        img.pack()
        img.filepath = ""  # nothing on disk: the packed copy is the image
    finally:
        os.unlink(path)
    img[SCALE_KEY] = top
    return img


def _closest_lookup(b: NodeBuilder, image, si, sj, u_map, v_map, extension, location, label, parent):
    """Image Texture (Closest) read at (u, v) = (si*a + b, sj*c + d); returns (texture, separate).

    ``u_map = (a, b)``, ``v_map = (c, d)``: the affine maps from lattice coordinates to image UV.
    """
    x, y = location
    u = b.math("MULTIPLY_ADD", si, u_map[0], u_map[1], (x, y), f"{label} u", parent)
    v = b.math("MULTIPLY_ADD", sj, v_map[0], v_map[1], (x, y - 40), f"{label} v", parent)
    uv = b.node("ShaderNodeCombineXYZ", u, v, location=(x + 160, y), label=f"{label} coord", parent=parent,
                hide=True)
    tex = b.node("ShaderNodeTexImage", location=(x + 320, y), label=label, parent=parent,
                 interpolation="Closest", extension=extension, image=image)
    b.link(uv.outputs[0], tex.inputs["Vector"])
    sep = b.node("ShaderNodeSeparateColor", tex.outputs["Color"], location=(x + 600, y), parent=parent, hide=True)
    return tex, sep


def build_tile_index_map_nodes(b: NodeBuilder, i_socket, j_socket, image, location=(0.0, 0.0), parent=None):
    """Tile index of cell (i, j) read from an index map image (one Closest lookup); returns socket."""
    x, y = location
    ops = NodeOps(b.tree, location=(x, y), parent=parent)
    p = formula.P
    im = ops.mod(ops.input(i_socket, -COORD_LIMIT_NODES, COORD_LIMIT_NODES), p)
    jm = ops.mod(ops.input(j_socket, -COORD_LIMIT_NODES, COORD_LIMIT_NODES), p)
    ops.finish()
    tex, sep = _closest_lookup(b, image, ops.socket(im), ops.socket(jm), (1.0 / p, 0.5 / p),
                               (1.0 / p, 0.5 / p), "REPEAT", (x + 200, y), "tile index map", parent)
    scale = float(image.get(SCALE_KEY, 255))
    t = b.math("MULTIPLY", sep.outputs[0], scale, 0.0, (x + 960, y), "index", parent)
    return b.math("ROUND", t, 0.0, 0.0, (x + 1120, y), "tile index", parent)


# ----------------------------------------------------------------------------- semi-stochastic weights

def check_probability_map(probability, colors: int):
    """Validate a ``core.tiling.lattice.ProbabilityMap`` for node use; returns (weights (C,H,W), extent)."""
    from ..core.tiling import lattice

    if not isinstance(probability, lattice.ProbabilityMap):
        raise CornerTilesError("the semi-stochastic shader needs a core.tiling.lattice.ProbabilityMap "
                               "(images + extent)")
    w = probability.weights
    c, h, width = w.shape
    if c != colors:
        raise CornerTilesError(f"the probability map has {c} colors, the tile set has {colors}")
    if c > 4:
        raise CornerTilesError("the shader carries at most 4 color weights (one RGBA image)")
    i0, j0, i1, j1 = probability.extent
    for lo, hi, n, axis in ((i0, i1, width, "width"), (j0, j1, h, "height")):
        span = hi - lo
        if lo != int(lo) or hi != int(hi) or span % n:
            raise CornerTilesError(
                f"the probability map extent {probability.extent} must be whole lattice points and its "
                f"{axis} span a multiple of the image {axis} ({n} px), so every pixel covers whole cells")
    return w, (int(i0), int(j0), int(i1), int(j1))


def make_weights_image(bpy, name: str, weights):
    """A packed RGBA byte image: channel c = weight of color c / 255 (row 0 of ``weights`` = north)."""
    import numpy as np

    c, h, w = weights.shape
    px = np.zeros((h, w, 4), np.float32)
    px[..., 3] = 1.0
    for k in range(c):
        px[..., k] = weights[k][::-1] / 255.0  # Blender pixel rows start at the bottom (south)
    img = bpy.data.images.new(name, width=w, height=h, alpha=True, float_buffer=False)
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"
    img.pixels.foreach_set(px.ravel())
    img.update()
    img.pack()
    return img


def weights_from_image(b: NodeBuilder, image, extent, colors: int, location=(0.0, 0.0), parent=None):
    """``weights_fn(ops, i, j)`` reading integer color weights of lattice point (i, j) from ``image``.

    Lattice point (i, j) reads the pixel containing ((i - i0)/(i1 - i0), (j - j0)/(j1 - j0)),
    clamped (``core.tiling.lattice.ProbabilityMap``). Every pixel covers whole lattice points, so sampling
    at i + 0.5 picks the same pixel with half a lattice step of margin: exact with Closest lookups.
    """
    i0, j0, i1, j1 = extent
    cache = {}
    x0, y0 = location

    def fn(ops, i, j):
        key = (getattr(i, "key", ("c", i)), getattr(j, "key", ("c", j)))
        if key in cache:
            return cache[key]
        y = y0 - 300 * len(cache)
        tex, sep = _closest_lookup(b, image, ops.socket(i), ops.socket(j),
                                   (1.0 / (i1 - i0), (0.5 - i0) / (i1 - i0)),
                                   (1.0 / (j1 - j0), (0.5 - j0) / (j1 - j0)), "EXTEND", (x0, y),
                                   "color weights", parent)
        chans = list(sep.outputs[:3]) + [tex.outputs["Alpha"]]
        out = []
        for k in range(colors):
            w = b.math("MULTIPLY", chans[k], 255.0, 0.0, (x0 + 760, y - 40 * k), f"w{k}", parent)
            w = b.math("ROUND", w, 0.0, 0.0, (x0 + 920, y - 40 * k), f"w{k}", parent)
            out.append(ops.input(w, 0, 255, depth=0))
        cache[key] = out
        return out
    return fn
