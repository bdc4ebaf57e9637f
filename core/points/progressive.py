# SPDX-License-Identifier: GPL-3.0-or-later
"""Progressive ranks: an order of a point set in which every prefix is itself well spaced.

Two orders (see docs/pointtiles.md, "Progressive ranks", for the measurements):

* :func:`progressive_order`, greedy farthest-point order (Eldar et al.'s farthest point strategy):
  start from one point, then repeatedly take the point farthest from all points taken so far.
* :func:`nested_order` (the default of :func:`progressive_rank`): nested level sets for the rank
  fractions 1/8 ⊂ 1/4 ⊂ 1/2 ⊂ 1, chosen for their own spacing, then farthest-point order inside
  each level. The 1/4 set is chosen first (the largest t such that a *minimum-degree independent
  set* of the graph "closer than t" still has n/4 points, by bisection on t), the 1/8 set inside
  it the same way, the 1/2 set around it. Each level is then improved by a discrete FPO
  (:func:`_swap_refine`: a point moves to the free point farthest from the level set when that is
  farther than its nearest neighbour) which raises δ̄X and never lowers δX. On FPO sets this
  lifts δX of the 1/4 prefix from about 0.62 to 0.72 (n = 1024 and 4096).

Limits of any nested order of a near-hexagonal set (why the 1/2 and the in-between prefixes gain
little): half of the points always contain pairs of original nearest neighbours (the largest
independent set of a triangular lattice has a third of its points), so δX(1/2) ≤ (their distance)/√2
≈ 0.66-0.68 for an FPO set; a point added to a well spaced level lands in one of its holes, at
about 1/√3 of its spacing, so the prefix just above a level has δX ≈ 0.58.

Used to thin point tiles by density (keep a point iff its rank fraction is below the density);
:func:`nested_levels` also takes fixed, already ranked neighbours (core.points.tiled).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import CornerTilesError
from .measures import as_points, d_max, nearest_distances

__all__ = ["progressive_rank", "progressive_order", "nested_order", "nested_levels", "prefix_quality",
           "LEVELS"]

LEVELS = (0.125, 0.25, 0.5, 1.0)  # cumulative rank fractions of the nested level sets
_MIN_NESTED = 16  # fewer points: plain farthest-point order
_TRIES = 6  # tie-breaking orders per independent set (C = 2 tiles, 4 rank seeds: ρ = 1/4 δX 0.625 -> 0.641 on average)


def _tree(p, torus):
    return cKDTree(p, boxsize=1.0 if torus else None)


def _farthest_fill(pts, taken, allowed, count, torus, first=None, group=None, quota=None, clear=None):
    """``count`` indices of ``allowed`` points, each the farthest from ``taken`` and the ones before.

    With nothing taken the first pick is ``first`` (an index into the allowed points) or the first
    allowed point. ``group`` (an int per point) and ``quota`` (per group): take exactly
    ``quota[g]`` points of group g (then ``count`` is ``quota.sum()``). ``clear``: an upper bound
    of each point's distance (clearance to other obstacles).
    """
    if quota is not None:
        quota = np.asarray(quota, np.intp)
        count = int(quota.sum())
        left = quota.copy()
    out = np.empty(count, dtype=np.intp)
    if count <= 0:
        return out
    if taken.any():
        mind = _tree(pts[taken], torus).query(pts, k=1)[0] ** 2  # squared distances
    else:
        mind = np.full(len(pts), np.inf)
    taken_any = bool(taken.any())
    if clear is not None and np.isfinite(clear).any():
        np.minimum(mind, clear ** 2, out=mind)
        taken_any = True
    mind[~allowed | taken] = -1.0
    if quota is not None:
        mind[np.isin(group, np.flatnonzero(left <= 0))] = -1.0
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    dx, dy = np.empty_like(x), np.empty_like(y)
    for j in range(count):
        if j == 0 and not taken_any:
            ids = np.flatnonzero(mind >= 0)
            i = int(ids[0 if first is None else int(first) % len(ids)])
        else:
            i = int(np.argmax(mind))
        out[j] = i
        np.subtract(x, x[i], out=dx)
        np.subtract(y, y[i], out=dy)
        np.abs(dx, out=dx)
        np.abs(dy, out=dy)
        if torus:
            np.minimum(dx, 1.0 - dx, out=dx)
            np.minimum(dy, 1.0 - dy, out=dy)
        dx *= dx
        dy *= dy
        dx += dy
        np.minimum(mind, dx, out=mind)
        mind[i] = -1.0
        if quota is not None:
            left[group[i]] -= 1
            if left[group[i]] == 0:
                mind[group == group[i]] = -1.0
    return out


def progressive_order(points, torus: bool = True, seed: int = 0) -> np.ndarray:
    """Indices of ``points`` in farthest-point order (first taken first)."""
    pts = as_points(points, min_points=1, torus=torus)
    n = len(pts)
    first = np.random.default_rng(seed).integers(n)
    return _farthest_fill(pts, np.zeros(n, bool), np.ones(n, bool), n, torus, first)


def _independent_set(m, a, b, prio):
    """Greedy minimum-degree independent set of the graph on ``m`` vertices with edges ``a``-``b``.

    Vectorised in rounds: every active vertex whose key (degree among active vertices + prio/2,
    prio in [0, 1)) is below all its active neighbours' keys is taken; taken vertices and their
    neighbours become inactive. Returns a boolean mask.
    """
    src = np.concatenate([a, b])
    dst = np.concatenate([b, a])
    active = np.ones(m, bool)
    chosen = np.zeros(m, bool)
    while active.any():
        e = active[src] & active[dst]
        s, t = src[e], dst[e]
        key = np.bincount(s, minlength=m) + 0.5 * prio
        low = np.full(m, np.inf)
        np.minimum.at(low, s, key[t])
        sel = active & (key < low)
        chosen |= sel
        active &= ~sel
        active[t[sel[s]]] = False
    return chosen


def _spread_pool(pts, present, pool, need, scale, torus, prio, group, clear, steps=14):
    """Points of ``pool`` from which ``need[g]`` of every group g can be taken with the largest
    common spacing.

    Bisection on t: the candidates (pool points at least t from every ``present`` point) have an
    independent set (:func:`_independent_set`, tie-breaking by one of the rows of ``prio``) of the
    graph "closer than t" with ``need[g]`` points of each group g. Returns the indices of the best such
    set (possibly more points) and its t.
    """
    ids = np.flatnonzero(pool & ~present)
    need = np.asarray(need, np.intp)
    have = np.bincount(group[ids], minlength=len(need))
    if np.all(have <= need):
        return ids, 0.0
    dl = _tree(pts[present], torus).query(pts[ids], k=1)[0] if present.any() else np.full(len(ids), np.inf)
    dl = np.minimum(dl, clear[ids])
    lo, hi, best = 0.3 * scale, 1.3 * scale, ids
    found = 0.0
    for _ in range(steps):
        t = 0.5 * (lo + hi)
        cand = ids[dl >= t]
        if np.all(np.bincount(group[cand], minlength=len(need)) >= need):
            pr = _tree(pts[cand], torus).query_pairs(t, output_type="ndarray")
            for row in prio:  # a few tie-breaking orders: the first one that is large enough
                ch = _independent_set(len(cand), pr[:, 0], pr[:, 1], row[cand])
                if np.all(np.bincount(group[cand[ch]], minlength=len(need)) >= need):
                    break
            else:
                hi = t
                continue
            lo, best, found = t, cand[ch], t
            continue
        hi = t
    return best, found


def _swap_refine(pts, in_set, locked, cand, scale, torus, group, clear, passes=20):
    """Discrete FPO of the set ``in_set``: each member that is not ``locked``, worst spaced first,
    is swapped with the ``cand`` point of its ``group`` farthest from the rest of the set when that
    point is farther than the member's own nearest neighbour. δX of the set never drops, δ̄X rises.

    Distances are looked up among neighbours within 1.5 ``scale`` (capped there) and bounded by
    ``clear``.
    """
    n = len(pts)
    r = 1.5 * scale
    tree = _tree(pts, torus)
    k = int(tree.query_ball_point(pts, r, return_length=True).max())
    d, nb = tree.query(pts, k=max(k, 2), distance_upper_bound=r)
    nb, d = nb[:, 1:], d[:, 1:]  # self first; missing neighbours are index n, distance inf
    nb = np.vstack([nb, np.full((1, nb.shape[1]), n)])
    d = np.vstack([d, np.full((1, d.shape[1]), np.inf)])

    def ext(mask):
        out = np.zeros(n + 1, mask.dtype)
        out[:n] = mask
        return out

    s, cand, locked, grp = ext(in_set), ext(cand), ext(locked), ext(np.maximum(group, 0))
    cl = np.append(np.minimum(clear, r), r)
    ds = np.minimum(np.where(s[nb], d, np.inf).min(1), cl)  # distance to the nearest other member
    val = np.full((int(grp.max()) + 1, n + 1), -np.inf)  # swap-in value of a free candidate, per group

    def put(i):
        val[:, i] = -np.inf
        free = cand[i] & ~s[i]
        val[grp[i[free]], i[free]] = ds[i[free]]

    put(np.arange(n + 1))
    for _ in range(passes):
        mov = np.flatnonzero(s & ~locked)
        mov = mov[np.argsort(ds[mov], kind="stable")]
        swaps = 0
        for p in mov:
            own, gp = ds[p], grp[p]
            nbp = nb[p]
            sub = nb[nbp]
            newd = np.minimum(np.where(s[sub] & (sub != p), d[nbp], np.inf).min(1), cl[nbp])  # p removed
            g = int(np.argmax(val[gp]))
            gv = val[gp, g]
            local = np.where(val[gp, nbp] > -np.inf, newd, -np.inf)
            li = int(np.argmax(local))
            if local[li] > gv:
                g, gv = int(nbp[li]), local[li]
            if not gv > own * (1 + 1e-9):
                continue
            s[p], s[g] = False, True
            real = nbp[nbp < n]
            ds[real] = newd[nbp < n]
            ds[p], ds[g] = own, gv
            q = nb[g][nb[g] < n]
            ds[q] = np.minimum(ds[q], d[g][nb[g] < n])
            put(np.concatenate([real, q, [p, g]]))
            swaps += 1
        if swaps == 0:
            break
    return s[:n]


def nested_levels(points, torus: bool = True, seed: int = 0, fixed=None, fixed_rank=None,
                  refine: bool = True, group=None) -> np.ndarray:
    """Level of every point (0..3: rank fraction below 1/8, 1/4, 1/2, 1) of nested well spaced sets.

    Order of construction: the 1/4 set first, the 1/8 set inside it, the 1/2 set around it (see the
    module docstring); level sizes are ``round(f n)``. ``fixed`` points with ``fixed_rank``
    (fractions in [0, 1)) are neighbours that are not ranked here: a fixed point counts for the
    spacing of level f iff its rank is below f (the thinned set at f holds it). ``refine`` adds the
    discrete-FPO swap passes. ``group`` (an int >= 0 per point): the level sizes hold for every
    group on its own (``round(f n_g)`` points of group g below f), e.g. a region inside the context
    it is ranked with.
    """
    own = as_points(points, min_points=1, torus=torus)
    n = len(own)
    if fixed is not None and len(fixed):
        fp = np.asarray(fixed, float).reshape(-1, 2)
        pts = np.vstack([own, fp % 1.0 if torus else fp])
        fr = np.concatenate([np.full(n, np.inf), np.asarray(fixed_rank, float)])
    else:
        pts, fr = own, np.full(n, np.inf)
    is_own = np.arange(len(pts)) < n
    if n < _MIN_NESTED:
        return np.searchsorted(np.round(np.asarray(LEVELS) * n), np.argsort(progressive_order(own, torus, seed)),
                               side="right").astype(np.intp)
    grp = np.zeros(n, np.intp) if group is None else np.asarray(group, np.intp)
    if grp.shape != (n,) or grp.min() < 0:
        raise CornerTilesError(f"group must be one non-negative int per point (shape ({n},)).")
    grp = np.concatenate([grp, np.full(len(pts) - n, -1)])
    sizes = np.bincount(grp[:n])
    rng = np.random.default_rng(seed)
    prio = rng.random((_TRIES, len(pts)))
    # spacing scale at fraction f: the set's typical nearest-neighbour distance / sqrt(f)
    s0 = d_max(len(pts)) if torus else float(np.median(nearest_distances(pts, torus=False)))

    later = np.flatnonzero(~is_own & np.isfinite(fr))
    ltree = _tree(pts[later], torus) if len(later) else None

    def clearance(f):
        """Distance of every point to the fixed points of rank >= f, each scaled by
        sqrt(rank / f): such a point joins the thinned set at its rank, where the spacing is
        sqrt(f / rank) of the spacing at f (the criterion of core.points.tiled.greedy_ranks)."""
        out = np.full(len(pts), np.inf)
        if ltree is None:
            return out
        w = np.sqrt(np.maximum(fr[later], f) / f)
        for row, nbrs in enumerate(ltree.query_ball_point(pts, 2.0 * s0 / np.sqrt(f))):
            if nbrs:
                j = later[nbrs]
                dd = np.abs(pts[j] - pts[row])
                if torus:
                    dd = np.minimum(dd, 1.0 - dd)
                out[row] = float((np.sqrt((dd * dd).sum(1)) * w[nbrs]).min())
        return out

    def level(f, locked, pool):
        present = ~is_own & (fr < f)
        base = present | locked
        clear = clearance(f)
        need = np.round(f * sizes).astype(np.intp) - np.bincount(grp[locked & is_own], minlength=len(sizes))
        need = np.maximum(need, 0)
        cand, _t = _spread_pool(pts, base, pool, need, s0 / np.sqrt(f), torus, prio, grp, clear)
        allowed = np.zeros(len(pts), bool)
        allowed[cand] = True
        if np.any(np.bincount(grp[cand], minlength=len(sizes)) < need):  # too few spread: any pool point
            allowed = pool & ~base
        add = _farthest_fill(pts, base, allowed, 0, torus, rng.integers(1 << 30), grp, need, clear)
        member = base.copy()
        member[add] = True
        if refine:
            member = _swap_refine(pts, member, base, pool & ~locked, s0 / np.sqrt(f), torus, grp, clear)
        return member & is_own

    none = np.zeros(len(pts), bool)
    s4 = level(LEVELS[1], none, is_own)
    s8 = level(LEVELS[0], none, s4)
    s2 = level(LEVELS[2], s4, is_own)
    lv = np.full(n, 3, dtype=np.intp)
    lv[s2[:n]] = 2
    lv[s4[:n]] = 1
    lv[s8[:n]] = 0
    return lv


def nested_order(points, torus: bool = True, seed: int = 0, refine: bool = True) -> np.ndarray:
    """Indices of ``points`` level by level (:func:`nested_levels`), farthest-point order inside each."""
    pts = as_points(points, min_points=1, torus=torus)
    lv = nested_levels(pts, torus=torus, seed=seed, refine=refine)
    taken = np.zeros(len(pts), bool)
    out = []
    first = np.random.default_rng(seed).integers(len(pts))
    for k in range(len(LEVELS)):
        sel = lv == k
        out.append(_farthest_fill(pts, taken, sel, int(sel.sum()), torus, first))
        taken |= sel
    return np.concatenate(out)


def progressive_rank(points, torus: bool = True, seed: int = 0, refine: bool = True,
                     method: str = "nested") -> np.ndarray:
    """Rank of every point (0 = taken first), such that the points of rank < k are well spaced.

    ``np.argsort(ranks)`` is the progressive order: :func:`nested_order` (``method="nested"``,
    ``refine`` = its swap passes) or :func:`progressive_order` (``method="greedy"``, farthest-point
    order; ``refine`` ignored). Deterministic for a given ``seed``.
    """
    if method == "nested":
        order = nested_order(points, torus=torus, seed=seed, refine=refine)
    elif method == "greedy":
        order = progressive_order(points, torus=torus, seed=seed)
    else:
        raise CornerTilesError(f"unknown progressive order {method!r} (use 'nested' or 'greedy').")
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
