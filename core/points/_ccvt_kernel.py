# SPDX-License-Identifier: GPL-3.0-or-later
"""Compiled (numba) versions of the two per-iteration steps of :mod:`core.points.ccvt`: the re-split
of the site pairs of one matching (``_split_pairs``) and the toroidal centroids (``_centroids``).

Optional: imported only when numba is installed and the kernel is asked for (``ccvt(kernel=...)``,
``CORNER_TILES_CCVT_KERNEL``). Each function computes exactly what its numpy counterpart computes,
with the same floating-point expressions in the same order, so the results are bit-identical
(``tests/test_points_ccvt_kernel.py`` checks it); it only walks the pairs (rows) one at a time
instead of one numpy call per step for a chunk of them:

- ``split_pairs``: the pairs of a matching share no site, so each pair reads and writes only its
  own two rows and the order they are taken in does not matter. The one decision the numpy code
  makes per pair (the direct toroidal formula for the gains when some sample lies too far from its
  site for ``2 d·e − |e|²`` to be exact) is made here from the same maxima (rounding is monotone:
  ``max|d| + |e| > 0.5`` exactly when some ``|d| + |e| > 0.5``). The exchanges are the same: the
  i-side candidates by descending gain, the j-side ones by ascending gain, equal gains by column
  (the order ``np.lexsort`` gives), rank t swapped with rank t while the first gain exceeds the
  second; here both sides are heaps, so only the ranks that are exchanged get ordered.
- ``centroids``: the row means are numpy's pairwise summation (blocks of eight partial sums,
  halving above 128 terms), divided by the row length.
"""

from __future__ import annotations

import numpy as np

from ._torus_kernel import _mod1, kernel



@kernel
def _block_sum(a, lo, n):
    """numpy's ``pairwise_sum`` of ``a[lo:lo + n]`` for n <= 128 (one block: eight partial sums)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    lim = n - (n % 8)
    while i < lim:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@kernel
def _pairwise_sum(a, n, stack_lo, stack_n, stack_phase, stack_left):
    """numpy's ``pairwise_sum`` of ``a[:n]`` (the inner loop of ``np.add.reduce``): above 128 terms
    the sum of the two halves (the first a multiple of 8 long), each summed the same way. Walked
    with an explicit stack (numba's cache cannot reload recursive functions)."""
    if n <= 128:
        return _block_sum(a, 0, n)
    top = 0
    stack_lo[0], stack_n[0], stack_phase[0] = 0, n, 0
    ret = 0.0
    while top >= 0:
        k = stack_n[top]
        if k <= 128:
            ret = _block_sum(a, stack_lo[top], k)
            top -= 1
            continue
        n2 = k // 2
        n2 -= n2 % 8
        if stack_phase[top] == 0:  # first the left half
            stack_phase[top] = 1
            stack_lo[top + 1], stack_n[top + 1], stack_phase[top + 1] = stack_lo[top], n2, 0
            top += 1
        elif stack_phase[top] == 1:  # the left half's sum is in ret: then the right half
            stack_left[top] = ret
            stack_phase[top] = 2
            stack_lo[top + 1], stack_n[top + 1], stack_phase[top + 1] = stack_lo[top] + n2, k - n2, 0
            top += 1
        else:
            ret = stack_left[top] + ret
            top -= 1
    return ret


@kernel
def centroids(X, Y, sites, rows, torus):
    """``_centroids(X[rows], Y[rows], sites[rows], torus)``."""
    k = len(rows)
    m = X.shape[1]
    out = np.empty((k, 2))
    dx = np.empty(m)
    dy = np.empty(m)
    s_lo = np.empty(64, dtype=np.intp)  # the pairwise sums' stack (depth log2(m / 128) + 1)
    s_n = np.empty(64, dtype=np.intp)
    s_ph = np.empty(64, dtype=np.int8)
    s_left = np.empty(64)
    for q in range(k):
        r = rows[q]
        if torus:
            sx, sy = sites[r, 0], sites[r, 1]
            for c in range(m):
                a = X[r, c] - sx
                dx[c] = a - np.rint(a)
                b = Y[r, c] - sy
                dy[c] = b - np.rint(b)
            cx = _mod1(sx + (0.0 + _pairwise_sum(dx, m, s_lo, s_n, s_ph, s_left)) / m)
            cy = _mod1(sy + (0.0 + _pairwise_sum(dy, m, s_lo, s_n, s_ph, s_left)) / m)
            out[q, 0] = 0.0 if cx >= 1.0 else cx
            out[q, 1] = 0.0 if cy >= 1.0 else cy
        else:
            out[q, 0] = (0.0 + _pairwise_sum(X[r], m, s_lo, s_n, s_ph, s_left)) / m
            out[q, 1] = (0.0 + _pairwise_sum(Y[r], m, s_lo, s_n, s_ph, s_left)) / m
    return out


@kernel
def _gains(Xr, Yr, sx, sy, ex, ey, ee, torus, emax, g):
    """``_half_gain`` for one row into ``g`` by ``2 d·e − |e|²``; returns whether some sample has
    ``|d| + emax > 0.5`` (d per coordinate, wrapped on the torus: the gate of the direct formula;
    rounding is monotone, so this is ``max |d| + emax > 0.5``)."""
    far = 0
    for c in range(len(g)):
        dx = Xr[c] - sx
        dy = Yr[c] - sy
        if torus:
            dx -= np.rint(dx)
            dy -= np.rint(dy)
            far += (abs(dx) + emax > 0.5) | (abs(dy) + emax > 0.5)
        g[c] = (dx * ex + dy * ey) * 2.0 - ee
    return far > 0


@kernel
def _gains_direct(Xr, Yr, sx, sy, ex, ey, g):
    """``_half_gain`` for one row into ``g`` by the direct toroidal formula."""
    for c in range(len(g)):
        dx = Xr[c] - sx
        dy = Yr[c] - sy
        dx -= np.rint(dx)
        dy -= np.rint(dy)
        fx = dx - ex
        fy = dy - ey
        fx -= np.rint(fx)
        fy -= np.rint(fy)
        g[c] = dx * dx + dy * dy - (fx * fx + fy * fy)


@kernel
def _less(k, c, a, b):
    """Heap order: key, then column (the order of a stable sort of columns taken in order)."""
    return k[a] < k[b] or (k[a] == k[b] and c[a] < c[b])


@kernel
def _sift_down(k, c, root, n):
    while True:
        child = 2 * root + 1
        if child >= n:
            return
        if child + 1 < n and _less(k, c, child + 1, child):
            child += 1
        if not _less(k, c, child, root):
            return
        k[root], k[child] = k[child], k[root]
        c[root], c[child] = c[child], c[root]
        root = child


@kernel
def _heapify(k, c, n):
    for root in range(n // 2 - 1, -1, -1):
        _sift_down(k, c, root, n)


@kernel
def _pop(k, c, n):
    """Remove the heap's first entry (of n)."""
    k[0], c[0] = k[n - 1], c[n - 1]
    _sift_down(k, c, 0, n - 1)


@kernel
def _exchange(members, X, Y, a, b, ci, ki, ni, cj, kj, nj):
    """Swap the t-th largest gain of row a's candidates (columns ``ci[:ni]``, keys ``ki`` = minus
    the gains) with the t-th smallest of row b's (columns ``cj[:nj]``, keys ``kj`` = the gains)
    while the first exceeds the second; equal gains in column order (the order of ``np.lexsort``).
    Both sides are heaps on (key, column), so only the ranks exchanged are ever ordered. Returns
    the number of exchanges."""
    _heapify(ki, ci, ni)
    _heapify(kj, cj, nj)
    t = 0
    while ni > 0 and nj > 0 and -ki[0] > kj[0]:
        u, w = ci[0], cj[0]
        members[a, u], members[b, w] = members[b, w], members[a, u]
        X[a, u], X[b, w] = X[b, w], X[a, u]
        Y[a, u], Y[b, w] = Y[b, w], Y[a, u]
        _pop(ki, ci, ni)
        _pop(kj, cj, nj)
        ni -= 1
        nj -= 1
        t += 1
    return t


@kernel
def split_pairs(X, Y, members, sites, i, j, torus):
    """``_split_pairs(X, Y, members, sites, i, j, m, torus)``: updates ``members``, ``X`` and
    ``Y`` in place; returns ``(act, swaps)``."""
    P = len(i)
    m = X.shape[1]
    act = np.zeros(P, dtype=np.bool_)
    swaps = 0
    gi = np.empty(m)  # the gains of a pair's samples, i side and j side
    gj = np.empty(m)
    ci = np.empty(m + 1, dtype=np.intp)  # one spare slot for the branch-free compaction
    cj = np.empty(m + 1, dtype=np.intp)
    vi = np.empty(m + 1)
    vj = np.empty(m + 1)
    for p in range(P):
        a, b = i[p], j[p]
        sx, sy = sites[a, 0], sites[a, 1]
        ex = sites[b, 0] - sx
        ey = sites[b, 1] - sy
        emax = 0.0
        if torus:
            ex -= np.rint(ex)
            ey -= np.rint(ey)
            emax = max(abs(ex), abs(ey))
        ee = ex * ex + ey * ey
        # some sample too far from its site for 2 d·e − |e|² to be exact: the direct formula
        if _gains(X[a], Y[a], sx, sy, ex, ey, ee, torus, emax, gi):
            _gains_direct(X[a], Y[a], sx, sy, ex, ey, gi)
        if _gains(X[b], Y[b], sx, sy, ex, ey, ee, torus, emax, gj):
            _gains_direct(X[b], Y[b], sx, sy, ex, ey, gj)
        hi = gi[0]  # gi.max(), gj.min() (the gains are finite)
        for c in range(1, m):
            hi = max(hi, gi[c])
        lo = gj[0]
        for c in range(1, m):
            lo = min(lo, gj[c])
        if not hi > lo + 1e-15:
            continue
        act[p] = True
        ni = 0  # the candidates, in column order (written always, kept when they qualify)
        for c in range(m):
            ci[ni] = c
            vi[ni] = -gi[c]
            ni += gi[c] > lo
        nj = 0
        for c in range(m):
            cj[nj] = c
            vj[nj] = gj[c]
            nj += gj[c] < hi
        swaps += _exchange(members, X, Y, a, b, ci, vi, ni, cj, vj, nj)
    return act, swaps
