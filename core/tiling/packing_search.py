# SPDX-License-Identifier: GPL-3.0-or-later
"""Packings for an even number of colors C = 2k (the shift construction needs odd C).

A packing is a C-ary de Bruijn torus V of side C^2 = 4k^2 (every 2x2 window of vertex colors once).
Write every color as ``V = 2*H + L``, a high digit H in 0..k-1 and a low bit L:

* H is a k-ary torus T of side m = k^2 repeated 4 x 4 times. A 2x2 window of H at (x, y) is the
  window of T at (x mod m, y mod m), so the windows of V fall into m^2 *classes*, one per window of
  T, each met at the 16 positions (x + m*a, y + m*b), a, b in 0..3.
* V is a packing exactly when inside every class the 16 binary 2x2 windows of L all differ. Call a
  binary array of side 4m with that property a *low-bit array* LB(m). It depends on m only, not on T.

Two ways to get LB(m):

1. **Lift** (:func:`lift_low_bit`, the default). If S is an LB(m0) of side 4*m0, then
   ``L[y, x] = S[phi(y), phi(x)]`` is an LB(m) for any walk ``phi`` on Z_{4m0} whose steps
   ``phi(x+1) - phi(x) = e[x mod m]`` are +1 or -1 and sum over one period to E with
   ``E = m0*u (mod 4*m0)``, u odd (and E = m mod 2, |E| <= m). Proof: a window of L is a window of S
   (mirrored where the step is -1), and the 16 windows of class (r, c) are the windows of S at
   (phi(r) + a*E, phi(c) + b*E): one class of S at its 16 translates, all mirrored alike, so all
   distinct; and 4E = 0 mod 4*m0 closes the torus. Hence LB(1) (the binary 4x4 de Bruijn torus)
   gives LB(m) for every odd m (E = m: L is the binary torus tiled), and one LB(2), an 8x8 array,
   gives LB(m) for every even m (E = 2 or 6 mod 8). The 8x8 LB(2) is found by the min-conflicts walk
   below in a few hundred flips (milliseconds); the seed picks which one.
2. **Walk** (:func:`search_low_bit`): a WalkSAT-style min-conflicts walk straight on LB(m): pick a
   window whose (class, binary window) slot is shared with another window, flip the one of its four
   bits that lowers the number of collisions most (ties at random), with a small probability a
   random one instead. Each flip touches four windows in four different classes, so its effect on
   the cost is known from four slot counts. Fast for m = 2 and m = 4 (C = 4), but it stalls for
   m = 9 and m = 16 (see docs/packings.md).

Recursively, every even C gets a packing: C = 2k with H = the k-color torus (thesis packing for
k = 2, shift construction for odd k, this construction again for even k >= 4). Everything is plain
Python / numpy seeded by :class:`random.Random`, so a seed gives the same packing on every platform.
"""

from __future__ import annotations

import random
import time

import numpy as np

from ..errors import CornerTilesError
from .packing import (explain_packing, get_packing, packing_to_torus, product_torus, shift_torus,
                      torus_to_packing)
from .tiles import check_colors

NOISE = 0.02  # probability of a random (rather than the best) flip of the chosen window's bits
REPEATS = 4   # the high digit's torus is repeated REPEATS x REPEATS times (4 x 4 -> 16 per class)


def search_low_bit(m: int, seed: int = 0, time_limit: float | None = None, progress=None, noise: float = NOISE,
                   max_flips: int | None = None) -> tuple[np.ndarray, int]:
    """Binary array L of side 4m whose 16 windows in every class (x mod m, y mod m) all differ.

    Returns ``(L, flips)``. Raises :class:`CornerTilesError` when ``time_limit`` seconds or
    ``max_flips`` flips pass without a solution.
    """
    if m < 2:
        raise CornerTilesError(f"the low-bit search needs a high torus of side at least 2, not {m}")
    n = REPEATS * m
    size = n * n
    rng = random.Random(seed)
    bits = [rng.getrandbits(1) for _ in range(size)]  # bits[y*n + x], y = row from the north

    # window q = (x, y) covers bits (x,y) b0, (x+1,y) b1, (x,y+1) b2, (x+1,y+1) b3 (toroidal)
    def at(x, y):
        return (y % n) * n + (x % n)

    wclass = [(y % m) * m + (x % m) for y in range(n) for x in range(n)]
    # for every bit p: the four windows containing it and which of their bits it is
    touch = []
    for y in range(n):
        for x in range(n):
            touch.append(((at(x, y), 1), (at(x - 1, y), 2), (at(x, y - 1), 4), (at(x - 1, y - 1), 8)))
    value = [0] * size
    for y in range(n):
        for x in range(n):
            value[at(x, y)] = (bits[at(x, y)] | bits[at(x + 1, y)] << 1
                               | bits[at(x, y + 1)] << 2 | bits[at(x + 1, y + 1)] << 3)
    # slot = class * 16 + window value; members[slot] = windows currently in it
    members = [[] for _ in range(m * m * 16)]
    for q in range(size):
        members[wclass[q] * 16 + value[q]].append(q)
    # indexed set of conflicting windows (their slot holds two or more windows)
    bad: list[int] = []
    where = [-1] * size

    def mark(q):
        if where[q] < 0:
            where[q] = len(bad)
            bad.append(q)

    def unmark(q):
        i = where[q]
        if i >= 0:
            last = bad.pop()
            if last != q:
                bad[i] = last
                where[last] = i
            where[q] = -1

    for slot in members:
        if len(slot) > 1:
            for q in slot:
                mark(q)
    cost = sum(max(0, len(s) - 1) for s in members)

    def delta(p):
        d = 0
        for q, b in touch[p]:
            base = wclass[q] * 16
            v = value[q]
            if len(members[base + v]) > 1:
                d -= 1
            if members[base + (v ^ b)]:
                d += 1
        return d

    def flip(p):
        bits[p] ^= 1
        for q, b in touch[p]:
            base = wclass[q] * 16
            old = members[base + value[q]]
            old.remove(q)
            if len(old) == 1:
                unmark(old[0])
            unmark(q)
            value[q] ^= b
            new = members[base + value[q]]
            new.append(q)
            if len(new) == 2:
                mark(new[0])
                mark(q)
            elif len(new) > 2:
                mark(q)

    # bits of window q: q itself, east, south, south-east
    def window_bits(q):
        x, y = q % n, q // n
        return (q, at(x + 1, y), at(x, y + 1), at(x + 1, y + 1))

    start = time.perf_counter()
    flips = 0
    rand = rng.random
    choice = rng.choice
    while bad:
        q = bad[int(rand() * len(bad))]
        cand = window_bits(q)
        if rand() < noise:
            p = choice(cand)
            d = delta(p)
        else:
            best = None
            ties = []
            for p in cand:
                d = delta(p)
                if best is None or d < best:
                    best, ties = d, [p]
                elif d == best:
                    ties.append(p)
            p = ties[0] if len(ties) == 1 else choice(ties)
            d = best
        flip(p)
        cost += d
        flips += 1
        if flips & 0xFFFF == 0:
            elapsed = time.perf_counter() - start
            if progress is not None:
                progress(flips, cost, elapsed)
            if time_limit is not None and elapsed > time_limit:
                raise CornerTilesError(
                    f"no packing found within {time_limit:g} s ({flips} flips, {cost} collisions left); "
                    f"try another seed or a longer time limit")
        if max_flips is not None and flips >= max_flips:
            raise CornerTilesError(f"no packing found within {max_flips} flips ({cost} collisions left)")
    assert cost == 0
    return np.array(bits, np.int64).reshape(n, n), flips


def is_low_bit_array(low, m: int) -> bool:
    """True when ``low`` (side 4m, values 0/1) has 16 different 2x2 windows in every class mod m."""
    a = np.asarray(low, np.int64)
    n = REPEATS * m
    if a.shape != (n, n) or ((a != 0) & (a != 1)).any():
        return False
    east = np.roll(a, -1, axis=1)
    w = a + 2 * east + 4 * np.roll(a, -1, axis=0) + 8 * np.roll(east, -1, axis=0)
    y, x = np.mgrid[0:n, 0:n]
    key = ((y % m) * m + x % m) * 16 + w
    return len(np.unique(key)) == n * n


def lift_steps(m0: int, m: int) -> list[int]:
    """Steps (+1/-1, one per class mod m) of a walk that lifts an LB(m0) to an LB(m).

    Takes the largest admissible sum E (fewest -1 steps): E = m mod 2, E = m0 or 3*m0 mod 4*m0.
    """
    for total in range(m, -m - 1, -2):
        if total % (4 * m0) in (m0 % (4 * m0), (3 * m0) % (4 * m0)):
            ups = (m + total) // 2
            return [1] * ups + [-1] * (m - ups)
    raise CornerTilesError(f"a low-bit array for {m} classes cannot be lifted from one for {m0}")


def lift_low_bit(seed_array, m0: int, m: int) -> np.ndarray:
    """LB(m) from an LB(m0) ``seed_array`` (side 4*m0): ``L[y, x] = S[phi(y), phi(x)]``."""
    s = np.asarray(seed_array, np.int64)
    steps = lift_steps(m0, m)
    n = REPEATS * m
    phi = np.zeros(n, np.int64)
    phi[1:] = np.cumsum([steps[x % m] for x in range(n - 1)])
    phi %= s.shape[0]
    return s[np.ix_(phi, phi)]


def binary_torus() -> np.ndarray:
    """The binary 4x4 de Bruijn torus of the thesis packing (an LB(1))."""
    return packing_to_torus(get_packing(2), 2)


def low_bit_array(m: int, seed: int = 0, method: str = "lift", time_limit=None, progress=None):
    """An LB(m) and a few words on how it was made."""
    if method == "walk":
        low, flips = search_low_bit(m, seed=seed, time_limit=time_limit, progress=progress)
        return low, f"low bit by min-conflicts walk on the {4 * m}x{4 * m} array (seed {seed}, {flips} flips)"
    if method != "lift":
        raise CornerTilesError(f'the packing search method must be "lift" or "walk", not {method!r}')
    if m % 2:
        base, m0, how = binary_torus(), 1, "the binary 4x4 torus"
    else:
        base, flips = search_low_bit(2, seed=seed, time_limit=time_limit, progress=progress)
        m0, how = 2, f"an 8x8 seed array (min-conflicts walk, seed {seed}, {flips} flips)"
    steps = lift_steps(m0, m)
    low = lift_low_bit(base, m0, m)
    downs = steps.count(-1)
    return low, f"low bit lifted from {how} by a +-1 walk ({m - downs} up, {downs} down per {m})"


def vertex_torus(colors: int, seed: int = 0, method: str = "lift", time_limit=None, progress=None):
    """A C-ary de Bruijn torus of side C^2 and a few words on how it was made."""
    if colors == 2:
        return binary_torus(), "the thesis' 2-color torus"
    if colors % 2:
        return shift_torus(colors), "shift construction"
    k = colors // 2
    high, _ = vertex_torus(k, seed, method, time_limit, progress)
    high_how = "the thesis' 2-color torus" if k == 2 else (
        "shift construction" if k % 2 else "this construction")
    low, low_how = low_bit_array(high.shape[0], seed, method, time_limit, progress)
    how = f"color 2*H + L, H = {k}-color torus ({high_how}) repeated 4x4, {low_how}"
    return 2 * np.tile(high, (REPEATS, REPEATS)) + low, how


def search_packing(colors: int, seed: int = 0, time_limit: float | None = None, progress=None,
                   method: str = "lift"):
    """A valid packing for an even number of colors C, from the low-bit construction.

    Returns ``(rows, method_description)``: rows are the C^2 x C^2 tile indices, north to south,
    checked with :func:`core.tiling.packing.explain_packing`. The result depends only on ``colors``,
    ``seed`` and ``method``: ``"lift"`` (default; milliseconds for every even C) or ``"walk"`` (the
    min-conflicts walk on the whole low bit; seconds for C = 4, impractical for C >= 6).
    ``progress(flips, collisions, seconds)`` is called now and then during walks; ``time_limit``
    (seconds, per walk) makes a long walk fail with :class:`CornerTilesError`.
    """
    c = check_colors(colors)
    if c % 2:
        raise CornerTilesError(f"the packing search is for an even number of colors, not {c}")
    torus, how = vertex_torus(c, seed, method, time_limit, progress)
    rows = torus_to_packing(torus, c)
    problems = explain_packing(rows, c)
    if problems:  # pragma: no cover - the construction is proven valid
        raise CornerTilesError(f"the packing search produced an invalid packing: {problems[0]}")
    return rows, f"low-bit construction: {how}"


def generate_packing(colors: int) -> tuple[np.ndarray, str]:
    """Construct a packing for C colors without reading shipped data; returns (rows, method)."""
    c = check_colors(colors)
    if c % 2 == 1:
        return torus_to_packing(shift_torus(c), c), "shift construction (odd C)"
    if c == 2:
        return get_packing(2).copy(), "thesis packing (Lagae & Dutre)"
    if c == 6:
        t2 = packing_to_torus(get_packing(2), 2)
        t3 = shift_torus(3)
        return torus_to_packing(product_torus(t2, 2, t3, 3), 6), "CRT product of the 2- and 3-color tori"
    return search_packing(c)  # even C without a product: the low-bit construction
