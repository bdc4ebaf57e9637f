# SPDX-License-Identifier: GPL-3.0-or-later
"""One instance model: the rotation, scale and orientation of a scattered point, from its id alone.

Every implementation (numpy here, the CLI, the geometry-nodes scatter, exporters) computes the same
numbers from the same inputs: the point's stable id (:func:`core.points.region.point_ids`), the
layer's seed, the layer's scale range and, for the full orientation, a surface normal and an
alignment factor. docs/architecture.md ("Instance model") is the contract; this module is its
reference implementation.

The id and its fields
---------------------
``id = (a << 39) | (b << 16) | k`` with ``a = i + 2**22``, ``b = j + 2**22`` (cell (i, j),
``|i|, |j| < 2**22``) and ``k`` the point's index in its tile (``< 2**16``). The 62-bit id does not
fit node attributes (int32 integers, float32 math), its three *fields* do: ``a, b < 2**23`` and
``k < 2**16`` are exact as int32 attributes *and* in float32 Math nodes on every Blender version.
:func:`id_fields` / :func:`ids_from_fields` convert; a node tree stores the fields (or the cell and
the duplicate index it already has) and an exporter rebuilds the int64 id from them.

The hash (exact in float32 node math)
-------------------------------------
:func:`instance_hash` is written once over the primitives of :mod:`core.tiling.formula`'s ops backends
(``add, sub, mul, mod, floordiv``): ``core.tiling.formula.NP`` evaluates it on int64 arrays and
``shader_nodes.ops.NodeOps`` emits the same operations as Math nodes (4.2 and later alike; no Hash
Value, Integer Math or Random Value node is involved). Every value is an integer below 2**22 except
the inputs themselves (``a, b < 2**23``; a node seed ``< 2**24``), and every division is by a power
of two or by ``P`` of a value below 2**13 or 2**22, so float32 node math gives the very integers
numpy gives.

* Digits: ``a`` and ``b`` each split into base-1024 digits (``a0, a1, a2 < 8``), ``k`` into
  ``k0, k1 < 64``; the seed (uint32) into four (``s3 < 4``; a node seed below 2**24 has ``s3 = 0``).
  The small digits are merged into one: ``a2 + 8 b2 < 64``. All digits are below ``P = 2039``
  (``core.tiling.formula.P``), so the digits are an injective image of (id, seed).
* State: two lanes ``(x, y)`` in ``Z_P``. One *round* absorbing a digit ``d`` with round constants
  ``(c, e)`` is ``x <- F(x + y + d + c)``, ``y <- F(y + x + e)`` (mod P) with the permutation
  ``F(t) = t**3 mod P`` (``P % 3 == 2``). For a fixed digit a round is a bijection of the state.
* Order: the seed's 4 digits (from fixed start constants), then the id's 7 digits
  ``a0, a1, b0, b1, k0, k1, a2 + 8 b2`` (the seed part is a single value in a node tree, computed
  once), then per *stream* two finishing rounds with the stream's constants (no digit). Streams:
  :data:`STREAM_ROTATION` 0, :data:`STREAM_SCALE` 1, :data:`STREAM_PICK` 2, :data:`STREAM_WEIGHT` 3.
* Result: ``h = x * P + y``, an integer in ``[0, P**2)`` (``P**2 = 4157521``, about 22 bits).
  The streams of one id are bijective mixes of one 22-bit state: each is uniform, and they are
  independent as far as statistics on fewer than about a million instances can tell.
* Cost in nodes: 64 Math nodes for the seed (a single value, evaluated once per tree), 122 per
  point for the id, 29 per stream (0.15-0.3 s per million points for two streams, Blender 5.0).
* Blender versions: only Math node operations that 4.2 already has (Add, Subtract, Multiply,
  Floor, Wrap, Floored Modulo, Multiply Add), so 4.2, 4.3+ and 5.x build the same tree and give the
  same integers (the scatter's earlier Hash Value / Random Value ids differed between 4.2 and 4.3+).
  ``NodeOps`` notes that ``mod 1024`` of a seed of 2**23 or more uses Floored Modulo: with a
  power-of-two modulus that is exact anyway.

Rotation and scale
------------------
``u = h / P**2`` in [0, 1). ``rotation = 2 pi u`` (about the up axis +Z, radians in [0, 2 pi)),
``scale = lo + (hi - lo) u`` in the layer's range ``(lo, hi)``. numpy evaluates them in float64; node
math evaluates ``DIVIDE(h, P**2)``, ``MULTIPLY(u, 2 pi)`` and ``ADD(MULTIPLY(u, hi - lo), lo)`` in
float32, mirrored exactly by :func:`rotation_float32` / :func:`scale_float32`. The two differ by less
than 6e-7 (rotation, checked for every ``h``) and, for scales up to 10, by less than 1e-6
(about 1.5 float32 ulp of ``hi`` in general). Object picks are integer-exact: :func:`picks`
(uniform, :func:`pick_from_lanes`); :func:`weighted_picks` compares a float with the cumulative
weights (exact except within float32 rounding of a boundary).

Orientation (quaternions ``(w, x, y, z)``, Blender's order; up axis +Z; right-handed)
-------------------------------------------------------------------------------------
:func:`orientation` composes, as the geometry-nodes scatter does:

* ``align``: the shortest-arc rotation taking +Z towards the unit normal ``n``, its angle scaled by
  the alignment factor ``f`` in [0, 1] (Blender's *Align Rotation to Vector*, axis Z, pivot Auto:
  axis ``normalize(Z x n)``, angle ``f * angle(Z, n)``; for ``n = -Z`` the axis is +Y, for a zero
  or non-finite normal the alignment is the identity; normals need not be unit length).
  ``f = 0``: no tilt; ``f = 1``: local +Z goes to ``n``.
* ``spin``: the rotation by ``rotation`` about +Z.
* ``spin="normal"`` (default; the scatter's rotation mode NORMAL, *Rotate Rotation* in local space):
  ``q = align * spin``, the instance turns about its own, aligned, up axis (the blended normal);
  ``spin="up"`` (mode Z, global space): ``q = spin * align``, a turn about world +Z after the tilt;
  ``spin="none"``: ``q = align``.

Quaternions are returned with ``w >= 0`` (``q`` and ``-q`` are the same rotation).
:func:`quaternion_to_matrix`, :func:`matrix_to_quaternion`, :func:`quaternion_to_euler` (Blender's
default ``XYZ`` Euler order, ``R = Rz Ry Rx``) and :func:`transform_matrices` serve exporters.
"""

from __future__ import annotations

import math

import numpy as np

from .tiling import formula
from .errors import CornerTilesError

P = formula.P  # the hash modulus (prime, P % 3 == 2: cubing permutes Z_P)
HASH_RANGE = P * P  # instance_hash gives integers in [0, HASH_RANGE)
CELL_OFFSET = 2 ** 22  # a = i + CELL_OFFSET, b = j + CELL_OFFSET (core.points.region.point_ids)
FIELD_BITS = (23, 23, 16)  # bits of the fields a, b, k of an id
DIGIT = 1024  # base of the digits the hash absorbs (a power of two: exact in float32 nodes)

STREAM_ROTATION, STREAM_SCALE, STREAM_PICK, STREAM_WEIGHT = 0, 1, 2, 3
STREAMS = 4

SPINS = ("normal", "up", "none")


def _constant(r: int) -> int:
    """Round constant ``r`` in [0, P): fixed numbers, generated (any will do), not tuned."""
    return (977 * r * r + 1543 * r + 311) % P


_START = (_constant(0), _constant(1))
_SEED_ROUNDS = tuple((_constant(2 + 2 * r), _constant(3 + 2 * r)) for r in range(4))
_ID_ROUNDS = tuple((_constant(10 + 2 * r), _constant(11 + 2 * r)) for r in range(7))
_STREAM_ROUNDS = tuple(tuple((_constant(24 + 4 * s + 2 * r), _constant(25 + 4 * s + 2 * r)) for r in range(2))
                       for s in range(STREAMS))


# ----------------------------------------------------------------------------- ids

def id_fields(ids):
    """The fields ``(a, b, k)`` of int64 ids (module docstring), as int64 arrays."""
    z = np.asarray(ids, np.int64)
    if z.size and (z.min() < 0 or z.max() >= 2 ** 62):
        raise CornerTilesError("an instance id must lie in [0, 2**62) (core.points.region.point_ids)")
    return z >> 39, (z >> 16) & (2 ** 23 - 1), z & (2 ** 16 - 1)


def ids_from_fields(a, b, k) -> np.ndarray:
    """int64 ids from their fields (what an exporter does with the attributes a node tree stored)."""
    a, b, k = (np.asarray(v, np.int64) for v in (a, b, k))
    for v, bits, name in zip((a, b, k), FIELD_BITS, "abk"):
        if v.size and (v.min() < 0 or v.max() >= 2 ** bits):
            raise CornerTilesError(f"the id field {name} must lie in [0, 2**{bits})")
    return (a << 39) | (b << 16) | k


def cell_fields(ops, i, j):
    """Fields ``(a, b)`` of cell (i, j) in any ops backend (a node tree has i, j as floats)."""
    return ops.add(i, CELL_OFFSET), ops.add(j, CELL_OFFSET)


# ----------------------------------------------------------------------------- the hash

def _cube(ops, t):
    return formula.cube_mod(ops, t)


def _round(ops, x, y, d, c, e):
    """One round: ``x <- F(x + y + d + c)``, ``y <- F(y + x + e)`` (all sums below 2**13)."""
    t = ops.add(ops.add(x, y), c) if d is None else ops.add(ops.add(ops.add(x, y), d), c)
    x = _cube(ops, ops.mod(t, P))
    y = _cube(ops, ops.mod(ops.add(ops.add(y, x), e), P))
    return x, y


def _digits(ops, v, n: int):
    """``n`` base-1024 digits of ``v >= 0``, lowest first; the last holds what is left."""
    out = []
    for _ in range(n - 1):
        out.append(ops.mod(v, DIGIT))
        v = ops.floordiv(v, DIGIT)
    out.append(v)
    return out


def seed_state(ops, seed):
    """The hash state after the seed (a single value per layer; uint32 in numpy, < 2**24 in nodes)."""
    x, y = _START
    for d, (c, e) in zip(_digits(ops, seed, 4), _SEED_ROUNDS):
        x, y = _round(ops, x, y, d, c, e)
    return x, y


def id_state(ops, state, a, b, k):
    """Absorb the id fields ``a, b < 2**23`` and ``k < 2**16`` into ``state`` (seven rounds)."""
    a0, a1, a2 = _digits(ops, a, 3)
    b0, b1, b2 = _digits(ops, b, 3)
    k0, k1 = _digits(ops, k, 2)
    x, y = state
    for d, (c, e) in zip((a0, a1, b0, b1, k0, k1, ops.add(a2, ops.mul(b2, 8))), _ID_ROUNDS):
        x, y = _round(ops, x, y, d, c, e)
    return x, y


def stream_lanes(ops, state, stream: int):
    """The two lanes ``(x, y)`` in ``[0, P)`` of ``stream`` from an absorbed state (two finishing rounds)."""
    if not (isinstance(stream, int) and 0 <= stream < STREAMS):
        raise CornerTilesError(f"the hash stream must be 0..{STREAMS - 1}, not {stream!r}")
    x, y = state
    for c, e in _STREAM_ROUNDS[stream]:
        x, y = _round(ops, x, y, None, c, e)
    return x, y


def stream_hash(ops, state, stream: int):
    """Integer ``h = x * P + y`` in ``[0, P**2)`` of ``stream`` from an absorbed state."""
    x, y = stream_lanes(ops, state, stream)
    return ops.add(ops.mul(x, P), y)


def pick_from_lanes(ops, x, y, count):
    """``floor(h * count / P**2)`` in ``[0, count)`` exactly, as
    ``floor((x count + floor(y count / P)) / P)``: every value below 2**21 for ``count <= 1024``
    (``count`` may be a live socket: the number of objects in a collection)."""
    return ops.floordiv(ops.add(ops.mul(x, count), ops.floordiv(ops.mul(y, count), P)), P)


def instance_hash(ops, a, b, k, seed, stream: int):
    """The instance hash of id fields ``(a, b, k)``, ``seed`` and ``stream`` in any ops backend:
    an integer in ``[0, P**2)`` (module docstring). ``core.tiling.formula.NP`` on int64 arrays, or
    ``shader_nodes.ops.NodeOps`` on sockets (``a``, ``b`` in [0, 2**23), ``k`` in [0, 2**16),
    ``seed`` in [0, 2**24))."""
    return stream_hash(ops, id_state(ops, seed_state(ops, seed), a, b, k), stream)


def hashes(ids, seed: int, streams=(STREAM_ROTATION, STREAM_SCALE)) -> list[np.ndarray]:
    """numpy: :func:`instance_hash` of int64 ``ids`` for each stream in ``streams`` (one absorption),
    computed with a table of cubes on int32 lanes: the very same integers as the ops definition
    (tested for every stream, tests/test_distribution_instances.py), 5-10x faster than running it
    on int64 arrays."""
    seed = _check_seed(seed)
    for s in streams:
        if not (isinstance(s, int) and 0 <= s < STREAMS):
            raise CornerTilesError(f"the hash stream must be 0..{STREAMS - 1}, not {s!r}")
    a, b, k = id_fields(ids)
    cube = _cube_table()
    sx, sy = seed_state(formula.NP, np.int64(seed))
    x, y = np.int32(sx), np.int32(sy)
    digits = ((a & 1023), (a >> 10) & 1023, (b & 1023), (b >> 10) & 1023, k & 1023, k >> 10,
              (a >> 20) + 8 * (b >> 20))
    for d, (c, e) in zip(digits, _ID_ROUNDS):
        x = cube[x + y + d.astype(np.int32) + np.int32(c)]
        y = cube[y + x + np.int32(e)]
    out = []
    for s in streams:
        u, v = x, y
        for c, e in _STREAM_ROUNDS[s]:
            u = cube[u + v + np.int32(c)]
            v = cube[v + u + np.int32(e)]
        out.append(u.astype(np.int64) * P + v)
    return out


def _check_seed(seed) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2 ** 32:
        raise CornerTilesError(f"the layer seed must be a 32-bit unsigned integer, not {seed!r}")
    return int(seed)


# ----------------------------------------------------------------------------- rotation and scale

def unit(h) -> np.ndarray:
    """``h / P**2`` in float64: the uniform value in [0, 1) of a hash."""
    return np.asarray(h, np.float64) / float(HASH_RANGE)


def rotation_from_hash(h) -> np.ndarray:
    """Rotation about +Z in radians, [0, 2 pi), float64."""
    return unit(h) * (2.0 * math.pi)


def scale_from_hash(h, scale_range=(1.0, 1.0)) -> np.ndarray:
    """Scale in ``scale_range`` = (lo, hi), float64."""
    lo, hi = check_scale_range(scale_range)
    return lo + (hi - lo) * unit(h)


def rotation_float32(h) -> np.ndarray:
    """What node math computes: float32 ``DIVIDE(h, P**2)`` then ``MULTIPLY(., 2 pi)``."""
    u = np.asarray(h).astype(np.float32) / np.float32(HASH_RANGE)
    return u * np.float32(2.0 * math.pi)


def scale_float32(h, scale_range=(1.0, 1.0)) -> np.ndarray:
    """What node math computes: float32 ``ADD(MULTIPLY(u, hi - lo), lo)`` (``hi - lo`` in float32)."""
    lo, hi = (np.float32(v) for v in check_scale_range(scale_range))
    u = np.asarray(h).astype(np.float32) / np.float32(HASH_RANGE)
    return u * (hi - lo) + lo


def check_scale_range(scale_range) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in scale_range)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the scale range must be two numbers (min, max), not {scale_range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
        raise CornerTilesError(f"the scale range must be 0 <= min <= max, not {scale_range!r}")
    return lo, hi


def rotations(ids, seed: int) -> np.ndarray:
    """Rotation about +Z (radians, [0, 2 pi)) of each id for a layer seed."""
    return rotation_from_hash(hashes(ids, seed, (STREAM_ROTATION,))[0])


def scales(ids, seed: int, scale_range=(1.0, 1.0)) -> np.ndarray:
    """Scale of each id for a layer seed, in ``scale_range``."""
    return scale_from_hash(hashes(ids, seed, (STREAM_SCALE,))[0], scale_range)


MAX_PICK = 1024  # objects a uniform pick chooses from (exact in node math up to this many)


def picks(ids, seed: int, count: int) -> np.ndarray:
    """Uniform choice of one of ``count`` objects per id (int64 in [0, count)): exactly
    ``floor(h * count / P**2)`` of stream :data:`STREAM_PICK` (:func:`pick_from_lanes`)."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= MAX_PICK:
        raise CornerTilesError(f"the number of objects to pick from must be 1..{MAX_PICK}, not {count!r}")
    h = hashes(ids, seed, (STREAM_PICK,))[0]
    return (h * int(count)) // HASH_RANGE


def weighted_picks(ids, seed: int, weights) -> np.ndarray:
    """Choice by ``weights`` (>= 0, not all 0) per id: the number of cumulative weights at or below
    ``r = u * sum(weights)``, ``u`` of stream :data:`STREAM_WEIGHT` (the scatter's weighted pick).
    Node math forms ``r`` in float32: where ``r`` lies within float32 rounding of a cumulative
    weight (about 1e-7 relative) the two may choose neighbouring objects."""
    w = np.asarray(weights, np.float64).ravel()
    if w.size < 1 or not np.all(np.isfinite(w)) or np.any(w < 0) or not w.sum() > 0:
        raise CornerTilesError("pick weights must be finite numbers >= 0, not all 0")
    cum = np.cumsum(w)
    r = unit(hashes(ids, seed, (STREAM_WEIGHT,))[0]) * cum[-1]
    return np.searchsorted(cum[:-1], r, side="right").astype(np.int64)


# ----------------------------------------------------------------------------- quaternions

def quaternion_multiply(p, q) -> np.ndarray:
    """Hamilton product ``p * q`` of (..., 4) arrays (w, x, y, z): rotate by q, then by p."""
    p, q = np.asarray(p, np.float64), np.asarray(q, np.float64)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def axis_angle_quaternion(axis, angle) -> np.ndarray:
    """Unit quaternions (..., 4) of rotations by ``angle`` about unit ``axis`` (..., 3)."""
    axis = np.asarray(axis, np.float64)
    half = 0.5 * np.asarray(angle, np.float64)
    s = np.sin(half)[..., None]
    return np.concatenate([np.cos(half)[..., None], axis * s], axis=-1)


def z_rotation_quaternion(angle) -> np.ndarray:
    """Quaternions of rotations by ``angle`` about +Z."""
    half = 0.5 * np.asarray(angle, np.float64)
    z = np.zeros_like(half)
    return np.stack([np.cos(half), z, z, np.sin(half)], axis=-1)


def align_quaternion(normals, alignment=1.0) -> np.ndarray:
    """The rotation taking +Z towards ``normals`` (n, 3), its angle scaled by ``alignment`` in [0, 1]
    (scalar or per point): Blender's Align Rotation to Vector (axis Z, pivot Auto)."""
    n = np.asarray(normals, np.float64)
    if n.ndim != 2 or n.shape[1] != 3:
        raise CornerTilesError(f"normals must be an (n, 3) array, not shape {n.shape}")
    f = np.broadcast_to(np.asarray(alignment, np.float64), n.shape[:1])
    if not np.all((f >= 0) & (f <= 1)):
        raise CornerTilesError("the alignment factor must lie in [0, 1]")
    length = np.sqrt(np.einsum("ij,ij->i", n, n))
    ok = np.isfinite(length) & (length > 0)
    unit_n = np.zeros_like(n)
    unit_n[ok] = n[ok] / length[ok, None]
    axis = np.stack([-unit_n[:, 1], unit_n[:, 0], np.zeros(len(n))], axis=1)  # Z x n
    s = np.hypot(axis[:, 0], axis[:, 1])
    angle = np.arctan2(s, unit_n[:, 2])
    parallel = s <= 1e-300  # n = +-Z: Blender falls back to Z x X = +Y
    axis[parallel] = (0.0, 1.0, 0.0)
    s[parallel] = 1.0
    axis /= s[:, None]
    q = axis_angle_quaternion(axis, np.where(ok, f * angle, 0.0))
    return q


def orientation(rotation, normals=None, alignment=1.0, spin: str = "normal") -> np.ndarray:
    """Unit quaternions (n, 4) ``(w, x, y, z)`` of instances: ``rotation`` (n,) about the up axis,
    tilted towards ``normals`` (n, 3) by ``alignment`` (module docstring; ``spin`` is ``"normal"``,
    ``"up"`` or ``"none"``). Without normals (or with alignment 0) it is the pure rotation about +Z."""
    if spin not in SPINS:
        raise CornerTilesError(f"spin must be one of {', '.join(SPINS)}, not {spin!r}")
    rot = np.asarray(rotation, np.float64).ravel()
    spin_q = z_rotation_quaternion(rot)
    if normals is None:
        q = np.tile([1.0, 0.0, 0.0, 0.0], (len(rot), 1)) if spin == "none" else spin_q
    else:
        normals = np.asarray(normals, np.float64).reshape(-1, 3)
        if len(normals) != len(rot):
            raise CornerTilesError(f"{len(normals)} normals for {len(rot)} rotations")
        align = align_quaternion(normals, alignment)
        if spin == "normal":
            q = quaternion_multiply(align, spin_q)
        elif spin == "up":
            q = quaternion_multiply(spin_q, align)
        else:
            q = align
    return canonical(q)


def canonical(q) -> np.ndarray:
    """Unit quaternions with ``w >= 0`` (normalised; ``q`` and ``-q`` are the same rotation)."""
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (w, x, y, z), normalised first; a
    column vector ``v`` turns into ``M @ v``."""
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                  2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                  2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quaternion(m) -> np.ndarray:
    """Unit quaternions (..., 4) with ``w >= 0`` of rotation matrices (..., 3, 3) (Shepperd's method)."""
    m = np.asarray(m, np.float64)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    diag = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pick = np.argmax(diag, axis=1)
    q = np.empty((len(m), 4))
    for c in range(4):
        s = pick == c
        if not s.any():
            continue
        r = m[s]
        if c == 0:
            t = np.sqrt(1.0 + tr[s]) * 2
            q[s] = np.stack([0.25 * t, (r[:, 2, 1] - r[:, 1, 2]) / t, (r[:, 0, 2] - r[:, 2, 0]) / t,
                             (r[:, 1, 0] - r[:, 0, 1]) / t], axis=1)
        elif c == 1:
            t = np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2]) * 2
            q[s] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / t, 0.25 * t, (r[:, 0, 1] + r[:, 1, 0]) / t,
                             (r[:, 0, 2] + r[:, 2, 0]) / t], axis=1)
        elif c == 2:
            t = np.sqrt(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2]) * 2
            q[s] = np.stack([(r[:, 0, 2] - r[:, 2, 0]) / t, (r[:, 0, 1] + r[:, 1, 0]) / t, 0.25 * t,
                             (r[:, 1, 2] + r[:, 2, 1]) / t], axis=1)
        else:
            t = np.sqrt(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1]) * 2
            q[s] = np.stack([(r[:, 1, 0] - r[:, 0, 1]) / t, (r[:, 0, 2] + r[:, 2, 0]) / t,
                             (r[:, 1, 2] + r[:, 2, 1]) / t, 0.25 * t], axis=1)
    return canonical(q).reshape(shape + (4,))


def quaternion_to_euler(q) -> np.ndarray:
    """Euler angles (..., 3) in Blender's default ``XYZ`` order (``R = Rz(c) Ry(b) Rx(a)``, what
    ``Object.rotation_euler`` holds); b in [-pi/2, pi/2], gimbal lock puts the turn into c."""
    m = quaternion_to_matrix(q)
    sb = np.clip(-m[..., 2, 0], -1.0, 1.0)
    b = np.arcsin(sb)
    cb = np.hypot(m[..., 0, 0], m[..., 1, 0])
    locked = cb < 1e-9
    a = np.where(locked, 0.0, np.arctan2(m[..., 2, 1], m[..., 2, 2]))
    c = np.where(locked, np.arctan2(-m[..., 0, 1], m[..., 1, 1]), np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    return np.stack([a, b, c], axis=-1)


def euler_to_quaternion(euler) -> np.ndarray:
    """Quaternions (w >= 0) of ``XYZ`` Euler angles (..., 3) (the inverse of :func:`quaternion_to_euler`)."""
    e = np.asarray(euler, np.float64)
    ex = axis_angle_quaternion(np.broadcast_to([1.0, 0.0, 0.0], e.shape), e[..., 0])
    ey = axis_angle_quaternion(np.broadcast_to([0.0, 1.0, 0.0], e.shape), e[..., 1])
    ez = axis_angle_quaternion(np.broadcast_to([0.0, 0.0, 1.0], e.shape), e[..., 2])
    return canonical(quaternion_multiply(ez, quaternion_multiply(ey, ex)))


def transform_matrices(positions, quaternions, scale) -> np.ndarray:
    """4x4 transforms (n, 4, 4), row-major, column vectors: ``T(position) R(q) S(scale)`` with a
    uniform ``scale`` (n,) (Blender's ``matrix_world`` layout; USD stores the transpose)."""
    pos = np.asarray(positions, np.float64).reshape(-1, 3)
    r = quaternion_to_matrix(np.asarray(quaternions, np.float64).reshape(-1, 4))
    s = np.broadcast_to(np.asarray(scale, np.float64), (len(pos),))
    out = np.zeros((len(pos), 4, 4))
    out[:, :3, :3] = r * s[:, None, None]
    out[:, :3, 3] = pos
    out[:, 3, 3] = 1.0
    return out


# ----------------------------------------------------------------------------- the model

#: Rows of :func:`instances`: position, orientation quaternion, rotation about Z, scale, id.
INSTANCE_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("qw", "<f8"), ("qx", "<f8"),
                           ("qy", "<f8"), ("qz", "<f8"), ("rotation", "<f8"), ("scale", "<f8"),
                           ("id", "<i8")])


def instances(ids, seed: int, x, y, z=None, *, scale_range=(1.0, 1.0), normals=None, alignment=1.0,
              spin: str = "normal") -> np.ndarray:
    """The instance model for points ``(x, y[, z])`` with int64 ``ids`` of a layer ``seed``: one
    :data:`INSTANCE_DTYPE` row each (``z`` default 0; without ``normals`` the orientation is the
    rotation about +Z). A pure function of each row's own inputs: any region gives the same row
    for the same id."""
    ids = np.asarray(ids, np.int64).ravel()
    rot_h, scale_h = hashes(ids, seed, (STREAM_ROTATION, STREAM_SCALE))
    out = np.empty(len(ids), INSTANCE_DTYPE)
    out["x"], out["y"] = np.asarray(x, np.float64).ravel(), np.asarray(y, np.float64).ravel()
    out["z"] = 0.0 if z is None else np.asarray(z, np.float64).ravel()
    out["rotation"] = rotation_from_hash(rot_h)
    out["scale"] = scale_from_hash(scale_h, scale_range)
    q = orientation(out["rotation"], normals, alignment, spin)
    out["qw"], out["qx"], out["qy"], out["qz"] = q.T
    out["id"] = ids
    return out


# ----------------------------------------------------------------------------- fast numpy path

_CUBE_TABLE = None


def _cube_table() -> np.ndarray:
    """``(t mod P)**3 mod P`` for every ``t`` a round can form (below ``4 P + DIGIT``), int32."""
    global _CUBE_TABLE
    if _CUBE_TABLE is None:
        t = np.arange(4 * P + DIGIT, dtype=np.int64) % P
        _CUBE_TABLE = ((t * t % P) * t % P).astype(np.int32)
    return _CUBE_TABLE


