# SPDX-License-Identifier: GPL-3.0-or-later
"""A Delaunay triangulation of points on the unit torus that is updated locally, in batches.

FPO (core/points/fpo.py) removes points and re-inserts them at the centres of the largest empty
circles. scipy only triangulates from scratch, so this module keeps its own triangulation in numpy
arrays and changes it only where points leave or arrive:

- ``T`` (M, 3) vertex ids of every triangle, counter-clockwise; ``N`` (M, 3) the triangle across the
  edge opposite each vertex (``N[t, k]`` shares the edge ``T[t, k+1] -> T[t, k+2]``); ``C``, ``R`` the
  circumcentres (wrapped into [0,1)²) and circumradii; ``VT`` one triangle per vertex. On the torus a
  triangulation of n points has exactly M = 2n triangles, so removing and re-inserting a point
  keeps every array's size: triangle slots are reused.
- Positions are stored in [0,1)²; every triangle is handled in the minimum-image convention (each
  edge is the shortest toroidal vector between its ends). That is exact as long as every
  circumradius stays below 1/4, which :class:`TorusTriangulation` checks when it is built (FPO only
  shrinks empty circles afterwards).

Batches, vectorised over all points of a batch:

- :meth:`remove` takes an independent set of vertices (no two adjacent). Each vertex's star is
  walked counter-clockwise, and its hole (the polygon of its neighbours) is re-triangulated by
  clipping ears (Devillers 2002, "On deletion in Delaunay triangulations"): among the convex ears,
  the one whose circumcircle the removed point lies least deep in (the largest, i.e. least negative,
  power of the point with respect to the circle) is a Delaunay triangle. Holes of non-adjacent
  vertices do not influence each other, so they are filled independently and glued along the edges
  they share.
- :meth:`insert` adds points by Bowyer–Watson: each point's cavity is the connected set of triangles
  whose circumcircle contains it, replaced by the fan from the point to the cavity's boundary. Two
  cavities that neither overlap nor touch (no triangle of one adjacent to a triangle of the other)
  give the same result in either order (every new circumdisk lies inside the union of the deleted
  and adjacent old circumdisks), so a batch takes, in priority order, the candidates whose
  footprints (cavity plus adjacent triangles) meet no better candidate's footprint; the others wait
  for the next batch.

With numba installed, ``TorusTriangulation(points, kernel=kernel_module("numba"))`` runs
``remove``, ``insert``, ``locate``, ``independent`` and ``nearest_distances`` compiled
(``core/points/_torus_kernel.py``) on the same arrays, with bit-identical results; the numpy methods
here are the reference implementation.

Nothing is ever rebuilt: every batch touches only the triangles of its stars and cavities (plus
one O(M) pass to find independent sets and nearest-neighbour distances, which is a few vector
operations). Numerically doubtful holes or cavities (an ear or fan triangle that is not strictly
counter-clockwise) are skipped, leaving that part of the triangulation as it was.
"""

from __future__ import annotations

import math

import numpy as np
from ..errors import CornerTilesError
from .kernels import compiled
from .measures import _wrap as wrap, delaunay, periodic_copies  # wrap: per-axis toroidal difference

__all__ = ["TorusTriangulation", "circumcircles", "kernel_module", "wrap"]

KERNEL_ENV = "CORNER_TILES_FPO_KERNEL"


def kernel_module(choice: str = "auto", small: bool = False):
    """The compiled kernels (``core/points/_torus_kernel.py``, numba) for ``choice`` ("auto",
    "numba", "numpy"; None: the numpy methods), by the rule of :mod:`core.points.kernels`, with
    ``CORNER_TILES_FPO_KERNEL``."""
    return compiled("._torus_kernel", "FPO", KERNEL_ENV, choice, small)


_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])
_EPS = 1e-14  # orientation threshold, relative to the squared edge scale


def circumcircles(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Centres (..., 2) and radii (...) of the circumcircles of triangles (a, b, c), plane
    coordinates of shape (..., 2). Degenerate (collinear) triangles get radius 0, centre a."""
    bx, by = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    cx, cy = c[..., 0] - a[..., 0], c[..., 1] - a[..., 1]
    d = 2.0 * (bx * cy - by * cx)
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (cy * b2 - by * c2) / d
        uy = (bx * c2 - cx * b2) / d
    centre = np.stack([a[..., 0] + ux, a[..., 1] + uy], axis=-1)
    radius = np.hypot(ux, uy)
    bad = ~np.isfinite(radius)
    if bad.any():
        radius[bad] = 0.0
        centre[bad] = a[bad]
    return centre, radius


def _member(sorted_keys: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Which of ``x`` are in ``sorted_keys`` (sorted ascending)."""
    if len(sorted_keys) == 0:
        return np.zeros(len(x), dtype=bool)
    pos = np.searchsorted(sorted_keys, x)
    pos[pos >= len(sorted_keys)] = 0
    return sorted_keys[pos] == x


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _periodic_triangles(P, margin=None):
    """The Delaunay triangles of the periodic set ``P + Z²``, each once, counter-clockwise, as
    vertex ids (k, 3), and their circumradii. Triangulates ``P`` with its copies in a band of width
    ``margin`` around the unit square (default ``6 / sqrt(n)``, about six spacings: 1.4n points at
    4096 instead of the 9n of all eight neighbouring copies) and keeps the copy of each triangle
    whose centroid lies in [0,1)². Such a triangle is a triangle of the periodic set when its
    circumcircle lies inside the band (every periodic point that could be inside the circle is then
    in the triangulated set); if one does not, the band is widened, up to all eight copies. Rows
    start at their lowest vertex id and are sorted, so the result does not depend on qhull's order
    nor on the band."""
    n = len(P)
    m = min(1.0, 6.0 / math.sqrt(n)) if margin is None else margin
    while True:
        allp, owner = periodic_copies(P, m)
        s = delaunay(allp).simplices.copy()
        cen = allp[s].mean(axis=1)
        keep = np.all((cen >= 0.0) & (cen < 1.0), axis=1)
        s = s[keep]
        a, b, c = allp[s[:, 0]], allp[s[:, 1]], allp[s[:, 2]]
        ccw = _cross(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]) > 0
        s[~ccw] = s[~ccw][:, [0, 2, 1]]
        cc, true_r = circumcircles(allp[s[:, 0]], allp[s[:, 1]], allp[s[:, 2]])
        inside = (np.all(cc - true_r[:, None] > -m, axis=1) & np.all(cc + true_r[:, None] < 1.0 + m, axis=1))
        if m >= 1.0 or inside.all():
            break
        m = min(1.0, 2.0 * m)
    T = owner[s]
    first = np.argmin(T, axis=1)  # rotate (keeps the orientation) to the lowest id
    T = T[np.arange(len(T))[:, None], (first[:, None] + np.arange(3)) % 3]
    order = np.lexsort((T[:, 2], T[:, 1], T[:, 0]))
    return T[order], true_r[order]


class TorusTriangulation:
    """Delaunay triangulation of ``points`` on the unit torus with batched local updates.

    ``points`` (n, 2) are wrapped into [0,1)². Raises :class:`CornerTilesError` when the set is too
    sparse or too irregular for the minimum-image convention (a circumradius of 1/4 or more), or
    degenerate (duplicate points).
    """

    def __init__(self, points, kernel=None):
        self.kernel = kernel  # the module of compiled kernels (kernel_module), or None: numpy
        P = np.mod(np.asarray(points, dtype=np.float64), 1.0)
        n = len(P)
        if P.ndim != 2 or P.shape[1] != 2 or n < 16:
            raise CornerTilesError(f"a torus triangulation needs at least 16 points (n, 2), got {P.shape}.")
        T, true_r = _periodic_triangles(P)
        if not true_r.max() < 0.25:  # the minimum-image convention below needs edges < 1/2
            raise CornerTilesError("the point set has an empty circle of radius >= 1/4; too sparse for the "
                                   "toroidal triangulation.")
        if len(T) != 2 * n:
            raise CornerTilesError(f"the torus triangulation of {n} points has {len(T)} triangles, not {2 * n}: "
                                   "duplicate points, or four or more on one circle (an exact grid); "
                                   "engine='auto' falls back to the kNN engine for such sets.")
        self.n = n
        self.P = P
        self.T = T.astype(np.intp)
        self.N = np.full_like(self.T, -1)
        self.VT = np.full(n, -1, dtype=np.intp)
        self.C = np.zeros((len(T), 2))
        self.R = np.zeros(len(T))
        self.free = np.zeros(0, dtype=np.intp)  # triangle slots left by removed vertices, for insert
        ids = np.arange(len(T))
        self._glue(ids)
        if (self.N < 0).any():
            raise CornerTilesError("the torus triangulation is not closed: duplicate points, four or more on "
                                   "one circle (an exact grid), or a set too sparse for it; engine='auto' "
                                   "falls back to the kNN engine for such sets.")
        self._geometry(ids)
        self.VT[self.T.ravel()] = np.repeat(ids, 3)

    # ------------------------------------------------------------------------------------------
    # geometry and bookkeeping
    # ------------------------------------------------------------------------------------------
    def _local(self, tri: np.ndarray):
        """Vertex positions of ``tri`` in the plane (minimum image around the first vertex)."""
        T, P = self.T[tri], self.P
        a = P[T[:, 0]]
        b = a + wrap(P[T[:, 1]] - a)
        c = a + wrap(P[T[:, 2]] - a)
        return a, b, c

    def _geometry(self, tri: np.ndarray):
        a, b, c = self._local(tri)
        cen, rad = circumcircles(a, b, c)
        self.C[tri] = np.mod(cen, 1.0)
        self.R[tri] = rad

    def _glue(self, tri: np.ndarray, outer=None):
        """Set the neighbours of the new triangles ``tri`` by matching directed edges among them;
        edges without a partner take ``outer`` (dict-like arrays: sorted keys, triangle, slot) and
        update that triangle's slot back."""
        n = self.n
        T = self.T[tri]
        a = T[:, _NEXT].ravel().astype(np.int64)  # edge of slot k runs T[k+1] -> T[k+2]
        b = T[:, _PREV].ravel().astype(np.int64)
        key = a * n + b
        rev = b * n + a
        order = np.argsort(key, kind="stable")
        sk = key[order]
        pos = np.searchsorted(sk, rev)
        pos[pos >= len(sk)] = 0
        found = sk[pos] == rev
        own_t = np.repeat(tri, 3)
        own_k = np.tile(np.arange(3), len(tri))
        partner = np.where(found, np.repeat(tri, 3)[order[pos]], -1)
        self.N[own_t, own_k] = partner
        if outer is not None and (~found).any():
            okey, otri, oslot = outer
            miss = np.flatnonzero(~found)
            p = np.searchsorted(okey, key[miss])
            p[p >= len(okey)] = 0
            ok = okey[p] == key[miss]
            if not ok.all():
                raise CornerTilesError("internal error: a hole edge has no neighbour (torus triangulation).")
            self.N[own_t[miss], own_k[miss]] = otri[p]
            self.N[otri[p], oslot[p]] = own_t[miss]

    def neighbour_slot(self, o: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Slot j with ``N[o, j] == t``."""
        return np.argmax(self.N[o] == t[:, None], axis=1)

    def edges(self):
        """Each undirected edge once: (a, b, length)."""
        T = self.T
        a = T[:, _NEXT].ravel()
        b = T[:, _PREV].ravel()
        one = a < b
        a, b = a[one], b[one]
        d = wrap(self.P[b] - self.P[a])
        return a, b, np.hypot(d[:, 0], d[:, 1])

    def nearest_distances(self, use_kernel: bool = True) -> np.ndarray:
        """Distance from every vertex to its nearest neighbour (always a Delaunay neighbour).
        ``use_kernel=False``: the numpy code even with the kernel (bit-identical; spares loading the
        kernel's compiled code where nothing else calls it)."""
        if self.kernel is not None and use_kernel:
            return self.kernel.nearest_distances(self.P, self.T, self.n)
        a, b, length = self.edges()
        out = np.full(self.n, np.inf)
        np.minimum.at(out, a, length)
        np.minimum.at(out, b, length)
        return out

    def independent(self, cand: np.ndarray, hops: int = 1, sweeps: int = 3) -> np.ndarray:
        """A set of vertices of ``cand``, no two within ``hops`` edges of each other (1: pairwise
        non-adjacent; 2: no common neighbours either), taken greedily in the order of ``cand``
        (``sweeps`` rounds of Luby's rule: a vertex earlier than every other live one near it goes
        in, then the ones near it drop out)."""
        if self.kernel is not None:
            return self.kernel.independent(self.T, self.n, np.asarray(cand, dtype=np.intp), hops, sweeps)
        big = np.iinfo(np.int64).max
        T = self.T
        pr = np.full(self.n, big, dtype=np.int64)
        pr[cand] = np.arange(len(cand))
        chosen = np.zeros(self.n, dtype=bool)

        def spread(x):  # minimum of x over everything within `hops` edges (itself included)
            for _ in range(hops):
                tmin = np.minimum(np.minimum(x[T[:, 0]], x[T[:, 1]]), x[T[:, 2]])
                x = np.full(self.n, big, dtype=np.int64)
                for k in range(3):
                    np.minimum.at(x, T[:, k], tmin)
            return x

        for sweep in range(sweeps):
            live = pr < big
            if not live.any():
                break
            win = live & (pr <= spread(pr))
            chosen |= win
            if sweep == sweeps - 1:
                break
            near = spread(np.where(win, 0, big).astype(np.int64)) == 0
            pr[near] = big
        return cand[chosen[cand]]

    # ------------------------------------------------------------------------------------------
    # stars
    # ------------------------------------------------------------------------------------------
    def stars(self, S: np.ndarray):
        """Counter-clockwise stars of the vertices ``S``: (degree (B,), link (B,D), star (B,D),
        outer (B,D)); unused entries are -1. ``star[b, i]`` is the triangle (S[b], link[i], link[i+1]);
        ``outer[b, i]`` the triangle across its edge link[i] -> link[i+1]."""
        B = len(S)
        T, N = self.T, self.N
        t = self.VT[S].copy()
        start = t.copy()
        cap = 16
        link = np.full((B, cap), -1, dtype=np.intp)
        star = np.full((B, cap), -1, dtype=np.intp)
        outer = np.full((B, cap), -1, dtype=np.intp)
        deg = np.zeros(B, dtype=np.intp)
        act = np.arange(B)
        step = 0
        while len(act):
            if step == cap:
                grow = np.full((B, cap), -1, dtype=np.intp)
                link, star, outer = (np.hstack([x, grow]) for x in (link, star, outer))
                cap *= 2
            tt = t[act]
            Tt = T[tt]
            k = np.argmax(Tt == S[act, None], axis=1)
            link[act, step] = Tt[np.arange(len(act)), _NEXT[k]]
            star[act, step] = tt
            outer[act, step] = N[tt, k]
            nxt = N[tt, _NEXT[k]]
            t[act] = nxt
            deg[act] += 1
            act = act[nxt != start[act]]
            step += 1
        D = int(deg.max()) if B else 0
        return deg, link[:, :D], star[:, :D], outer[:, :D]

    # ------------------------------------------------------------------------------------------
    # removal
    # ------------------------------------------------------------------------------------------
    def remove(self, S: np.ndarray):
        """Remove the vertices ``S`` (pairwise non-adjacent) and fill their holes with Delaunay
        triangles. Returns ``(removed, info)``: the ids actually removed (holes that could not be
        filled robustly are left alone) and per removed vertex ``own`` (its old nearest-neighbour
        distance), ``old`` (its old position), ``near`` (one of its old neighbours) and ``new_tris``
        (list of its new triangles' ids). The removed vertices' slots (2 triangles each) go to
        :attr:`free`."""
        S = np.asarray(S, dtype=np.intp)
        if self.kernel is not None:
            removed, own, near, cell, spare = self.kernel.remove(self.P, self.T, self.N, self.C, self.R,
                                                                 self.VT, S, self.n)
            self.free = np.concatenate([self.free, spare])
            return removed, {"own": own, "old": self.P[removed].copy(), "near": near, "cell": cell}
        deg, link, star, outer = self.stars(S)
        B, D = link.shape
        valid = link >= 0
        Q = wrap(self.P[np.where(valid, link, 0)] - self.P[S][:, None, :])  # link relative to p
        Q[~valid] = 0.0
        qx, qy = Q[..., 0], Q[..., 1]
        fx, fy = qx.ravel(), qy.ravel()
        q2 = qx * qx + qy * qy
        own = np.sqrt(np.where(valid, q2, np.inf).min(axis=1))
        scale = np.where(valid, q2, 0.0).max(axis=1)
        col = np.arange(D)
        nxt = np.where(col[None, :] + 1 < deg[:, None], col[None, :] + 1, 0)
        prv = np.where(col[None, :] > 0, col[None, :] - 1, deg[:, None] - 1)
        alive = valid.copy()
        rem = deg.copy()
        rows = np.arange(B)
        ok = deg >= 3
        ears = []  # (row, u, v, w) link indices
        for _ in range(int(deg.max()) - 3):
            work = rows[(rem > 3) & ok]
            if len(work) == 0:
                break
            pv, nv = prv[work], nxt[work]
            base = (work * D)[:, None]
            ux, uy = fx[base + pv], fy[base + pv]
            vx, vy = qx[work], qy[work]
            wx, wy = fx[base + nv], fy[base + nv]
            orient = _cross(vx - ux, vy - uy, wx - ux, wy - uy)
            # power of the removed point (the origin) with respect to the circle (u, v, w):
            # -incircle(u, v, w, 0) / orient, with incircle the lifted 3x3 determinant.
            u2, v2, w2 = ux * ux + uy * uy, vx * vx + vy * vy, wx * wx + wy * wy
            inc = (ux * (vy * w2 - v2 * wy) - uy * (vx * w2 - v2 * wx) + u2 * (vx * wy - vy * wx))
            convex = alive[work] & (orient > _EPS * scale[work, None])
            with np.errstate(divide="ignore", invalid="ignore"):
                power = np.where(convex, -inc / orient, -np.inf)
            i = np.argmax(power, axis=1)
            r = np.arange(len(work))
            stuck = ~np.isfinite(power[r, i])
            ok[work[stuck]] = False
            work, i, pv, nv, r = work[~stuck], i[~stuck], pv[~stuck], nv[~stuck], r[~stuck]
            u, w = pv[r, i], nv[r, i]
            ears.append(np.stack([work, u, i, w], axis=1))
            nxt[work, u] = w
            prv[work, w] = u
            alive[work, i] = False
            rem[work] -= 1
        # the last triangle of each hole: any alive vertex and its two neighbours
        last_rows = rows[ok]
        i = np.argmax(alive[last_rows], axis=1)
        u, w = prv[last_rows, i], nxt[last_rows, i]
        ears.append(np.stack([last_rows, u, i, w], axis=1))
        E = np.concatenate(ears) if ears else np.zeros((0, 4), dtype=np.intp)
        ex = qx[E[:, 0]]
        ey = qy[E[:, 0]]
        ax_, ay_ = ex[np.arange(len(E)), E[:, 1]], ey[np.arange(len(E)), E[:, 1]]
        bx_, by_ = ex[np.arange(len(E)), E[:, 2]], ey[np.arange(len(E)), E[:, 2]]
        cx_, cy_ = ex[np.arange(len(E)), E[:, 3]], ey[np.arange(len(E)), E[:, 3]]
        good = _cross(bx_ - ax_, by_ - ay_, cx_ - ax_, cy_ - ay_) > _EPS * scale[E[:, 0]]
        ec, er = circumcircles(np.stack([ax_, ay_], 1), np.stack([bx_, by_], 1), np.stack([cx_, cy_], 1))
        good &= er < 0.25  # keep the minimum-image convention valid (very sparse sets only)
        # the new triangle holding the removed point's place (the origin of these coordinates)
        holds = ((_cross(ax_, ay_, bx_, by_) >= 0) & (_cross(bx_, by_, cx_, cy_) >= 0)
                 & (_cross(cx_, cy_, ax_, ay_) >= 0))
        bad_rows = np.unique(E[~good, 0])
        ok[bad_rows] = False
        keep = ok[E[:, 0]]
        E, ec, er, holds = E[keep], ec[keep], er[keep], holds[keep]
        # commit: new triangles take the first deg-2 star slots of their hole
        rows_ok = rows[ok]
        if len(rows_ok) == 0:
            return S[:0], {"own": np.zeros(0), "old": np.zeros((0, 2)), "near": S[:0], "cell": S[:0]}
        order = np.argsort(E[:, 0], kind="stable")
        E, ec, er, holds = E[order], ec[order], er[order], holds[order]
        cnt = deg[rows_ok] - 2
        first = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        j = np.arange(len(E)) - np.repeat(first, cnt)
        slot = star[E[:, 0], j]
        newT = np.stack([link[E[:, 0], E[:, 1]], link[E[:, 0], E[:, 2]], link[E[:, 0], E[:, 3]]], axis=1)
        # boundary edges of the kept holes: link[i] -> link[i+1] faces outer[i]
        bmask = valid[rows_ok]
        br, bi = np.nonzero(bmask)
        brow = rows_ok[br]
        bnext = np.where(bi + 1 < deg[brow], bi + 1, 0)
        bkey = link[brow, bi].astype(np.int64) * self.n + link[brow, bnext]
        btri = outer[brow, bi]
        bslot = self.neighbour_slot(btri, star[brow, bi])
        order = np.argsort(bkey)
        spare = np.concatenate([star[rows_ok, deg[rows_ok] - 2], star[rows_ok, deg[rows_ok] - 1]])
        self.T[slot] = newT
        self.T[spare] = -1
        self._glue(slot, (bkey[order], btri[order], bslot[order]))
        self.N[spare] = -1
        self.C[slot] = np.mod(self.P[S[E[:, 0]]] + ec, 1.0)  # circles computed above, around p
        self.R[slot] = er
        self.R[spare] = -1.0
        self.VT[newT.ravel()] = np.repeat(slot, 3)
        removed = S[rows_ok]
        self.VT[removed] = -1
        self.free = np.concatenate([self.free, spare])
        cell = np.zeros(len(S), dtype=np.intp)
        cell[E[holds, 0]] = slot[holds]
        info = {"own": own[rows_ok], "old": self.P[removed].copy(), "near": link[rows_ok, 0],
                "cell": cell[rows_ok]}
        return removed, info

    # ------------------------------------------------------------------------------------------
    # insertion
    # ------------------------------------------------------------------------------------------
    def locate(self, xy: np.ndarray, hint: np.ndarray) -> np.ndarray:
        """The triangles containing the points ``xy``: visibility walks from the triangles ``hint``
        (which should lie within a few triangles of the points)."""
        if self.kernel is not None:
            t, ok = self.kernel.locate(self.P, self.T, self.N, np.ascontiguousarray(xy, dtype=np.float64),
                                       np.asarray(hint, dtype=np.intp), self.n)
            if not ok:
                raise CornerTilesError("internal error: point location did not terminate (torus "
                                       "triangulation).")
            return t
        t = np.asarray(hint, dtype=np.intp).copy()
        act = np.arange(len(xy))
        for _ in range(4 * self.n):
            if len(act) == 0:
                return t
            tt = t[act]
            a, b, c = self._local(tt)
            x = a + wrap(xy[act] - a)
            rel = [a - x, b - x, c - x]
            o = np.stack([_cross(rel[(k + 1) % 3][:, 0], rel[(k + 1) % 3][:, 1],
                                 rel[(k + 2) % 3][:, 0], rel[(k + 2) % 3][:, 1]) for k in range(3)], 1)
            k = np.argmin(o, axis=1)
            # points on an edge (or at a vertex) are inside: the two triangles' rounding differs
            scale = np.maximum.reduce([(r * r).sum(1) for r in rel])
            out = o[np.arange(len(act)), k] < -1e-12 * scale
            t[act[out]] = self.N[tt[out], k[out]]
            act = act[out]
        raise CornerTilesError("internal error: point location did not terminate (torus triangulation).")

    def insert(self, xy: np.ndarray, seed: np.ndarray, vid: np.ndarray, fill: bool = False,
               min_dist: float = 0.0) -> np.ndarray:
        """Insert points ``xy`` (k,2), each starting its cavity search from the triangle ``seed``
        whose circumcircle contains it. Candidates are taken in the given order (first = highest
        priority); returns the mask of those inserted (the others conflict with a better one, or
        their cavity is numerically doubtful). ``vid`` are free (removed) vertex ids: one per
        candidate, or with ``fill=True`` a pool handed to the accepted candidates in order (at
        most ``len(vid)`` are inserted). Candidates that would end up closer than ``min_dist`` to
        their nearest neighbour (always one of their cavity's boundary vertices) are refused."""
        xy = np.mod(np.asarray(xy, dtype=np.float64), 1.0)
        k = len(xy)
        if k == 0:
            return np.zeros(0, dtype=bool)
        if self.kernel is not None:
            acc, used, status = self.kernel.insert(
                self.P, self.T, self.N, self.C, self.R, self.VT, self.free, xy,
                np.asarray(seed, dtype=np.intp), np.asarray(vid, dtype=np.intp), bool(fill),
                float(min_dist), self.n)
            if status:
                raise CornerTilesError("internal error: no free triangle slots (torus triangulation).")
            self.free = self.free[used:]
            return acc
        M = len(self.T)
        C, R, N, T = self.C, self.R, self.N, self.T
        # --- cavities by breadth-first search over triangles whose circumcircle contains the point
        cand = np.arange(k)
        tri = np.asarray(seed, dtype=np.intp)
        keys = cand.astype(np.int64) * M + tri
        fc, ft = cand, tri
        while len(fc):
            nc = np.repeat(fc, 3)
            nt = N[ft].ravel()
            d = wrap(xy[nc] - C[nt])
            inside = d[:, 0] ** 2 + d[:, 1] ** 2 < R[nt] ** 2 * (1.0 - 1e-12)
            nc, nt = nc[inside], nt[inside]
            nk = np.unique(nc.astype(np.int64) * M + nt)
            nk = nk[~_member(keys, nk)]
            keys = np.sort(np.concatenate([keys, nk]))
            fc, ft = nk // M, nk % M
        cc, ct = keys // M, keys % M  # cavity pairs, sorted by candidate
        # --- boundary: edges of cavity triangles whose neighbour is not in the same cavity
        bc = np.repeat(cc, 3)
        bt = np.repeat(ct, 3)
        bk = np.tile(np.arange(3), len(ct))
        bo = N[bt, bk]
        inside = _member(keys, bc.astype(np.int64) * M + bo)
        bc, bt, bk, bo = bc[~inside], bt[~inside], bk[~inside], bo[~inside]
        ba, bb = T[bt, _NEXT[bk]], T[bt, _PREV[bk]]
        ra = wrap(self.P[ba] - xy[bc])
        rb = wrap(self.P[bb] - xy[bc])
        orient = _cross(ra[:, 0], ra[:, 1], rb[:, 0], rb[:, 1])
        scale = np.maximum((ra * ra).sum(1), (rb * rb).sum(1))
        bad = np.zeros(k, dtype=bool)
        bad[bc[orient <= _EPS * scale]] = True
        ncav = np.bincount(cc, minlength=k)
        nbnd = np.bincount(bc, minlength=k)
        bad |= nbnd != ncav + 2  # not a disk
        if min_dist > 0.0:
            near = np.full(k, np.inf)
            np.minimum.at(near, bc, (ra * ra).sum(1))
            bad |= near < min_dist * min_dist
        # --- conflicts: a better candidate's cavity meets this one's footprint (cavity + adjacent
        # triangles) or the other way round; sharing only adjacent triangles is fine
        # (greedy in priority order: rounds of "no better live rival", then the rivals of the
        # winners drop out)
        acc = np.zeros(k, dtype=bool)
        live = ~bad
        while live.any():
            lc, lb = live[cc], live[bc]
            cav_mark = np.full(M, k, dtype=np.intp)
            np.minimum.at(cav_mark, ct[lc], cc[lc])
            foot_mark = cav_mark.copy()
            np.minimum.at(foot_mark, bo[lb], bc[lb])
            lose = np.zeros(k, dtype=bool)
            lose[cc[lc & (foot_mark[ct] < cc)]] = True
            lose[bc[lb & (cav_mark[bo] < bc)]] = True
            win = live & ~lose
            acc |= win
            # drop everything touching a winner
            wc, wb = win[cc], win[bc]
            cav_w = np.zeros(M, dtype=bool)
            cav_w[ct[wc]] = True
            foot_w = cav_w.copy()
            foot_w[bo[wb]] = True
            hit = np.zeros(k, dtype=bool)
            hit[cc[foot_w[ct]]] = True
            hit[bc[cav_w[bo]]] = True
            live &= ~hit & ~win
        vid = np.asarray(vid, dtype=np.intp)
        if fill:
            take = np.flatnonzero(acc)[:len(vid)]
            acc = np.zeros(k, dtype=bool)
            acc[take] = True
            pool, vid = vid, np.full(k, -1, dtype=np.intp)
            vid[take] = pool[:len(take)]
        if not acc.any():
            return acc
        # --- commit: fan triangles (a, b, v) over the boundary edges a -> b
        sel = acc[bc]
        bc, ba, bb, bo, bt = bc[sel], ba[sel], bb[sel], bo[sel], bt[sel]
        fra, frb = ra[sel], rb[sel]
        slot_o = self.neighbour_slot(bo, bt)
        csel = acc[cc]
        cav_c, cav_t = cc[csel], ct[csel]
        need = len(bc) - len(cav_t)  # two per accepted candidate
        if need > len(self.free):
            raise CornerTilesError("internal error: no free triangle slots (torus triangulation).")
        slots = np.concatenate([cav_t, self.free[:need]])
        self.free = self.free[need:]
        # order the slots by candidate so each candidate's fan gets its own
        owners = np.concatenate([cav_c, np.repeat(np.flatnonzero(acc), 2)])
        slots = slots[np.argsort(owners, kind="stable")]
        order = np.argsort(bc, kind="stable")
        bc, ba, bb, bo, slot_o = bc[order], ba[order], bb[order], bo[order], slot_o[order]
        fra, frb = fra[order], frb[order]
        v = vid[bc]
        self.T[slots] = np.stack([ba, bb, v], axis=1)
        self.P[vid[acc]] = xy[acc]
        # neighbours: slot 2 faces the old outer triangle; slot 0 (edge b -> v) meets the fan
        # triangle starting at b, slot 1 (edge v -> a) the one ending at a.
        self.N[slots, 2] = bo
        self.N[bo, slot_o] = slots
        key_first = bc.astype(np.int64) * self.n + ba
        srt = np.argsort(key_first)
        p0 = np.searchsorted(key_first[srt], bc.astype(np.int64) * self.n + bb)
        self.N[slots, 0] = slots[srt[p0]]
        key_second = bc.astype(np.int64) * self.n + bb
        srt2 = np.argsort(key_second)
        p1 = np.searchsorted(key_second[srt2], bc.astype(np.int64) * self.n + ba)
        self.N[slots, 1] = slots[srt2[p1]]
        # circumcircles of the fans (a, b, v), around the new point (ra, rb computed above)
        zero = np.zeros_like(fra)
        cen, rad = circumcircles(zero, fra, frb)
        self.C[slots] = np.mod(xy[bc] + cen, 1.0)
        self.R[slots] = rad
        self.VT[self.T[slots].ravel()] = np.repeat(slots, 3)
        return acc

    def check(self):
        """Consistency of the arrays (for tests): neighbours symmetric, edges matching, CCW."""
        live = np.flatnonzero(self.T[:, 0] >= 0)
        T, N = self.T[live], self.N[live]
        assert (N >= 0).all()
        for k in range(3):
            o = N[:, k]
            back = np.argmax(self.N[o] == live[:, None], axis=1)
            assert (self.N[o, back] == live).all()
            assert (self.T[o, _NEXT[back]] == T[:, _PREV[k]]).all()
            assert (self.T[o, _PREV[back]] == T[:, _NEXT[k]]).all()
        a, b, c = self._local(live)
        assert (_cross(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]) > 0).all()
        used = np.flatnonzero(self.VT >= 0)
        assert (np.any(self.T[self.VT[used]] == used[:, None], axis=1)).all()
