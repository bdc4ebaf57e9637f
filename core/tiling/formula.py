# SPDX-License-Identifier: GPL-3.0-or-later
"""The lattice math, written once over a small set of exact integer operations.

Every color distribution function, the tile index and the packing lookup are written here as
functions of an *ops backend*. :class:`NumpyOps` evaluates them on int64 arrays (the CPU reference,
the CLI, region queries); ``shader_nodes`` provides a backend with the same methods that emits Blender
Math nodes (shader and geometry trees alike). Tests hold the two bit-identical.

Exactness contract (what makes float32 node math reproduce the integer results):

* Every value is an integer. Every intermediate value stays below 2**24 in magnitude, so float32
  holds it exactly; products are only formed of operands already reduced modulo ``P``.
* ``mod(x, m)`` is the floored modulo ``x - m*floor(x/m)`` (Blender's *Floored Modulo*). For an
  integer ``|x| < 2**24`` and a correctly rounded division the quotient's floor is exact, because the
  true quotient is either an integer (then represented exactly) or at least ``1/m`` away from one.
* Lattice coordinates enter through ``mod(i, P)``; in float32 node math they must therefore satisfy
  ``|i|, |j| < 2**24`` (in practice ``Scale * UV`` far below that). numpy accepts any int64.
* Seeds are uint32 in numpy; node sockets carry them exactly up to ``2**24 - 1`` (see
  :func:`seed_digits`).

Primitive operations a backend provides (``a``, ``b`` backend values or Python ints):
``add(a, b)``, ``sub(a, b)``, ``mul(a, b)``, ``mod(a, m)``, ``floordiv(a, m)`` (``floor(a / m)``),
``greater(a, b)`` (1 if a > b else 0), ``const(v)``.
"""

from __future__ import annotations

import numpy as np

# The hash modulus: a prime with P % 3 == 2, so cubing permutes Z_P (gcd(3, P-1) == 1), and
# P*P < 2**22, so x*x of reduced operands is exact in float32 with a large margin.
P = 2039
SEED_LIMIT_NODES = 2 ** 24  # seeds node sockets carry exactly (exclusive)
SEED_MAX_NODES = SEED_LIMIT_NODES - 1  # the largest seed of live node math (shader Seed input, scatter)
SEED_MAX_CORE = 2 ** 32 - 1  # the largest seed of the numpy evaluation, the CLI and index maps


class NumpyOps:
    """Exact integer evaluation on numpy int64 arrays (any shape, broadcasting)."""

    @staticmethod
    def const(v):
        return np.int64(v)

    @staticmethod
    def add(a, b):
        return np.add(a, b, dtype=np.int64)

    @staticmethod
    def sub(a, b):
        return np.subtract(a, b, dtype=np.int64)

    @staticmethod
    def mul(a, b):
        return np.multiply(a, b, dtype=np.int64)

    @staticmethod
    def mod(a, m):
        return np.mod(a, m, dtype=np.int64)

    @staticmethod
    def floordiv(a, m):
        return np.floor_divide(a, m, dtype=np.int64)

    @staticmethod
    def greater(a, b):
        return np.greater(a, b).astype(np.int64)


NP = NumpyOps()


# ----------------------------------------------------------------------------- seeds

def seed_digits(ops, seed):
    """Split a seed into base-4096 digits (lo, hi): ``seed = lo + 4096*hi``.

    Division by a power of two is exact in float32, so node math recovers the same digits for every
    seed below 2**24; numpy takes the full uint32 range (``hi`` then reaches 2**20, still exact).
    """
    hi = ops.floordiv(seed, 4096)
    lo = ops.sub(seed, ops.mul(hi, 4096))
    return lo, hi


def seed_offset(ops, seed, k: int):
    """The k-th offset in Z_P derived from a seed (k = 0, 1, 2, ...).

    ``(lo*A_k + (hi mod P)*B_k + 977*k + 311) mod P`` with fixed multipliers below 2**12, so
    ``lo*A_k < 2**24``; every seed digit influences every offset.
    """
    lo, hi = seed_digits(ops, seed)
    a, b = _seed_multipliers(k)
    t = ops.add(ops.mul(lo, a), ops.mul(ops.mod(hi, P), b))
    return ops.mod(ops.add(t, 977 * k + 311), P)


def _seed_multipliers(k: int) -> tuple[int, int]:
    # any fixed numbers below 4096 coprime to P will do; these are generated, not tuned
    return 1021 + (k * 1543) % 3001, 613 + (k * 2711) % 3301


# ----------------------------------------------------------------------------- hashing

def cube_mod(ops, x):
    """x**3 mod P for x in [0, P): a permutation of Z_P (P % 3 == 2), every step below 2**24."""
    return ops.mod(ops.mul(ops.mod(ops.mul(x, x), P), x), P)


def lattice_hash(ops, i, j, offsets):
    """Uniform integer in [0, P) for lattice point (i, j).

    ``h = F(F(F(i + o0) + j + o1) + i + o2)`` with ``F(x) = x**3 mod P`` and seed offsets o0..o2:
    three rounds of a nonlinear permutation; adding ``i`` again in the last round breaks the
    row-shift structure of the classic ``P[P[i] + j]`` hash (measured: no offset within +-32 cells
    repeats tiles more often than chance). Period P in i and j.
    """
    o0, o1, o2 = offsets
    im = ops.mod(i, P)
    jm = ops.mod(j, P)
    a = cube_mod(ops, ops.mod(ops.add(im, o0), P))
    b = cube_mod(ops, ops.mod(ops.add(ops.add(a, jm), o1), P))
    return cube_mod(ops, ops.mod(ops.add(ops.add(b, im), o2), P))


def hash_offsets(ops, seed, stream: int = 0):
    """Three seed offsets for hash stream ``stream`` (independent streams for independent uses)."""
    return tuple(seed_offset(ops, seed, 3 * stream + k) for k in range(3))


def to_color(ops, h, colors: int):
    """Map a uniform value in [0, P) to a color in [0, C): floor(C*h/P) (C*h < 2**15)."""
    return ops.floordiv(ops.mul(h, colors), P)


# ----------------------------------------------------------------------------- color functions

#: The corner-color modes, each by its one name everywhere: core, CLI, node trees, add-on, saved files.
MODES = ("deterministic", "stochastic", "semi-stochastic")
#: Other spellings accepted on input (after lower-casing and ``_`` -> ``-``): the short CLI form ``semi``
#: and the Blender enum identifier ``SEMI_STOCHASTIC``.
MODE_ALIASES = {"semi": "semi-stochastic"}


def mode_name(mode) -> str | None:
    """The one name of a corner-color mode (``"SEMI_STOCHASTIC"``, ``"semi"`` -> ``"semi-stochastic"``),
    or None when ``mode`` names none. :func:`core.validate.tiling_mode` raises the user-facing error."""
    if not isinstance(mode, str):
        return None
    m = mode.strip().lower().replace("_", "-")
    m = MODE_ALIASES.get(m, m)
    return m if m in MODES else None
STREAM_STOCHASTIC, STREAM_DETERMINISTIC, STREAM_SEMI = 0, 1, 2


def stochastic_color(ops, i, j, colors: int, seed):
    """Stochastic color distribution: an i.i.d.-like uniform color per lattice point."""
    return to_color(ops, lattice_hash(ops, i, j, hash_offsets(ops, seed, STREAM_STOCHASTIC)), colors)


# Deterministic color distribution (ours; the thesis' exact Halton formula is not available, and the
# Halton/CRT reconstruction of its construction repeats tiles 4x more often than chance, see
# docs/tiling.md). Idea: the angular sector of a *high-pass filtered* random vector field. Two integer
# fields a, b per lattice point (from one hash), each filtered with an isotropic zero-sum 5x5 kernel:
# centre 48, the 8 neighbours (axis *and* diagonal) -4 each, the 16 points at distance 2 -1 each.
# The filtered values of the 8 neighbours are anti-correlated alike (-0.118 axis, -0.127 diagonal),
# and of all 16 points at distance 2 slightly (-0.011 to -0.025); the compensating positive
# correlation (the kernel sums to zero) sits at distance 3-4 and is small (+0.011 at most). So
# neighbours rarely share a sector (small same-color clusters), the diagonal is not preferred (no
# diagonal runs or checkerboard domains, which the earlier 4-neighbour kernel made with its +0.07
# diagonal correlation), and nothing is positively correlated at distance 1-2, where periodic
# arrangements would show. No period below P, no structure beyond 4 cells: tiles do not repeat at
# any offset more than chance allows. Measured in docs/tiling.md (bench/tiling.py).
#
DET_KERNEL = {(0, 0): 48, (0, 1): -4, (1, 1): -4, (0, 2): -1, (1, 2): -1, (2, 2): -1}
DET_RADIUS = max(c[1] for c in DET_KERNEL)

# lattice coordinates each evaluation takes: numpy (int64 products stay exact), and node math, where a
# cell's NE corner (i + 1) and its deterministic stencil (+ DET_RADIUS) stay below 2**21, the GPU-safe
# range of the node ops' modulo
COORD_LIMIT_CORE = 2 ** 40
COORD_LIMIT_NODES = 2 ** 21 - 2 - DET_RADIUS


def _offset_class(dx: int, dy: int) -> tuple[int, int]:
    return tuple(sorted((abs(dx), abs(dy))))


# the stencil: every offset with a non-zero weight, by class (axis, then diagonal, ...), then angle
DET_NEIGHBOURS = tuple(sorted(
    ((dx, dy) for dy in range(-DET_RADIUS, DET_RADIUS + 1) for dx in range(-DET_RADIUS, DET_RADIUS + 1)
     if (dx, dy) != (0, 0) and DET_KERNEL.get(_offset_class(dx, dy), 0) != 0),
    key=lambda d: (_offset_class(*d)[::-1], -d[0], -d[1])))
SPLIT = 45  # one hash in [0, P) -> two values in [-22, 22] (45*45 = 2025 <= P)
# Sector boundaries in "pseudo-angle" A = quadrant + u, u = y'/(x'+y') in the quadrant's own frame;
# boundary k of C sits in quadrant q_k at u = t_k/256, t_k chosen so all C colors are equally likely
# (computed from the exact distribution of the filtered field by tools/sector_thresholds.py; tests
# check the frequencies). C = 2, 4, 8 need no tuning: the field is exactly symmetric under the 8
# symmetries of the square, so quadrants and half-quadrants are equally likely by construction.
SECTOR_DEN = 256
SECTOR_BOUNDS = {
    2: [(2, 0)],
    3: [(1, 101), (2, 155)],
    4: [(1, 0), (2, 0), (3, 0)],
    5: [(0, 184), (1, 143), (2, 113), (3, 72)],
    6: [(0, 155), (1, 101), (2, 0), (2, 155), (3, 101)],
    7: [(0, 139), (1, 56), (1, 164), (2, 92), (2, 200), (3, 117)],
    8: [(0, 128), (1, 0), (1, 128), (2, 0), (2, 128), (3, 0), (3, 128)],
}


def _field_pair(ops, i, j, offsets):
    """Two independent values in [-22, 22] at lattice point (i, j), from one hash.

    h in [0, 2025) is split into base-45 digits; the 14 values h >= 2025 map to (0, 0). The joint
    distribution is therefore exactly symmetric under sign flips and swapping the two values.
    """
    h = lattice_hash(ops, i, j, offsets)
    b = ops.floordiv(h, SPLIT)
    a = ops.sub(h, ops.mul(b, SPLIT))
    rest = ops.greater(h, SPLIT * SPLIT - 1)
    half = SPLIT // 2
    a = ops.sub(ops.sub(a, ops.mul(rest, a)), ops.sub(half, ops.mul(rest, half)))
    b = ops.sub(ops.sub(b, ops.mul(rest, b)), ops.sub(half, ops.mul(rest, half)))
    return a, b


def _filtered(ops, centre, neighbours, tie):
    """2*(kernel * field) + tie, tie = +-1: odd, so never zero.

    ``neighbours`` are the field values at ``DET_NEIGHBOURS``; values of one weight class are summed
    first, then weighted (one product per class). |value| <= 2*22*sum|weights| + 1.
    """
    total = ops.mul(centre, DET_KERNEL[(0, 0)])
    sums: dict = {}
    for d, v in zip(DET_NEIGHBOURS, neighbours):
        k = _offset_class(*d)
        sums[k] = v if k not in sums else ops.add(sums[k], v)
    for k, v in sums.items():
        w = DET_KERNEL[k]
        total = ops.sub(total, v) if w == -1 else ops.add(total, ops.mul(v, w))
    return ops.add(ops.mul(total, 2), tie)


def sector_color(ops, x, y, colors: int):
    """Color = angular sector of the odd integer vector (x, y), with exact integer tests."""
    sx = ops.greater(x, 0)
    sy = ops.greater(y, 0)
    xor = ops.sub(ops.add(sx, sy), ops.mul(ops.mul(sx, sy), 2))  # 1 in quadrants 1 and 3
    q = ops.add(ops.mul(ops.sub(1, sy), 2), xor)  # quadrant 0..3, counter-clockwise from +x
    ax = ops.mul(x, ops.sub(ops.mul(sx, 2), 1))  # |x|
    ay = ops.mul(y, ops.sub(ops.mul(sy, 2), 1))  # |y|
    # rotate into the quadrant's own frame: (x', y') = (|x|, |y|) in quadrants 0, 2, swapped in 1, 3
    d = ops.mul(xor, ops.sub(ax, ay))
    xp = ops.sub(ax, d)
    yp = ops.add(ay, d)
    total = ops.add(xp, yp)
    color = 0
    for qk, tk in SECTOR_BOUNDS[colors]:
        q2 = ops.mul(q, 2)
        past = ops.greater(q2, 2 * qk + 1)  # quadrant after the boundary's
        if tk == 0:
            color = ops.add(color, ops.greater(q2, 2 * qk - 1))
            continue
        same = ops.sub(ops.greater(q2, 2 * qk - 1), past)
        # u >= tk/DEN  <=>  DEN*y' - tk*(x'+y') >= 0  <=> (...)*2 + 1 > 0; |.| < 2**24
        ge = ops.greater(ops.add(ops.mul(ops.sub(ops.mul(yp, SECTOR_DEN), ops.mul(total, tk)), 2), 1), 0)
        color = ops.add(color, ops.add(past, ops.mul(same, ge)))
    return color


def deterministic_field(ops, i, j, offsets):
    """The random vector field (a, b) the deterministic colors filter; offsets from the seed."""
    return _field_pair(ops, i, j, offsets)


def deterministic_from_field(ops, i, j, colors: int, centre, neighbours):
    """Deterministic color at (i, j) from the field at (i, j) and at its neighbours.

    ``neighbours`` are the field values at ``DET_NEIGHBOURS`` offsets, in that order. Split out so
    a grid evaluation can hash every lattice point once and reuse it for its neighbours.
    """
    # ties (filtered value 0) break up or down by the parity of (i mod P) + (j mod P): symmetric
    # overall, and it keeps the whole function periodic with period P (an index map of one period
    # holds the entire tiling, see shader_nodes.lattice_nodes.index_map)
    tie = ops.sub(ops.mul(ops.mod(ops.add(ops.mod(i, P), ops.mod(j, P)), 2), 2), 1)
    x = _filtered(ops, centre[0], [v[0] for v in neighbours], tie)
    y = _filtered(ops, centre[1], [v[1] for v in neighbours], tie)
    return sector_color(ops, x, y, colors)


def deterministic_color(ops, i, j, colors: int, seed):
    """Our deterministic color distribution: sector of an isotropically high-pass filtered random vector field."""
    offsets = hash_offsets(ops, seed, STREAM_DETERMINISTIC)

    def field(di, dj):
        return deterministic_field(ops, ops.add(i, di), ops.add(j, dj), offsets)

    return deterministic_from_field(ops, i, j, colors, field(0, 0), [field(dx, dy) for dx, dy in DET_NEIGHBOURS])


# Semi-stochastic: per-color integer weights W_c in 0..255 at the lattice point (from a user color
# probability function, quantised as round(255*p)); the color is drawn by inverse-CDF sampling of a
# per-point hash h in [0, P): color = #{c < C-1 : h*T >= cum_c*P}, T = sum of weights. All products
# stay below 2**24 (h*T < 2039*255*8). Where all weights are zero the color is uniform.

def semi_color(ops, i, j, colors: int, seed, weights):
    """Semi-stochastic color from integer weights ``weights[c]`` (backend values, 0..255)."""
    h = lattice_hash(ops, i, j, hash_offsets(ops, seed, STREAM_SEMI))
    total = weights[0]
    for w in weights[1:]:
        total = ops.add(total, w)
    # zero total -> fall back to equal weights (every W_c := 1)
    empty = ops.sub(1, ops.greater(total, 0))
    ws = [ops.add(w, empty) for w in weights]
    total = ops.add(total, ops.mul(empty, colors))
    ht = ops.mul(h, total)
    color = 0
    cum = 0
    for w in ws[:-1]:
        cum = ops.add(cum, w)
        color = ops.add(color, ops.greater(ops.add(ops.mul(ops.sub(ht, ops.mul(cum, P)), 2), 1), 0))
    return color


def corner_color(ops, i, j, colors: int, mode: str, seed, weights=None):
    """The color distribution function of ``mode`` (any spelling :func:`mode_name` accepts) at lattice
    point(s) (i, j)."""
    name = mode_name(mode)
    if name is None:
        raise ValueError(f"unknown mode {mode!r}")
    mode = name
    if mode == "stochastic":
        return stochastic_color(ops, i, j, colors, seed)
    if mode == "deterministic":
        return deterministic_color(ops, i, j, colors, seed)
    if weights is None:
        raise ValueError("semi-stochastic colors need weights")
    return semi_color(ops, i, j, colors, seed, weights)


# ----------------------------------------------------------------------------- tiles

def tile_index(ops, nw, sw, se, ne, colors: int):
    """``NW + C*SW + C^2*SE + C^3*NE`` (docs/architecture.md)."""
    c = colors
    return ops.add(ops.add(nw, ops.mul(sw, c)), ops.add(ops.mul(se, c * c), ops.mul(ne, c * c * c)))


def cell_tile_index(ops, i, j, colors: int, color_fn):
    """Tile index of cell (i, j): ``color_fn(i, j)`` gives the corner color at a lattice point."""
    i1 = ops.add(i, 1)
    j1 = ops.add(j, 1)
    return tile_index(ops, color_fn(i, j1), color_fn(i, j), color_fn(i1, j), color_fn(i1, j1), colors)
