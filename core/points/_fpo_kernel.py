# SPDX-License-Identifier: GPL-3.0-or-later
"""Compiled (numba) re-insertion of one FPO round: :func:`core.points.fpo._reinsert` for the case
without an ``allowed`` region (a Python callable cannot be called from compiled code; with one, the
numpy code runs, on the compiled triangulation kernels).

Same passes, same candidates, same order, same floating-point expressions as ``_reinsert``: the
results are bit-identical (tests/test_points_kernel.py). The only choice the numpy code leaves to
numpy is which of exactly equal circumradii ``np.argpartition`` keeps among the largest; both
sides take the largest radii first and, among equal radii, the lower triangle id first, so they
differ only when more than 8 triangles tie at the cut (an exact grid, which the dynamic engine does
not run on).
"""

from __future__ import annotations

import math

import numpy as np

from ._torus_kernel import _mod1, _wrap, insert_with, kernel, locate, nearest_distances, remove_with, tree_build


@kernel
def _largest(R, skip, k):
    """Up to ``k`` triangle ids with the largest positive ``R`` (``skip``-marked ones left out),
    largest first, equal radii by ascending id."""
    M = len(R)
    vals = np.empty(M)
    for t in range(M):
        vals[t] = -1.0 if skip[t] else R[t]
    m = min(k, M)
    if m == 0:
        return np.zeros(0, dtype=np.intp)
    thr = -np.partition(-vals, m - 1)[m - 1]  # the m-th largest
    out = np.empty(m, dtype=np.intp)
    # simple and exact: the ones above the threshold, then the equal ones in id order
    q = 0
    for t in range(M):
        if vals[t] > thr:
            out[q] = t
            q += 1
    for t in range(M):
        if q >= m:
            break
        if vals[t] == thr:
            out[q] = t
            q += 1
    out = out[:q]
    keep = 0
    for i in range(q):
        if vals[out[i]] > 0.0:
            out[keep] = out[i]
            keep += 1
    out = out[:keep]
    key = np.empty(keep)
    for i in range(keep):
        key[i] = -vals[out[i]]
    return out[np.argsort(key, kind="mergesort")]


@kernel
def reinsert(P, T, N, C, R, VT, free, pending, old, own, near, t0, use_global, floor, gain_eps, n):
    """``_reinsert`` of fpo.py: returns (moved, passes, floor_breaks, free slots used, status:
    0 fine, 1 out of free slots, 2 a point could not be re-inserted, 3 location failed,
    4 not all re-inserted in 64 passes)."""
    M = T.shape[0]
    moved, passes, breaks, used, status, _ = reinsert_with(
        P, T, N, C, R, VT, free, pending, old, own, near, t0, use_global, floor, gain_eps, n,
        np.zeros(M, dtype=np.bool_), np.full((3, M), -1, dtype=np.int64), 0, np.zeros(0, dtype=np.intp))
    return moved, passes, breaks, used, status


@kernel
def reinsert_with(P, T, N, C, R, VT, free, pending, old, own, near, t0, use_global, floor, gain_eps, n,
                  skip, marks, base, tree):
    """:func:`reinsert` with its scratch arrays given (``skip`` all False, left so; ``marks`` and
    ``base`` as :func:`insert_with`'s); also returns the next ``base``. ``tree``: the max tree over
    ``R`` (``_torus_kernel.tree_build``), kept up to date, or an empty array. With a tree and one
    pending point the global candidate is the tree's root unless that lies in the point's ring (then
    no circle outside the ring can beat the ring's best or the old place, which is what the scan of
    :func:`_largest` finds too: same choice, without scanning every triangle)."""
    moved = 0
    passes = 0
    breaks = 0
    used = 0
    strict = True
    for npass in range(64):
        k = len(pending)
        if k == 0:
            return moved, passes, breaks, used, 0, base
        passes += 1
        if npass:
            hint = np.empty(k, dtype=np.intp)
            for i in range(k):
                hint[i] = VT[near[i]]
            t0, ok = locate(P, T, N, old, hint, n)
            if not ok:
                return moved, passes, breaks, used, 3, base
        ring = np.empty((k, 13), dtype=np.intp)
        for i in range(k):
            t = t0[i]
            ring[i, 0] = t
            for a in range(3):
                ring[i, 1 + a] = N[t, a]
            for a in range(3):
                for b in range(3):
                    ring[i, 4 + 3 * a + b] = N[ring[i, 1 + a], b]
        go = np.zeros(k, dtype=np.bool_)
        seed = np.empty(k, dtype=np.intp)
        xy = np.empty((k, 2))
        radius = np.empty(k)
        for i in range(k):
            j = 0
            best = R[ring[i, 0]]
            for c in range(1, 13):
                if R[ring[i, c]] > best:
                    best = R[ring[i, c]]
                    j = c
            bt = ring[i, j]
            d2 = np.inf
            for c in range(13):
                t = ring[i, c]
                for v in range(3):
                    w = T[t, v]
                    dx = _wrap(P[w, 0] - old[i, 0])
                    dy = _wrap(P[w, 1] - old[i, 1])
                    d2 = min(d2, math.sqrt(dx * dx + dy * dy))
            stay = min(own[i], d2)
            if best > stay * (1.0 + gain_eps):
                go[i] = True
                seed[i] = bt
                xy[i, 0], xy[i, 1] = C[bt, 0], C[bt, 1]
                radius[i] = best
            else:
                seed[i] = t0[i]
                xy[i, 0], xy[i, 1] = old[i, 0], old[i, 1]
                radius[i] = stay
        if use_global and k == 1 and len(tree):
            g = tree[1]
            inring = g < 0 or not R[g] > 0.0
            for c in range(13):
                if ring[0, c] == g:
                    inring = True
            if not inring and R[g] > radius[0] * (1.0 + gain_eps):
                seed[0] = g
                xy[0, 0], xy[0, 1] = C[g, 0], C[g, 1]
                radius[0] = R[g]
                go[0] = True
        elif use_global:
            for i in range(k):
                for c in range(13):
                    skip[ring[i, c]] = True
            top = _largest(R, skip, k)
            for i in range(k):
                for c in range(13):
                    skip[ring[i, c]] = False
            worst = np.argsort(radius, kind="mergesort")[:len(top)]
            rw = radius[worst].copy()
            for q in range(len(top)):
                g = top[q]
                if R[g] > rw[q] * (1.0 + gain_eps):
                    w = worst[q]
                    seed[w] = g
                    xy[w, 0], xy[w, 1] = C[g, 0], C[g, 1]
                    radius[w] = R[g]
                    go[w] = True
        order = np.argsort(-radius, kind="mergesort")
        xo = np.empty((k, 2))
        for i in range(k):
            xo[i, 0] = _mod1(xy[order[i], 0])
            xo[i, 1] = _mod1(xy[order[i], 1])
        acc_o, f, status = insert_with(P, T, N, C, R, VT, free[used:], xo, seed[order], pending[order],
                                       False, floor * (1.0 - 1e-9) if strict else 0.0, n, marks, base,
                                       tree)
        base += k
        used += f
        if status:
            return moved, passes, breaks, used, 1, base
        acc = np.zeros(k, dtype=np.bool_)
        nacc = 0
        for i in range(k):
            if acc_o[i]:
                acc[order[i]] = True
                nacc += 1
        if nacc == 0:
            if not strict:
                return moved, passes, breaks, used, 2, base
            strict = False
            breaks += 1
            continue
        strict = True
        for i in range(k):
            if acc[i] and go[i]:
                moved += 1
        keep = ~acc
        pending, old, own, near, t0 = pending[keep], old[keep], own[keep], near[keep], t0[keep]
    if len(pending) == 0:
        return moved, passes, breaks, used, 0, base
    return moved, passes, breaks, used, 4, base


@kernel
def sequential(P, T, N, C, R, VT, free, order, use_global, floor, gain_eps, n):
    """``_sequential_iteration`` of fpo.py: every vertex of ``order`` in turn is removed (``remove``
    of a batch of one) and re-inserted (``reinsert`` of a batch of one). Returns (moved, passes,
    floor_breaks, free slots left, nearest-neighbour distances afterwards, status as
    ``reinsert``'s)."""
    # the free slots as a queue: removal appends its two spare slots, insertion takes from the front
    buf = np.empty(len(free) + 2 * len(order), dtype=np.intp)
    buf[:len(free)] = free
    head, tail = 0, len(free)
    S = np.empty(1, dtype=np.intp)
    old = np.empty((1, 2))
    M = T.shape[0]
    rowof = np.full(n, -1, dtype=np.intp)
    skip = np.zeros(M, dtype=np.bool_)
    marks = np.full((3, M), -1, dtype=np.int64)
    base = 0
    tree = tree_build(R) if use_global else np.zeros(0, dtype=np.intp)
    moved = 0
    passes = 0
    breaks = 0
    for i in range(len(order)):
        S[0] = order[i]
        removed, own, near, cell, spare = remove_with(P, T, N, C, R, VT, S, n, rowof, tree)
        for q in range(len(spare)):
            buf[tail] = spare[q]
            tail += 1
        if len(removed) == 0:
            continue
        old[0, 0], old[0, 1] = P[removed[0], 0], P[removed[0], 1]
        m, p, b, used, status, base = reinsert_with(P, T, N, C, R, VT, buf[head:tail], removed, old, own,
                                                    near, cell, use_global, floor, gain_eps, n, skip,
                                                    marks, base, tree)
        head += used
        moved += m
        passes += p
        breaks += b
        if status:
            return moved, passes, breaks, buf[head:tail].copy(), np.zeros(0), status
    return moved, passes, breaks, buf[head:tail].copy(), nearest_distances(P, T, n), 0
