"""Progressive ranks: an order of a point set in which every prefix is itself well spaced.

:func:`progressive_rank` uses greedy farthest-point ordering (Eldar et al.'s farthest point
strategy): start from one point, then repeatedly take the point farthest from all points taken so
far. Any prefix of the order is a set whose covering radius is at most the distance at which its
last point was taken, and whose mindist is at least that distance, so prefixes are uniform at every
size. Used to thin point tiles by density (keep a point iff its rank fraction is below the density).
"""

from __future__ import annotations

import numpy as np

from ..errors import CornerTilesError
from .measures import as_points, d_max, nearest_distances

__all__ = ["progressive_rank", "progressive_order", "prefix_quality"]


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


def progressive_rank(points, torus: bool = True, seed: int = 0) -> np.ndarray:
    """Rank of every point (0 = taken first), such that the points of rank < k are well spaced.

    ``np.argsort(ranks)`` is the progressive order. Deterministic for a given ``seed`` (which only
    picks the first point).
    """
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
