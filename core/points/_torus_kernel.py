# SPDX-License-Identifier: GPL-3.0-or-later
"""Compiled (numba) versions of the batch operations of :class:`core.points.torus_dt.TorusTriangulation`.

Optional: imported only when numba is installed and the kernel is asked for (``fpo(kernel=...)``,
``CORNER_TILES_FPO_KERNEL``). Every function here works on the triangulation's own arrays (``P``,
``T``, ``N``, ``C``, ``R``, ``VT``, ``free``) and computes exactly what the numpy method of the same
name computes: the same floating-point expressions in the same order (so the results are
bit-identical; ``tests/test_points_kernel.py`` checks it), one point at a time instead of one numpy
call per step for a whole batch.

Where the numpy code processes a batch in lock-step, the kernel takes the points one after the
other; the results agree because:

- ``remove``: the holes of a batch are independent (each row of the numpy arrays only reads its own
  row); the neighbour relation written by the glue is unique, so its order does not matter.
- ``insert``: the numpy conflict resolution (rounds of "no better live rival", then the rivals of
  the winners drop out) is the lexicographically first maximal independent set of the candidates
  in priority order, which is what taking them in order and keeping those that meet no accepted
  one gives. A candidate is committed as soon as it is accepted; a later candidate that meets no
  accepted footprint only ever reads triangles that no commit changed, so its cavity is the one the
  numpy code finds on the triangulation before the batch.
- ``independent``: the same three sweeps of Luby's rule, over the same arrays.

``cache=True`` stores the machine code next to this file (``__pycache__``) or in
``NUMBA_CACHE_DIR``; where neither is writable numba compiles in memory at every start.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

with warnings.catch_warnings():
    # numba warns (NumbaWarning) when the cache directory is not writable and then compiles in memory
    warnings.simplefilter("ignore")
    from numba import config as numba_config, njit

_EPS = 1e-14
_BIG = np.iinfo(np.int64).max



def _probe(x):
    return x


def _alias_cache_dir():
    """None when this file is imported under the name its path gives (``core.points._torus_kernel``
    in a checkout, ``corner_tiles.core.points._torus_kernel`` installed); else (the tests import the
    checkout under both names) a cache directory of this name's own: numba's cache is keyed by the
    source file, and code cached under one module name does not load under the other."""
    expected = os.sep + os.path.join(*__name__.split(".")) + ".py"
    if os.path.abspath(__file__).endswith(expected):
        return None
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "__pycache__", "numba-" + __name__)


def _decorate(fn, cache, **kw):
    alias = _ALIAS_DIR if cache else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if alias is None:
            return njit(cache=cache, **kw)(fn)
        old = numba_config.CACHE_DIR
        numba_config.CACHE_DIR = alias
        try:
            return njit(cache=True, **kw)(fn)
        finally:
            numba_config.CACHE_DIR = old


def _cache_usable():
    """Whether numba can cache here (a writable __pycache__ next to this file, NUMBA_CACHE_DIR, or
    the user's cache directory); if not, the kernels compile in memory at every start."""
    if _ALIAS_DIR is not None:
        try:
            os.makedirs(_ALIAS_DIR, exist_ok=True)
        except OSError:
            return False
        if not os.access(_ALIAS_DIR, os.W_OK):
            return False
    try:
        _decorate(_probe, True)
        return True
    except (RuntimeError, OSError):
        return False


_ALIAS_DIR = _alias_cache_dir()
_CACHE = _cache_usable()
_opts = {"cache": _CACHE, "error_model": "numpy", "nogil": True}


def kernel(fn=None, **extra):
    """``numba.njit`` with this module's options (cache where possible, numpy's error model)."""
    if fn is None:
        return lambda f: kernel(f, **extra)
    return _decorate(fn, _CACHE, error_model="numpy", nogil=True, **extra)


@kernel(inline="always")
def _wrap(d):
    return d - np.rint(d)


@kernel(inline="always")
def _mod1(a):  # np.mod(a, 1.0) (numpy's npy_divmod)
    m = np.fmod(a, 1.0)
    if m != 0.0:
        if m < 0.0:
            m += 1.0
    else:
        m = 0.0
    return m


@kernel(inline="always")
def _circle(ax, ay, bx_, by_, cx_, cy_):
    """torus_dt.circumcircles for one triangle: (centre x, centre y, radius)."""
    bx, by = bx_ - ax, by_ - ay
    cx, cy = cx_ - ax, cy_ - ay
    d = 2.0 * (bx * cy - by * cx)
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    ux = (cy * b2 - by * c2) / d
    uy = (bx * c2 - cx * b2) / d
    r = math.hypot(ux, uy)
    if not np.isfinite(r):
        return ax, ay, 0.0
    return ax + ux, ay + uy, r


# a max tree over the circumradii: leaf t (at L + t, L = len(tree) // 2) is triangle t, every inner
# node the better of its children, better = larger R, the lower id among equal R; -1 = no triangle.
# Its root is the largest circle of the whole triangulation in O(1), kept up to date in O(log M)
# per changed triangle (the sequential FPO schedule's global phase asks for it at every point).
@kernel(inline="always")
def _better(R, a, b):
    if a < 0:
        return b
    if b < 0:
        return a
    if R[b] > R[a] or (R[b] == R[a] and b < a):
        return b
    return a


@kernel
def tree_build(R):
    """The max tree over ``R`` (see above)."""
    L = 1
    while L < len(R):
        L *= 2
    tree = np.full(2 * L, -1, dtype=np.intp)
    for t in range(len(R)):
        tree[L + t] = t
    for i in range(L - 1, 0, -1):
        tree[i] = _better(R, tree[2 * i], tree[2 * i + 1])
    return tree


@kernel
def tree_update(tree, R, t):
    """Triangle ``t``'s radius changed: mend its path to the root."""
    i = (len(tree) // 2 + t) // 2
    while i >= 1:
        tree[i] = _better(R, tree[2 * i], tree[2 * i + 1])
        i //= 2


@kernel
def nearest_distances(P, T, n):
    out = np.full(n, np.inf)
    for t in range(T.shape[0]):
        for k in range(3):
            a = T[t, (k + 1) % 3]
            b = T[t, (k + 2) % 3]
            if a < b:
                dx = _wrap(P[b, 0] - P[a, 0])
                dy = _wrap(P[b, 1] - P[a, 1])
                d = math.hypot(dx, dy)
                if d < out[a]:
                    out[a] = d
                if d < out[b]:
                    out[b] = d
    return out


@kernel
def _spread(x, T, n, hops):
    M = T.shape[0]
    for _ in range(hops):
        tmin = np.empty(M, dtype=np.int64)
        for t in range(M):
            a, b, c = T[t, 0], T[t, 1], T[t, 2]
            if a < 0:  # numpy's negative indexing (slots of removed vertices)
                a += n
            if b < 0:
                b += n
            if c < 0:
                c += n
            tmin[t] = min(min(x[a], x[b]), x[c])
        y = np.full(n, _BIG, dtype=np.int64)
        for k in range(3):
            for t in range(M):
                v = T[t, k]
                if v < 0:
                    v += n
                if tmin[t] < y[v]:
                    y[v] = tmin[t]
        x = y
    return x


@kernel
def _priorities(cand, n):
    """Luby's priorities: candidate i of ``cand`` gets i, every other vertex _BIG (out)."""
    pr = np.full(n, _BIG, dtype=np.int64)
    for i in range(len(cand)):
        pr[cand[i]] = i
    return pr


@kernel
def _any_live(pr):
    for v in range(len(pr)):
        if pr[v] < _BIG:
            return True
    return False


@kernel
def _independent_triangles(T, n, cand, hops, sweeps):
    pr = _priorities(cand, n)
    chosen = np.zeros(n, dtype=np.bool_)
    for sweep in range(sweeps):
        if not _any_live(pr):
            break
        sp = _spread(pr, T, n, hops)
        win = np.zeros(n, dtype=np.bool_)
        for v in range(n):
            if pr[v] < _BIG and pr[v] <= sp[v]:
                win[v] = True
                chosen[v] = True
        if sweep == sweeps - 1:
            break
        x = np.full(n, _BIG, dtype=np.int64)
        for v in range(n):
            if win[v]:
                x[v] = 0
        near = _spread(x, T, n, hops)
        for v in range(n):
            if near[v] == 0:
                pr[v] = _BIG
    return _chosen_in_order(cand, chosen)


@kernel
def _chosen_in_order(cand, chosen):
    """The entries of ``cand`` marked in ``chosen`` (indexed by vertex), in ``cand``'s order."""
    m = 0
    for i in range(len(cand)):
        if chosen[cand[i]]:
            m += 1
    out = np.empty(m, dtype=cand.dtype)
    m = 0
    for i in range(len(cand)):
        if chosen[cand[i]]:
            out[m] = cand[i]
            m += 1
    return out


@kernel
def _adjacency(T, n):
    """Vertex adjacency (CSR: start (n+1), neighbours) of a triangulation without free slots."""
    M = T.shape[0]
    cnt = np.zeros(n + 1, dtype=np.intp)
    for t in range(M):
        for k in range(3):
            cnt[T[t, k] + 1] += 1
    for v in range(n):
        cnt[v + 1] += cnt[v]
    fill = cnt[:n].copy()
    nb = np.empty(3 * M, dtype=np.intp)
    for t in range(M):
        for k in range(3):
            a = T[t, k]
            nb[fill[a]] = T[t, (k + 1) % 3]  # each directed edge a -> b once
            fill[a] += 1
    return cnt, nb


@kernel
def _spread_adj(x, start, nb, n, hops):
    """_spread over the adjacency: the minimum of x within ``hops`` edges (vertices without
    triangles get the maximum, as there)."""
    for _ in range(hops):
        y = np.full(n, _BIG, dtype=np.int64)
        for v in range(n):
            if start[v + 1] > start[v]:
                m = x[v]
                for i in range(start[v], start[v + 1]):
                    m = min(m, x[nb[i]])
                y[v] = m
        x = y
    return x


@kernel
def independent(T, n, cand, hops, sweeps):
    for t in range(T.shape[0]):
        if T[t, 0] < 0:  # free slots (between a removal and the insertion): the triangle version
            return _independent_triangles(T, n, cand, hops, sweeps)
    start, nb = _adjacency(T, n)
    pr = _priorities(cand, n)
    chosen = np.zeros(n, dtype=np.bool_)
    ring = np.empty(64, dtype=np.intp)
    for sweep in range(sweeps):
        if not _any_live(pr):
            break
        sp = _spread_adj(pr, start, nb, n, hops)
        nwin = 0
        win = np.empty(n, dtype=np.intp)
        for v in range(n):
            if pr[v] < _BIG and pr[v] <= sp[v]:
                chosen[v] = True
                win[nwin] = v
                nwin += 1
        if sweep == sweeps - 1:
            break
        # everything within `hops` edges of a winner drops out
        for q in range(nwin):
            ring[0] = win[q]
            lo, hi = 0, 1
            for _ in range(hops):
                end = hi
                for i in range(lo, end):
                    u = ring[i]
                    for j in range(start[u], start[u + 1]):
                        w = nb[j]
                        if hi == len(ring):
                            grown = np.empty(2 * hi, dtype=np.intp)
                            grown[:hi] = ring
                            ring = grown
                        ring[hi] = w
                        hi += 1
                lo = end
            for i in range(hi):
                pr[ring[i]] = _BIG
    return _chosen_in_order(cand, chosen)


@kernel
def locate(P, T, N, xy, hint, n):
    t_out = hint.copy()
    for p in range(len(xy)):
        t = t_out[p]
        done = False
        for _ in range(4 * n):
            i0, i1, i2 = T[t, 0], T[t, 1], T[t, 2]
            ax, ay = P[i0, 0], P[i0, 1]
            bx = ax + _wrap(P[i1, 0] - ax)
            by = ay + _wrap(P[i1, 1] - ay)
            cx = ax + _wrap(P[i2, 0] - ax)
            cy = ay + _wrap(P[i2, 1] - ay)
            x = ax + _wrap(xy[p, 0] - ax)
            y = ay + _wrap(xy[p, 1] - ay)
            r0x, r0y = ax - x, ay - y
            r1x, r1y = bx - x, by - y
            r2x, r2y = cx - x, cy - y
            o0 = r1x * r2y - r1y * r2x
            o1 = r2x * r0y - r2y * r0x
            o2 = r0x * r1y - r0y * r1x
            k, ok = 0, o0
            if o1 < ok:
                k, ok = 1, o1
            if o2 < ok:
                k, ok = 2, o2
            s0 = r0x * r0x + r0y * r0y
            s1 = r1x * r1x + r1y * r1y
            s2 = r2x * r2x + r2y * r2y
            scale = max(max(s0, s1), s2)
            if ok < -1e-12 * scale:
                t = N[t, k]
            else:
                done = True
                break
        if not done:
            return t_out, False
        t_out[p] = t
    return t_out, True


@kernel
def remove(P, T, N, C, R, VT, S, n):
    """TorusTriangulation.remove: returns (removed, own, near, cell, spare)."""
    return remove_with(P, T, N, C, R, VT, S, n, np.full(n, -1, dtype=np.intp), np.zeros(0, dtype=np.intp))


@kernel
def remove_with(P, T, N, C, R, VT, S, n, rowof, tree):
    """:func:`remove` with its (n,) scratch array ``rowof`` given (all -1; left all -1), so that a
    caller removing one vertex at a time does not allocate and fill it for every vertex; ``tree``:
    a max tree over ``R`` (:func:`tree_build`) kept up to date, or an empty array."""
    B = len(S)
    deg = np.zeros(B, dtype=np.intp)
    for r in range(B):
        s = S[r]
        t = VT[s]
        start = t
        while True:
            k = 0
            while T[t, k] != s:
                k += 1
            deg[r] += 1
            t = N[t, (k + 1) % 3]
            if t == start:
                break
    D = 0
    for r in range(B):
        D = max(D, deg[r])
    link = np.full((B, D), -1, dtype=np.intp)
    star = np.full((B, D), -1, dtype=np.intp)
    outer = np.full((B, D), -1, dtype=np.intp)
    for r in range(B):
        s = S[r]
        t = VT[s]
        for i in range(deg[r]):
            k = 0
            while T[t, k] != s:
                k += 1
            link[r, i] = T[t, (k + 1) % 3]
            star[r, i] = t
            outer[r, i] = N[t, k]
            t = N[t, (k + 1) % 3]
    own = np.zeros(B)
    ok = np.zeros(B, dtype=np.bool_)
    ears = np.zeros((B, max(D - 2, 1), 3), dtype=np.intp)  # link indices (u, v, w)
    ecx = np.zeros((B, max(D - 2, 1)))
    ecy = np.zeros((B, max(D - 2, 1)))
    er = np.zeros((B, max(D - 2, 1)))
    holdear = np.full(B, -1, dtype=np.intp)
    qx = np.zeros(D)
    qy = np.zeros(D)
    nxt = np.zeros(D, dtype=np.intp)
    prv = np.zeros(D, dtype=np.intp)
    alive = np.zeros(D, dtype=np.bool_)
    for r in range(B):
        d = deg[r]
        s = S[r]
        q2min = np.inf
        scale = 0.0
        for i in range(d):
            qx[i] = _wrap(P[link[r, i], 0] - P[s, 0])
            qy[i] = _wrap(P[link[r, i], 1] - P[s, 1])
            q2 = qx[i] * qx[i] + qy[i] * qy[i]
            q2min = min(q2min, q2)
            scale = max(scale, q2)
            nxt[i] = i + 1 if i + 1 < d else 0
            prv[i] = i - 1 if i > 0 else d - 1
            alive[i] = True
        own[r] = math.sqrt(q2min)
        good = d >= 3
        rem = d
        ne = 0
        while good and rem > 3:
            best = -np.inf
            bi = 0
            for i in range(d):
                if not alive[i]:
                    continue
                ux, uy = qx[prv[i]], qy[prv[i]]
                vx, vy = qx[i], qy[i]
                wx, wy = qx[nxt[i]], qy[nxt[i]]
                orient = (vx - ux) * (wy - uy) - (vy - uy) * (wx - ux)
                if not orient > _EPS * scale:
                    continue
                u2, v2, w2 = ux * ux + uy * uy, vx * vx + vy * vy, wx * wx + wy * wy
                inc = (ux * (vy * w2 - v2 * wy) - uy * (vx * w2 - v2 * wx) + u2 * (vx * wy - vy * wx))
                pw = -inc / orient
                if pw != pw:  # np.argmax takes the first NaN
                    best = pw
                    bi = i
                    break
                if pw > best:
                    best = pw
                    bi = i
            if not np.isfinite(best):
                good = False
                break
            u, w = prv[bi], nxt[bi]
            ears[r, ne, 0], ears[r, ne, 1], ears[r, ne, 2] = u, bi, w
            ne += 1
            nxt[u] = w
            prv[w] = u
            alive[bi] = False
            rem -= 1
        if not good:
            continue
        bi = 0
        while not alive[bi]:
            bi += 1
        ears[r, ne, 0], ears[r, ne, 1], ears[r, ne, 2] = prv[bi], bi, nxt[bi]
        ne += 1
        for e in range(ne):
            ax, ay = qx[ears[r, e, 0]], qy[ears[r, e, 0]]
            bx, by = qx[ears[r, e, 1]], qy[ears[r, e, 1]]
            cx, cy = qx[ears[r, e, 2]], qy[ears[r, e, 2]]
            if not (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) > _EPS * scale:
                good = False
            x, y, rad = _circle(ax, ay, bx, by, cx, cy)
            if not rad < 0.25:
                good = False
            ecx[r, e], ecy[r, e], er[r, e] = x, y, rad
            if (ax * by - ay * bx >= 0) and (bx * cy - by * cx >= 0) and (cx * ay - cy * ax >= 0):
                holdear[r] = e
        ok[r] = good
    # slots of the boundary edges in their outer triangles (before anything changes), and which
    # outer triangles are the star of another removed vertex (hops=1 batches)
    bslot = np.zeros((B, D), dtype=np.intp)
    other = np.full((B, D), -1, dtype=np.intp)
    nok = 0
    for r in range(B):
        if ok[r]:
            nok += 1
            rowof[S[r]] = r
    for r in range(B):
        if not ok[r]:
            continue
        d = deg[r]
        for i in range(d):
            o = outer[r, i]
            j = 0
            while j < 2 and N[o, j] != star[r, i]:
                j += 1
            bslot[r, i] = j
            a, b = link[r, i], link[r, (i + 1) % d]
            for k3 in range(3):
                v = T[o, k3]
                if v != a and v != b and rowof[v] >= 0 and rowof[v] != r:
                    other[r, i] = rowof[v]
    removed = np.empty(nok, dtype=S.dtype)
    own_out = np.empty(nok)
    near = np.empty(nok, dtype=np.intp)
    cell_out = np.empty(nok, dtype=np.intp)
    spare = np.empty(2 * nok, dtype=np.intp)
    m = 0
    for r in range(B):
        if ok[r]:
            d = deg[r]
            removed[m] = S[r]
            own_out[m] = own[r]
            near[m] = link[r, 0]
            cell_out[m] = star[r, holdear[r]] if holdear[r] >= 0 else 0
            spare[m] = star[r, d - 2]
            spare[nok + m] = star[r, d - 1]
            m += 1
    # commit: the new triangles of row r take star[r, :deg-2]
    for r in range(B):
        if not ok[r]:
            continue
        s = S[r]
        for e in range(deg[r] - 2):
            sl = star[r, e]
            T[sl, 0] = link[r, ears[r, e, 0]]
            T[sl, 1] = link[r, ears[r, e, 1]]
            T[sl, 2] = link[r, ears[r, e, 2]]
            C[sl, 0] = _mod1(P[s, 0] + ecx[r, e])
            C[sl, 1] = _mod1(P[s, 1] + ecy[r, e])
            R[sl] = er[r, e]
            if len(tree):
                tree_update(tree, R, sl)
    for m in range(2 * nok):
        sp = spare[m]
        T[sp, 0] = -1
        T[sp, 1] = -1
        T[sp, 2] = -1
        N[sp, 0] = -1
        N[sp, 1] = -1
        N[sp, 2] = -1
        R[sp] = -1.0
        if len(tree):
            tree_update(tree, R, sp)
    # neighbours: diagonals within the hole, boundary edges to the outer triangle (or, when that
    # was the star of another removed vertex, to that hole's new triangle)
    for r in range(B):
        if not ok[r]:
            continue
        d = deg[r]
        for e in range(d - 2):
            sl = star[r, e]
            for k in range(3):
                a = T[sl, (k + 1) % 3]
                b = T[sl, (k + 2) % 3]
                partner = -1
                for f in range(d - 2):  # a diagonal: the reverse edge in this hole
                    if f == e:
                        continue
                    s2 = star[r, f]
                    for k2 in range(3):
                        if T[s2, (k2 + 1) % 3] == b and T[s2, (k2 + 2) % 3] == a:
                            partner = s2
                    if partner >= 0:
                        break
                if partner < 0:
                    bi = 0
                    while not (link[r, bi] == a and link[r, (bi + 1) % d] == b):
                        bi += 1
                    r2 = other[r, bi]
                    if r2 >= 0:  # the neighbouring hole's new triangle with the edge b -> a
                        for f in range(deg[r2] - 2):
                            s2 = star[r2, f]
                            for k2 in range(3):
                                if T[s2, (k2 + 1) % 3] == b and T[s2, (k2 + 2) % 3] == a:
                                    partner = s2
                        N[sl, k] = partner
                    else:
                        o = outer[r, bi]
                        N[sl, k] = o
                        N[o, bslot[r, bi]] = sl
                else:
                    N[sl, k] = partner
    for r in range(B):
        if not ok[r]:
            continue
        for e in range(deg[r] - 2):
            sl = star[r, e]
            VT[T[sl, 0]] = sl
            VT[T[sl, 1]] = sl
            VT[T[sl, 2]] = sl
    for m in range(nok):
        VT[removed[m]] = -1
    for r in range(B):
        rowof[S[r]] = -1
    return removed, own_out, near, cell_out, spare


@kernel
def insert(P, T, N, C, R, VT, free, xy, seed, vid, fill, min_dist, n):
    """TorusTriangulation.insert (``xy`` already wrapped): returns (accepted mask, free slots used,
    status: 0 fine, 1 out of free slots)."""
    M = T.shape[0]
    marks = np.full((3, M), -1, dtype=np.int64)
    return insert_with(P, T, N, C, R, VT, free, xy, seed, vid, fill, min_dist, n, marks, 0, np.zeros(0, dtype=np.intp))


@kernel
def insert_with(P, T, N, C, R, VT, free, xy, seed, vid, fill, min_dist, n, marks, base, tree):
    """:func:`insert` with its scratch marks given: ``marks`` (3, M) int64, every entry below
    ``base``; candidate j stamps ``base + j``, so a caller inserting again passes ``base`` raised
    by at least ``len(xy)`` and never resets them. ``tree`` as :func:`remove_with`'s."""
    k = len(xy)
    acc = np.zeros(k, dtype=np.bool_)
    markcav, markfoot, stamp = marks[0], marks[1], marks[2]
    cav = np.empty(64, dtype=np.intp)
    md2 = min_dist * min_dist
    fptr = 0
    naccepted = 0
    for j in range(k):
        if fill and naccepted >= len(vid):
            break
        x, y = xy[j, 0], xy[j, 1]
        s = seed[j]
        if markfoot[s] == base:
            continue
        cav[0] = s
        stamp[s] = base + j
        nc = 1
        i = 0
        conflict = False
        while i < nc and not conflict:
            t = cav[i]
            i += 1
            for e in range(3):
                o = N[t, e]
                if stamp[o] == base + j:
                    continue
                dx = _wrap(x - C[o, 0])
                dy = _wrap(y - C[o, 1])
                if dx * dx + dy * dy < R[o] * R[o] * (1.0 - 1e-12):
                    if markfoot[o] == base:
                        conflict = True
                        break
                    if nc == len(cav):
                        grown = np.empty(2 * nc, dtype=np.intp)
                        grown[:nc] = cav
                        cav = grown
                    cav[nc] = o
                    nc += 1
                    stamp[o] = base + j
                elif markcav[o] == base:
                    conflict = True
                    break
        if conflict:
            continue
        cs = np.sort(cav[:nc])
        nb = 0
        bad = False
        near = np.inf
        for ci in range(nc):
            t = cs[ci]
            for e in range(3):
                o = N[t, e]
                if stamp[o] == base + j:
                    continue
                nb += 1
                a = T[t, (e + 1) % 3]
                b = T[t, (e + 2) % 3]
                rax, ray = _wrap(P[a, 0] - x), _wrap(P[a, 1] - y)
                rbx, rby = _wrap(P[b, 0] - x), _wrap(P[b, 1] - y)
                orient = rax * rby - ray * rbx
                sa = rax * rax + ray * ray
                scale = max(sa, rbx * rbx + rby * rby)
                if orient <= _EPS * scale:
                    bad = True
                near = min(near, sa)
        if nb != nc + 2:
            bad = True
        if min_dist > 0.0 and near < md2:
            bad = True
        if bad:
            continue
        # accepted: mark its footprint, then commit the fan (a, b, v) over its boundary edges
        if fptr + 2 > len(free):
            return acc, fptr, 1
        acc[j] = True
        v = vid[naccepted] if fill else vid[j]
        naccepted += 1
        slots = np.empty(nb, dtype=np.intp)
        slots[:nc] = cs
        slots[nc] = free[fptr]
        slots[nc + 1] = free[fptr + 1]
        fptr += 2
        ba = np.empty(nb, dtype=np.intp)
        bb = np.empty(nb, dtype=np.intp)
        bo = np.empty(nb, dtype=np.intp)
        bso = np.empty(nb, dtype=np.intp)
        rx = np.empty((nb, 4))
        q = 0
        for ci in range(nc):
            t = cs[ci]
            markcav[t] = base
            markfoot[t] = base
            for e in range(3):
                o = N[t, e]
                if stamp[o] == base + j:
                    continue
                markfoot[o] = base
                ba[q] = T[t, (e + 1) % 3]
                bb[q] = T[t, (e + 2) % 3]
                bo[q] = o
                so = 0
                while so < 2 and N[o, so] != t:
                    so += 1
                bso[q] = so
                rx[q, 0] = _wrap(P[ba[q], 0] - x)
                rx[q, 1] = _wrap(P[ba[q], 1] - y)
                rx[q, 2] = _wrap(P[bb[q], 0] - x)
                rx[q, 3] = _wrap(P[bb[q], 1] - y)
                q += 1
        P[v, 0] = x
        P[v, 1] = y
        for q in range(nb):
            sl = slots[q]
            T[sl, 0] = ba[q]
            T[sl, 1] = bb[q]
            T[sl, 2] = v
            N[sl, 2] = bo[q]
            N[bo[q], bso[q]] = sl
            for q2 in range(nb):
                if ba[q2] == bb[q]:
                    N[sl, 0] = slots[q2]
                if bb[q2] == ba[q]:
                    N[sl, 1] = slots[q2]
            cx, cy, rad = _circle(0.0, 0.0, rx[q, 0], rx[q, 1], rx[q, 2], rx[q, 3])
            C[sl, 0] = _mod1(x + cx)
            C[sl, 1] = _mod1(y + cy)
            R[sl] = rad
            if len(tree):
                tree_update(tree, R, sl)
        for q in range(nb):
            sl = slots[q]
            VT[T[sl, 0]] = sl
            VT[T[sl, 1]] = sl
            VT[T[sl, 2]] = sl
    return acc, fptr, 0
