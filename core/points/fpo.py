"""Farthest-point optimisation (FPO; Schlömer, Heck & Deussen, HPG 2011; digest §4.3).

The original algorithm takes the points one at a time: remove point p, find the largest empty circle
of the remaining set (the largest Delaunay circumcircle), and re-insert p at its centre if that circle
is larger than p's own empty circle (radius = distance to p's nearest neighbour). The global mindist
therefore never decreases.

scipy has no dynamic Delaunay triangulation, and a Python loop over single points would be slow, so
FPO runs here in *batches* ("rounds"): every iteration (one "full iteration" of the paper: each
movable point is taken once, in a random order fixed per iteration) is split into rounds of about
``batch · n`` points (plus the ``worst_fraction`` points with the smallest empty circles, which get
an extra chance every round). All points of a round are moved at once:

- **kNN engine** (default, no triangulation per round): for each point p of the round, the
  candidate empty circles are the circumcircles of all triples of p's k nearest neighbours
  (``neighbours``, p itself left out), each shrunk to its distance from the nearest of the k
  neighbours and kept only if it provably contains no point beyond them. That is the paper's LOCAL
  variant (the best circle in p's cavity is among these). In the GLOBAL phase (``mode``) one toroidal
  Delaunay triangulation per *iteration* gives the big empty circles; in each round their current
  radius is re-measured with the KD-tree and the largest (thinned so no chosen centre lies inside
  another chosen circle) go to the points with the smallest own circles when they beat those points'
  local best.
- **Delaunay engine** (``engine="delaunay"``): the round's points are removed and the rest is
  triangulated by scipy; circles containing none of the removed points are true holes, circles
  containing exactly one are that point's cavity. One triangulation per round: slower.

Every proposal is then checked exactly with a KD-tree over all points (fixed ones included): a moved
point must end up farther from every other point than its own old nearest-neighbour distance. When
two new points came too close, the one that gains less goes back to its old place (the old places
are at least the new circles' radii away from all new points, so going back never creates a new
violation); this repeats until no violation is left. So after every round each moved point's local
mindist grew and no distance dropped below the old global mindist: δX never decreases.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from ..errors import CornerTilesError
from .measures import as_points, d_max as _d_max

__all__ = ["fpo", "circumcircles", "empty_circles"]


def circumcircles(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Centres (k,2) and radii (k,) of the circumcircles of triangles (a, b, c)."""
    bx, by = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    cx, cy = c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]
    d = 2.0 * (bx * cy - by * cx)
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (cy * b2 - by * c2) / d
        uy = (bx * c2 - cx * b2) / d
    centre = np.stack([a[:, 0] + ux, a[:, 1] + uy], axis=1)
    radius = np.hypot(ux, uy)
    bad = ~np.isfinite(radius)
    if bad.any():
        radius[bad] = 0.0
        centre[bad] = a[bad]
    return centre, radius


def empty_circles(pts: np.ndarray, torus: bool = True):
    """Empty circles (Delaunay circumcircles) of ``pts``: ``(centres, radii)``.

    On the torus each circle is listed once, with its centre wrapped into [0,1)².
    """
    n = len(pts)
    if torus:
        margin = min(1.0, 4.0 / math.sqrt(max(n, 1)))
        while True:
            offs = np.array([(u, v) for u in (0, -1, 1) for v in (0, -1, 1)], dtype=np.float64)
            allp = (pts[None, :, :] + offs[:, None, :]).reshape(-1, 2)
            if margin < 1.0:
                keep = np.all((allp > -margin) & (allp < 1.0 + margin), axis=1)
                allp = allp[keep]
            tri = Delaunay(allp)
            s = tri.simplices
            cen, rad = circumcircles(allp[s[:, 0]], allp[s[:, 1]], allp[s[:, 2]])
            inside = np.all((cen >= 0.0) & (cen < 1.0), axis=1)
            cen, rad = cen[inside], rad[inside]
            # a circle reaching beyond the copied margin may be an artefact of the clipped hull
            if margin >= 1.0 or (len(rad) and rad.max() < margin):
                return cen, rad
            margin = 1.0
    tri = Delaunay(pts)
    s = tri.simplices
    return circumcircles(pts[s[:, 0]], pts[s[:, 1]], pts[s[:, 2]])


def _tree(pts, torus):
    if torus:
        # cKDTree's periodic mode needs coordinates strictly inside [0, boxsize)
        return cKDTree(pts, boxsize=1.0)
    return cKDTree(pts)


def _wrapdist(a: np.ndarray, b: np.ndarray, torus: bool) -> np.ndarray:
    d = np.abs(a[:, None, :] - b[None, :, :])
    if torus:
        d = np.minimum(d, 1.0 - d)
    return np.sqrt((d * d).sum(axis=-1))


def _default_allowed(torus: bool):
    if torus:
        return None

    def inside_unit_square(c):
        return np.all((c >= 0.0) & (c < 1.0), axis=1)

    return inside_unit_square


def fpo(points, *, fixed=None, allowed=None, torus: bool = True, target: float = 0.925,
        max_iterations: int = 200, seed: int = 0, progress=None, d_max: float | None = None,
        mode: str = "hybrid", batch: float = 0.125, local_radius: float = 2.5,
        hybrid_switch: float = 0.93, patience: int = 10, engine: str = "knn", neighbours: int = 6,
        worst_fraction: float = 0.02):
    """Farthest-point optimisation of ``points`` (batched, see the module docstring).

    Parameters
    ----------
    points : (n, 2) array
        The movable points. On the torus they are wrapped into [0,1)².
    fixed : (m, 2) array, optional
        Points that never move but count as neighbours everywhere (e.g. the fixed border of a tile).
    allowed : callable ``(k, 2) array -> (k,) bool``, optional
        Where movable points may be moved to; a point is never moved to a place where this is False.
        Default: anywhere on the torus, or inside the unit square [0,1)² when ``torus=False``.
    torus : bool
        True: unit torus (toroidal distances). False: the plane, no wrap-around; the fixed points give
        the context. Without fixed points the empty circles at the border of the square are bounded
        only by the square's points, so points drift towards the border: give a ring of fixed points.
    target : float
        Stop as soon as δX (global mindist of the movable points against all points, relative to
        d_max) reaches this value.
    max_iterations : int
        Upper bound on full iterations (each movable point taken once per iteration).
    seed : int
        Seed of the random order; the result is deterministic for a given seed.
    progress : callable ``(fraction) -> None``, optional
        Called after every iteration with the fraction of ``max_iterations`` done, and with 1.0 at
        the end.
    d_max : float, optional
        Normalisation of δX/δ̄X. Default ``sqrt(2 / (sqrt(3) (n + m)))``: the hexagonal spacing of the
        movable *plus fixed* points on the unit square. Give it explicitly when the fixed points
        cover more than the unit square, or the movable points less.
    mode : "hybrid" | "global" | "local"
        Which empty circles a point may move to (module docstring).
    batch : float
        Fraction of the movable points processed together in one round (0 < batch <= 1).
    local_radius : float
        Search radius of the local variant, in units of d_max.
    hybrid_switch : float
        δ̄X at which the hybrid mode switches from global to local.
    patience : int
        Stop ("converged") when δX has not grown for this many iterations.
    engine : "knn" | "delaunay"
        How empty circles are found (module docstring). ``local_radius`` only matters for
        "delaunay".
    neighbours : int
        k of the kNN engine (candidate circles from all triples of the k nearest neighbours).
    worst_fraction : float
        Fraction of the movable points with the smallest empty circles added to every round (kNN
        engine); speeds up the growth of δX.

    Returns
    -------
    points : (n, 2) array
        The optimised movable points (same order as the input; fixed points are not returned).
    info : dict
        ``iterations, rounds, moves, proposed, engine, delta_min, delta_avg, d_max, history`` (per iteration
        ``(delta_min, delta_avg)``), ``stopped`` ("target", "converged", "max_iterations",
        "nothing to move") and ``seconds``.
    """
    t0 = time.perf_counter()
    mov = as_points(points, name="points", min_points=0, torus=torus)
    if fixed is None:
        fix = np.zeros((0, 2))
    else:
        fix = as_points(fixed, name="fixed points", min_points=0, torus=torus)
    if mode not in ("hybrid", "global", "local"):
        raise CornerTilesError(f"unknown FPO mode {mode!r}; use 'hybrid', 'global' or 'local'.")
    if not 0.0 < batch <= 1.0:
        raise CornerTilesError(f"FPO batch must be in (0, 1], got {batch}.")
    if max_iterations < 0:
        raise CornerTilesError(f"max_iterations must be >= 0, got {max_iterations}.")
    n, m = len(mov), len(fix)
    total = n + m
    if total < 4:
        raise CornerTilesError(f"FPO needs at least 4 points (movable + fixed), got {total}.")
    dm = float(d_max) if d_max is not None else _d_max(total)
    if not dm > 0:
        raise CornerTilesError(f"d_max must be positive, got {d_max}.")
    allow = allowed if allowed is not None else _default_allowed(torus)
    rng = np.random.default_rng(seed)

    allp = np.vstack([mov, fix])
    tree = _tree(allp, torus)

    def own_radius(tree_, pts_):
        d, _ = tree_.query(pts_[:n], k=2)
        return d[:, 1]

    own = own_radius(tree, allp) if n else np.zeros(0)
    nnidx = tree.query(allp[:n], k=2)[1][:, 1] if n else np.zeros(0, dtype=np.intp)
    info = {"iterations": 0, "rounds": 0, "moves": 0, "proposed": 0, "d_max": dm, "history": [],
            "engine": engine}

    def finish(stopped):
        o = own_radius(_tree(allp, torus), allp) if n else np.zeros(1)
        info.update(stopped=stopped, delta_min=float(o.min() / dm), delta_avg=float(o.mean() / dm),
                    seconds=time.perf_counter() - t0)
        if progress is not None:
            progress(1.0)
        return allp[:n].copy(), info

    if n == 0:
        return finish("nothing to move")

    if engine not in ("knn", "delaunay"):
        raise CornerTilesError(f"unknown FPO engine {engine!r}; use 'knn' or 'delaunay'.")
    kk = int(min(neighbours, total - 1))
    if kk < 3:
        raise CornerTilesError(f"FPO needs at least 3 neighbours per point, got {neighbours}.")
    nrounds = max(1, int(math.ceil(1.0 / batch)))
    extra_worst = int(round(worst_fraction * n)) if n > 8 else 0
    best = own.min()
    stale = 0
    stopped = "max_iterations"
    for it in range(max_iterations):
        dmin, davg = own.min() / dm, own.mean() / dm
        if dmin >= target:
            stopped = "target"
            break
        use_global = mode == "global" or (mode == "hybrid" and davg < hybrid_switch)
        holes = None
        if engine == "knn" and use_global:
            hc, hr = empty_circles(allp, torus)
            if allow is not None and len(hc):
                ok = np.asarray(allow(hc), dtype=bool).reshape(-1)
                hc, hr = hc[ok], hr[ok]
            holes = (hc, hr, np.zeros(len(hr), dtype=bool))
        order = rng.permutation(n)
        for R in np.array_split(order, min(nrounds, n)):
            if total - len(R) < 3:
                R = R[: total - 3]
            if len(R) == 0:
                continue
            if extra_worst and engine == "knn":
                worst = np.argpartition(own, min(extra_worst, n - 1))[:extra_worst]
                R = np.union1d(R, worst)
            if engine == "knn":
                allp, own, nnidx, tree, moved = _round_knn(allp, own, nnidx, tree, R, n, torus,
                                                           allow, holes, kk, info)
            else:
                allp, own, tree, moved = _round(allp, own, tree, R, n, torus, allow, dm,
                                                use_global, local_radius)
            info["rounds"] += 1
            info["moves"] += moved
        info["iterations"] = it + 1
        info["history"].append((float(own.min() / dm), float(own.mean() / dm)))
        if progress is not None:
            progress((it + 1) / max(1, max_iterations))
        if own.min() > best * (1.0 + 1e-9):
            best = own.min()
            stale = 0
        else:
            stale += 1
            if stale >= patience:
                stopped = "converged"
                break
    else:
        if own.min() / dm >= target:
            stopped = "target"
    return finish(stopped)


def _round(allp, own, tree, R, n, torus, allow, dm, use_global, local_radius):
    """One batch: remove R, propose moves into empty circles, validate exactly. Returns new state."""
    total = len(allp)
    keep = np.ones(total, dtype=bool)
    keep[R] = False
    cen, rad = empty_circles(allp[keep], torus)
    nR = len(R)
    if len(cen) == 0:
        return allp, own, tree, 0
    # which removed points lie inside each empty circle of the reduced set?
    #   none -> a true hole (empty of every current point)
    #   one  -> part of that point's cavity: only that point may use it
    #   more -> shared by neighbouring removed points: nobody uses it
    rtree = _tree(allp[R], torus)
    ftree = _tree(np.mod(cen, 1.0) if torus else cen, torus)
    sdm = ftree.sparse_distance_matrix(rtree, float(rad.max()), output_type="ndarray")
    fi, ri = sdm["i"], sdm["j"]
    inside = sdm["v"] < rad[fi]
    fi, ri = fi[inside], ri[inside]
    count = np.bincount(fi, minlength=len(rad))
    owner = np.full(len(rad), -1, dtype=np.intp)
    excl = count[fi] == 1
    owner[fi[excl]] = ri[excl]
    usable = np.ones(len(rad), dtype=bool)
    if allow is not None:
        ok = np.asarray(allow(np.mod(cen, 1.0) if torus else cen), dtype=bool).reshape(-1)
        if ok.shape != (len(cen),):
            raise CornerTilesError("the 'allowed' callable must return one boolean per position.")
        usable &= ok
    own_R = own[R]
    # each removed point's best circle inside its own cavity (radius >= its own circle on the torus)
    loc_face = np.full(nR, -1, dtype=np.intp)
    loc_rad = np.full(nR, -np.inf)
    cav = np.flatnonzero((owner >= 0) & usable)
    if len(cav):
        o = cav[np.lexsort((-rad[cav], owner[cav]))]
        first = _firsts(owner[o])
        best = o[first]
        loc_face[owner[best]] = best
        loc_rad[owner[best]] = rad[best]
    holes = np.flatnonzero((count == 0) & usable)
    choice = loc_face.copy()
    chosen_rad = loc_rad.copy()
    if len(holes):
        if use_global:
            holes = holes[rad[holes] > own_R.min()]  # only circles that can beat someone
        if use_global and len(holes):
            k = min(len(holes), 2 * nR)
            top = holes[np.argpartition(-rad[holes], k - 1)[:k]] if k < len(holes) else holes
            top = top[np.argsort(-rad[top], kind="stable")]
            c, r = cen[top], rad[top]
            dist = _wrapdist(c, c, torus)
            earlier = np.tri(len(top), len(top), -1, dtype=bool)  # [j, i]: i < j (i larger)
            blocked = np.any(earlier & (dist < r[None, :]), axis=1)
            top = top[~blocked]
            byown = np.argsort(own_R, kind="stable")
            t = min(len(top), nR)
            pts_i = byown[:t]
            better = rad[top[:t]] > loc_rad[pts_i]
            choice[pts_i[better]] = top[:t][better]
            chosen_rad[pts_i[better]] = rad[top[:t]][better]
        elif not use_global:
            htree = _tree(np.mod(cen[holes], 1.0) if torus else cen[holes], torus)
            sd = rtree.sparse_distance_matrix(htree, local_radius * dm, output_type="ndarray")
            if len(sd):
                i, j = sd["i"], holes[sd["j"]]
                o = np.lexsort((-rad[j], i))
                i, j = i[o], j[o]
                first = _firsts(i)
                i, j = i[first], j[first]
                better = rad[j] > loc_rad[i]
                i, j = i[better], j[better]
                # one point per hole: the one that gains most
                o = np.lexsort((own_R[i] - rad[j], j))
                i, j = i[o], j[o]
                first = _firsts(j)
                i, j = i[first], j[first]
                choice[i] = j
                chosen_rad[i] = rad[j]
    go = (choice >= 0) & (chosen_rad > own_R)
    if not go.any():
        return allp, own, tree, 0
    moving = R[go]
    new_pos = cen[choice[go]]
    if torus:
        new_pos = np.mod(new_pos, 1.0)
        new_pos[new_pos >= 1.0] = 0.0
    cand = allp.copy()
    cand[moving] = new_pos
    # exact check; a point sent back to its old place is farther than their circles from every new
    # point, so reverting never creates a new violation
    gain = chosen_rad[go] - own_R[go]
    cand, moving, ctree = _settle_moves(allp, cand, moving, own, gain, torus)
    if len(moving) == 0:
        return allp, own, tree, 0
    return cand, own_radius_of(ctree, cand, n), ctree, len(moving)



def _settle_moves(allp, cand, moving, own, gain, torus):
    """Exact check of a batch of moves; send back the points that came too close to anything.

    ``cand`` holds the proposed positions (modified in place), ``moving`` the indices that moved,
    ``own`` every point's current empty-circle radius and ``gain`` each move's radius gain. Of two
    new points too close to each other only the one that gains less goes back. Returns
    ``(cand, moving, tree)`` with the moves that stand (``moving`` empty if none does).
    """
    while True:
        ctree = _tree(cand, torus)
        d, nbr = ctree.query(cand[moving], k=2)
        bad = d[:, 1] <= own[moving]
        if not bad.any():
            return cand, moving, ctree
        where = np.full(len(allp), -1, dtype=np.intp)
        where[moving] = np.arange(len(moving))
        partner = where[nbr[:, 1]]
        mutual = bad & (partner >= 0)
        spare = np.zeros(len(moving), dtype=bool)
        pm = partner[mutual]
        spare[np.flatnonzero(mutual)] = bad[pm] & (gain[np.flatnonzero(mutual)] > gain[pm])
        bad &= ~spare
        back = moving[bad]
        cand[back] = allp[back]
        moving, gain = moving[~bad], gain[~bad]
        if len(moving) == 0:
            return cand, moving, ctree


def _firsts(sorted_keys):
    """Mask of the first element of every run of equal keys in a sorted array."""
    m = np.ones(len(sorted_keys), dtype=bool)
    if len(sorted_keys) > 1:
        m[1:] = sorted_keys[1:] != sorted_keys[:-1]
    return m


def own_radius_of(tree, pts, n):
    d, _ = tree.query(pts[:n], k=2)
    return d[:, 1]


# --------------------------------------------------------------------------------------------------
# k-nearest-neighbour engine (default): no triangulation per round
# --------------------------------------------------------------------------------------------------
_TRIPLES = {}


def _triples(k):
    if k not in _TRIPLES:
        idx = np.array([(a, b, c) for a in range(k) for b in range(a + 1, k) for c in range(b + 1, k)],
                       dtype=np.intp)
        _TRIPLES[k] = (idx[:, 0], idx[:, 1], idx[:, 2])
    return _TRIPLES[k]


def _local_best(allp, tree, R, torus, allow, k, own_R=None, chunk=1024):
    """Largest empty circle near each point of R, with that point taken out.

    Candidates are the circumcentres of all triples of the point's k nearest neighbours (these
    include the Voronoi vertices of the neighbourhood, so the best local empty circle is among
    them); a candidate's radius is its distance to the nearest of the k neighbours, and it counts
    only if that circle provably holds no point beyond the k neighbours
    (``|c − p| + r <= distance to the k-th neighbour``). Candidates whose circumradius does not beat
    the point's own circle (``own_R``) are skipped. Returns ``(centres (r,2), radii (r,))``
    (radius -inf where no candidate is valid).
    """
    ta, tb, tc = _triples(k)
    out_c = allp[R].copy()
    out_r = np.full(len(R), -np.inf)
    for s in range(0, len(R), chunk):
        Rs = R[s:s + chunk]
        p = allp[Rs]
        d, idx = tree.query(p, k=k + 1)
        nb = idx[:, 1:]  # drop the point itself (the first hit)
        dk = d[:, -1]
        vec = allp[nb] - p[:, None, :]
        if torus:
            vec -= np.round(vec)
        A, B, C = vec[:, ta], vec[:, tb], vec[:, tc]
        bx, by = B[..., 0] - A[..., 0], B[..., 1] - A[..., 1]
        cx, cy = C[..., 0] - A[..., 0], C[..., 1] - A[..., 1]
        den = 2.0 * (bx * cy - by * cx)
        b2 = bx * bx + by * by
        c2 = cx * cx + cy * cy
        with np.errstate(divide="ignore", invalid="ignore"):
            ox = (cy * b2 - by * c2) / den
            oy = (bx * c2 - cx * b2) / den
            rho = np.hypot(ox, oy)
            ux = A[..., 0] + ox
            uy = A[..., 1] + oy
            dist_c = np.hypot(ux, uy)
            floor = own_R[s:s + chunk, None] if own_R is not None else 0.0
            keep = np.isfinite(rho) & (rho > floor) & (dist_c < dk[:, None])
        row, tri = np.nonzero(keep)
        if len(row) == 0:
            continue
        cxs, cys = ux[row, tri], uy[row, tri]
        v = vec[row]  # (c, k, 2)
        dx = cxs[:, None] - v[:, :, 0]
        dy = cys[:, None] - v[:, :, 1]
        f = np.sqrt((dx * dx + dy * dy).min(axis=1))
        ok = (np.hypot(cxs, cys) + f <= dk[row]) & (f > (own_R[s:s + chunk][row]
                                                      if own_R is not None else 0.0))
        if allow is not None and ok.any():
            pos = np.stack([cxs[ok] + p[row[ok], 0], cys[ok] + p[row[ok], 1]], axis=1)
            if torus:
                pos = np.mod(pos, 1.0)
            res = np.asarray(allow(pos), dtype=bool).reshape(-1)
            if res.shape != (len(pos),):
                raise CornerTilesError("the 'allowed' callable must return one boolean per position.")
            sub = np.flatnonzero(ok)
            ok[sub[~res]] = False
        row, cxs, cys, f = row[ok], cxs[ok], cys[ok], f[ok]
        if len(row) == 0:
            continue
        o = np.lexsort((-f, row))
        row, cxs, cys, f = row[o], cxs[o], cys[o], f[o]
        first = _firsts(row)
        row, cxs, cys, f = row[first], cxs[first], cys[first], f[first]
        out_r[s + row] = f
        out_c[s + row, 0] = p[row, 0] + cxs
        out_c[s + row, 1] = p[row, 1] + cys
    return out_c, out_r


def _round_knn(allp, own, nnidx, tree, R, n, torus, allow, holes, k, stats):
    """One batch of the kNN engine: local best circle per point, optionally global holes."""
    own_R = own[R]
    cen, rad = _local_best(allp, tree, R, torus, allow, k, own_R)
    if holes is not None:
        hc, hr, used = holes
        free = np.flatnonzero(~used)
        if len(free):
            m = min(len(free), 2 * len(R))
            top = free[np.argpartition(-hr[free], m - 1)[:m]] if m < len(free) else free
            # current empty radius at the stored centres (earlier rounds may have filled them)
            cur, _ = tree.query(hc[top], k=1)
            keep = cur > own_R.min()
            top, cur = top[keep], cur[keep]
            o = np.argsort(-cur, kind="stable")
            top, cur = top[o], cur[o]
            if len(top):
                dist = _wrapdist(hc[top], hc[top], torus)
                earlier = np.tri(len(top), len(top), -1, dtype=bool)
                blocked = np.any(earlier & (dist < cur[None, :]), axis=1)
                top, cur = top[~blocked], cur[~blocked]
                byown = np.argsort(own_R, kind="stable")
                t = min(len(top), len(R))
                pi = byown[:t]
                better = cur[:t] > rad[pi]
                cen[pi[better]] = hc[top[:t][better]]
                rad[pi[better]] = cur[:t][better]
                used[top[:t][better]] = True
    go = rad > own_R
    if not go.any():
        return allp, own, nnidx, tree, 0
    moving = R[go]
    new_pos = cen[go]
    if torus:
        new_pos = np.mod(new_pos, 1.0)
        new_pos[new_pos >= 1.0] = 0.0
    cand = allp.copy()
    cand[moving] = new_pos
    # exact check against everything; two new points that came too close both go back. A point
    # sent back is at least its circle's radius from every other new point (each candidate circle
    # was empty of the old positions), so reverting never creates a new violation.
    gain = rad[go] - own_R[go]
    stats["proposed"] += len(moving)
    cand, moving, ctree = _settle_moves(allp, cand, moving, own, gain, torus)
    if len(moving) == 0:
        return allp, own, nnidx, tree, 0
    own, nnidx = _update_own(cand, ctree, own, nnidx, moving, n, torus)
    return cand, own, nnidx, ctree, len(moving)


def _update_own(cand, ctree, own, nnidx, moving, n, torus):
    """Nearest-neighbour distances after ``moving`` moved, re-queried only where they can change:
    the moved points, points whose nearest neighbour moved away, and points that a new position
    came closer to than their nearest neighbour."""
    moved = np.zeros(len(cand), dtype=bool)
    moved[moving] = True
    a2 = np.flatnonzero(moved[nnidx])
    mtree = _tree(cand[moving], torus)
    sd = mtree.sparse_distance_matrix(ctree, float(own.max()), output_type="ndarray")
    j = sd["j"]
    near = (j < n) & (sd["v"] < own[np.minimum(j, n - 1)])
    aff = np.unique(np.concatenate([moving[moving < n], a2, j[near]]))
    own = own.copy()
    nnidx = nnidx.copy()
    if len(aff):
        d, i = ctree.query(cand[aff], k=2)
        own[aff] = d[:, 1]
        nnidx[aff] = i[:, 1]
    return own, nnidx

