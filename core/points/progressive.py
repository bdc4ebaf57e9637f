"""Progressive ranks: an order of a point set in which every prefix is itself well spaced.

:func:`progressive_rank` uses greedy farthest-point ordering (Eldar et al.'s farthest point
strategy): start from one point, then repeatedly take the point farthest from all points taken so
far. Any prefix of the order is a set whose covering radius is at most the distance at which its
last point was taken, and whose mindist is at least that distance, so prefixes are uniform at every
size. Used to thin point tiles by density (keep a point iff its rank fraction is below the density).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import CornerTilesError
from .measures import as_points, d_max, nearest_distances

__all__ = ["progressive_rank", "progressive_order", "refined_order", "prefix_quality"]


def progressive_order(points, torus: bool = True, seed: int = 0) -> np.ndarray:
    """Indices of ``points`` in farthest-point order (first taken first)."""
    pts = as_points(points, min_points=1, torus=torus)
    n = len(pts)
    rng = np.random.default_rng(seed)
    cur = int(rng.integers(n))
    order = np.empty(n, dtype=np.intp)
    mind = np.full(n, np.inf)
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    for k in range(n):
        order[k] = cur
        dx = np.abs(x - x[cur])
        dy = np.abs(y - y[cur])
        if torus:
            np.minimum(dx, 1.0 - dx, out=dx)
            np.minimum(dy, 1.0 - dy, out=dy)
        d2 = dx * dx + dy * dy
        np.minimum(mind, d2, out=mind)
        mind[cur] = -1.0
        if k + 1 < n:
            cur = int(np.argmax(mind))
    return order


def progressive_rank(points, torus: bool = True, seed: int = 0, refine: bool = False) -> np.ndarray:
    """Rank of every point (0 = taken first), such that the points of rank < k are well spaced.

    ``np.argsort(ranks)`` is the progressive order. Deterministic for a given ``seed`` (which only
    picks the first point). ``refine=True`` improves the prefixes n/8, n/4, n/2 further with
    :func:`refined_order` (small gains, mostly at n/8).
    """
    if refine:
        order = refined_order(points, torus=torus, seed=seed)
    else:
        order = progressive_order(points, torus=torus, seed=seed)
    ranks = np.empty(len(order), dtype=np.intp)
    ranks[order] = np.arange(len(order))
    return ranks


def prefix_quality(points, ranks, fractions=(0.125, 0.25, 0.5, 1.0), torus: bool = True) -> dict:
    """δX and δ̄X (relative to d_max of the prefix size) of the prefixes ``rank < fraction·n``."""
    pts = as_points(points, torus=torus)
    ranks = np.asarray(ranks)
    if ranks.shape != (len(pts),):
        raise CornerTilesError(f"need one rank per point: {len(pts)} points, ranks of shape {ranks.shape}.")
    out = {}
    for f in fractions:
        k = int(round(f * len(pts)))
        if k < 2:
            continue
        sub = pts[ranks < k]
        nn = nearest_distances(sub, torus=torus)
        dm = d_max(len(sub))
        out[f] = {"n": len(sub), "delta_min": float(nn.min() / dm), "delta_avg": float(nn.mean() / dm)}
    return out


def _refine_level(pts, order, lo, k, torus, passes):
    """Discrete FPO on the prefix ``order[:k]``: swap its points of rank >= lo with points of rank
    >= k when that enlarges their empty circle within the prefix. Ranks < lo stay (nesting)."""
    n = len(pts)
    box = 1.0 if torus else None
    for _ in range(passes):
        pre = order[:k]
        tree = cKDTree(pts[pre], boxsize=box)
        d, j = tree.query(pts[pre], k=2)
        nn = d[:, 1]
        rest = order[k:]
        if len(rest) == 0:
            return order
        dc, jc = tree.query(pts[rest], k=2)
        # a candidate c put in place of prefix point p: its empty radius is the distance to the
        # nearest prefix point other than p
        movable = np.arange(lo, k)
        # local: candidates whose nearest prefix point is p
        val = dc[:, 1]
        owner = jc[:, 0]
        sel = owner >= lo
        cand_for = np.full(k, -1, dtype=np.intp)
        cand_val = np.full(k, -np.inf)
        if sel.any():
            ci = np.flatnonzero(sel)
            o = np.lexsort((-val[ci], owner[ci]))
            ci = ci[o]
            first = np.ones(len(ci), dtype=bool)
            first[1:] = owner[ci][1:] != owner[ci][:-1]
            ci = ci[first]
            cand_for[owner[ci]] = ci
            cand_val[owner[ci]] = val[ci]
        # global: the candidates farthest from the whole prefix go to the worst prefix points
        order_p = movable[np.argsort(nn[movable], kind="stable")]
        gl = np.argsort(-dc[:, 0], kind="stable")[: 2 * len(order_p)]
        # thin: no chosen candidate inside a better one's empty circle
        g = pts[rest[gl]]
        dd = np.abs(g[:, None, :] - g[None, :, :])
        if torus:
            dd = np.minimum(dd, 1.0 - dd)
        dd = np.sqrt((dd * dd).sum(-1))
        earlier = np.tri(len(gl), len(gl), -1, dtype=bool)
        gl = gl[~np.any(earlier & (dd < dc[gl, 0][None, :]), axis=1)][: len(order_p)]
        t = min(len(gl), len(order_p))
        better = dc[gl[:t], 0] > cand_val[order_p[:t]]
        cand_for[order_p[:t][better]] = gl[:t][better]
        cand_val[order_p[:t][better]] = dc[gl[:t][better], 0]
        go = movable[cand_val[movable] > nn[movable] * (1 + 1e-12)]
        if len(go) == 0:
            break
        # one candidate per prefix point; drop duplicates
        cands = cand_for[go]
        _, u = np.unique(cands, return_index=True)
        go, cands = go[u], cands[u]
        new_order = order.copy()
        new_order[go], new_order[k + cands] = order[k + cands], order[go]
        # exact check inside the new prefix; revert swaps whose point came too close
        while len(go):
            pre2 = new_order[:k]
            t2 = cKDTree(pts[pre2], boxsize=box)
            d2, j2 = t2.query(pts[pre2[go]], k=2)
            bad = d2[:, 1] <= nn[go]
            if not bad.any():
                break
            # of two swapped-in points too close to each other, keep the one that gains more
            where = np.full(k, -1, dtype=np.intp)
            where[go] = np.arange(len(go))
            partner = where[j2[:, 1]]
            gain = cand_val[go] - nn[go]
            mutual = bad & (partner >= 0)
            mi = np.flatnonzero(mutual)
            spare = np.zeros(len(go), dtype=bool)
            spare[mi] = bad[partner[mi]] & (gain[mi] > gain[partner[mi]])
            bad &= ~spare
            b, bc = go[bad], cands[bad]
            new_order[b], new_order[k + bc] = order[b], order[k + bc]
            go, cands = go[~bad], cands[~bad]
        if len(go) == 0:
            break
        order = new_order
    return order


def refined_order(points, torus: bool = True, seed: int = 0, min_fraction: float = 0.125,
                  passes: int = 50) -> np.ndarray:
    """Farthest-point order, then each prefix level n·min_fraction, 2·that, ... n/2 improved by a
    discrete FPO (swapping points in and out of the prefix while that enlarges their empty
    circles; earlier levels stay fixed, so prefixes remain nested)."""
    pts = as_points(points, min_points=1, torus=torus)
    n = len(pts)
    order = progressive_order(pts, torus=torus, seed=seed)
    sizes = []
    k = n // 2
    while k >= max(2, int(n * min_fraction)):
        sizes.append(k)
        k //= 2
    lo = 0
    for k in reversed(sizes):
        if k >= 4:
            order = _refine_level(pts, order, lo, k, torus, passes)
        lo = k
    return order
