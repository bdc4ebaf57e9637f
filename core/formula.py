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
SEED_LIMIT_NODES = 2 ** 24  # seeds node sockets carry exactly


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

    ``(lo*A_k + (hi mod P)*B_k + k*K) mod P`` with per-k odd multipliers; lo*A_k < 2**24.
    """
    lo, hi = seed_digits(ops, seed)
    a, b = _SEED_MUL[k]
    t = ops.add(ops.mul(lo, a), ops.mul(ops.mod(hi, P), b))
    return ops.mod(ops.add(t, 977 * k + 311), P)


_SEED_MUL = [(1021, 1531), (2029, 613), (739, 1777), (1301, 419), (1913, 857), (433, 1201)]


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
    return tuple(seed_offset(ops, seed, (3 * stream + k) % len(_SEED_MUL)) for k in range(3)) if stream < 2 \
        else tuple(ops.mod(ops.add(seed_offset(ops, seed, k), 101 * stream + 13 * k), P) for k in range(3))


def to_color(ops, h, colors: int):
    """Map a uniform value in [0, P) to a color in [0, C): floor(C*h/P) (C*h < 2**15)."""
    return ops.floordiv(ops.mul(h, colors), P)


# ----------------------------------------------------------------------------- color functions

def stochastic_color(ops, i, j, colors: int, seed):
    """Stochastic color distribution: an i.i.d.-like uniform color per lattice point."""
    return to_color(ops, lattice_hash(ops, i, j, hash_offsets(ops, seed, 0)), colors)


# ----------------------------------------------------------------------------- tiles

def tile_index(ops, nw, sw, se, ne, colors: int):
    """``NW + C*SW + C^2*SE + C^3*NE`` (DESIGN.md convention)."""
    c = colors
    return ops.add(ops.add(nw, ops.mul(sw, c)), ops.add(ops.mul(se, c * c), ops.mul(ne, c * c * c)))


def cell_tile(ops, color_fn, i, j):
    """Tile index of cell (i, j) for a corner color function ``color_fn(i, j)``."""
    i1 = ops.add(i, 1)
    j1 = ops.add(j, 1)
    sw = color_fn(i, j)
    se = color_fn(i1, j)
    nw = color_fn(i, j1)
    ne = color_fn(i1, j1)
    return sw, se, nw, ne
