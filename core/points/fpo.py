# SPDX-License-Identifier: GPL-3.0-or-later
"""Farthest-point optimisation (FPO; Schlömer, Heck & Deussen, HPG 2011; digest §4.3).

The algorithm takes the points one at a time: remove point p, find the largest empty circle of the
remaining set (the largest Delaunay circumcircle), and re-insert p at its centre if that circle is
larger than p's own empty circle (radius = distance to p's nearest neighbour). The global mindist
therefore never decreases. One "iteration" takes every movable point once, in a random order.

Two engines:

- **dynamic** (default on the torus): one toroidal Delaunay triangulation
  (:class:`core.points.torus_dt.TorusTriangulation`), updated locally and never rebuilt. Two
  schedules (``schedule``). *Sequential* (the default with the compiled kernel): the reference
  algorithm's loop, one point at a time, each iteration in decreasing order of the points' empty
  circles; the whole iteration is one compiled call. *Batched* (the default for numpy, where a
  Python step per point would cost about 1.5 ms): points are taken in batches ("rounds") of the
  iteration's order: a batch is a set of points no two of which are within two Delaunay edges of
  each other (so their holes neither overlap nor touch), removed together (each hole re-triangulated
  on its own) and re-inserted together by Bowyer–Watson. Each removed point goes to the largest
  empty circle around its old place (the triangles within two steps), or stays where it was when
  that circle is not larger than its own; in the global phase the points with the smallest such
  circles are offered the largest circles of the whole set instead (largest circle to the worst
  point). Insertions whose cavities would interact wait for the next pass of the round; none may
  come closer to a point than the global mindist at the start of the iteration, so δX never
  decreases. Points that could not join a batch because a neighbour went first stay at the front of
  the queue. ``kernel``: with numba installed the triangulation updates and the re-insertion passes
  run compiled (``core/points/_torus_kernel.py``, ``_fpo_kernel.py``), with bit-identical results
  (docs/points.md).
- **kNN** (the plane, ``torus=False``, used for tile windows with a fixed ring of points; also
  available on the torus): for each point p of a batch, the candidate empty circles are the
  circumcircles of all triples of p's k nearest neighbours (``neighbours``, p itself left out), each
  shrunk to its distance from the nearest of the k neighbours and kept only if it provably contains
  no point beyond them (the paper's LOCAL variant: the best circle in p's cavity is among these). In
  the GLOBAL phase (``mode``) one Delaunay triangulation per *iteration* gives the big empty circles;
  in each round their current radius is re-measured with the KD-tree and the largest (thinned so no
  chosen centre lies inside another chosen circle) go to the points with the smallest own circles
  when they beat those points' local best. Every proposal is then checked exactly with a KD-tree
  over all points: a moved point must end up farther from every other point than its own old
  nearest-neighbour distance; when two new points came too close, the one that gains less goes back
  (the old places are at least the new circles' radii away from all new points, so going back never
  creates a new violation). δX never decreases either.

``mode``: "global" (the paper's algorithm), "local" (a point only moves within its own
neighbourhood), "hybrid" (global until δ̄X reaches ``hybrid_switch``, then local; the default).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from ..errors import CornerTilesError
from .kernels import CHOICES
from .measures import as_points, d_max as _d_max
from .torus_dt import TorusTriangulation, circumcircles, kernel_module, wrap

__all__ = ["fpo", "circumcircles", "empty_circles"]

# kernel="auto" compiles only from this many points (movable + fixed) on: below it, importing numba
# and loading the cached kernels (about 0.5 s of CPU) costs more than the numpy loop
AUTO_KERNEL_MIN_POINTS = 256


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
            try:
                tri = Delaunay(allp)
            except QhullError:  # the clipped copies are degenerate (one point or one line)
                if margin >= 1.0:
                    raise CornerTilesError("cannot triangulate the points (all identical?).") from None
                margin = 1.0
                continue
            s = tri.simplices
            cen, rad = circumcircles(allp[s[:, 0]], allp[s[:, 1]], allp[s[:, 2]])
            inside = np.all((cen >= 0.0) & (cen < 1.0), axis=1)
            cen, rad = cen[inside], rad[inside]
            # a circle reaching beyond the copied margin may be an artefact of the clipped hull
            if margin >= 1.0 or (len(rad) and rad.max() < margin):
                return cen, rad
            margin = 1.0
    try:
        tri = Delaunay(pts)
    except QhullError:
        raise CornerTilesError("cannot triangulate the points: they are all identical or on one line.") from None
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


def _allowed_mask(allow, pos: np.ndarray) -> np.ndarray:
    """``allow(pos)`` as one boolean per position, or a :class:`CornerTilesError`."""
    res = np.asarray(allow(pos), dtype=bool).reshape(-1)
    if res.shape != (len(pos),):
        raise CornerTilesError("the 'allowed' callable must return one boolean per position.")
    return res


def _default_allowed(torus: bool):
    if torus:
        return None

    def inside_unit_square(c):
        return np.all((c >= 0.0) & (c < 1.0), axis=1)

    return inside_unit_square


def fpo(points, *, fixed=None, allowed=None, torus: bool = True, target: float = 0.925,
        max_iterations: int | None = None, seed: int = 0, progress=None, d_max: float | None = None,
        mode: str = "hybrid", batch: float | None = None,
        hybrid_switch: float = 0.93, patience: int = 10, engine: str = "auto", neighbours: int = 6,
        worst_fraction: float = 0.02, kernel: str = "auto", schedule: str = "auto"):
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
    max_iterations : int, optional
        Upper bound on full iterations (each movable point taken once per iteration). Default None:
        no bound; the target (or ``patience``) ends the run. A bound that ends it first gives
        ``stopped == "max_iterations"``.
    seed : int
        Seed of the random order of the batched schedule and the kNN engine; the result is
        deterministic for a given seed (the sequential schedule's order comes from the points).
    progress : callable ``(fraction) -> None``, optional
        Called after every iteration with the fraction done (of ``max_iterations``; without a bound,
        δX / ``target``), and with 1.0 at the end.
    d_max : float, optional
        Normalisation of δX/δ̄X. Default ``sqrt(2 / (sqrt(3) (n + m)))``: the hexagonal spacing of the
        movable *plus fixed* points on the unit square. Give it explicitly when the fixed points
        cover more than the unit square, or the movable points less.
    mode : "hybrid" | "global" | "local"
        Which empty circles a point may move to (module docstring).
    batch : float, optional
        Fraction of the movable points offered to one round (0 < batch <= 1). Default: 1 for the
        dynamic engine (a round takes every point of the queue that fits, see the module docstring),
        1/8 for the kNN engine.
    hybrid_switch : float
        δ̄X at which the hybrid mode switches from global to local.
    patience : int
        Stop ("converged") when δX has not grown for this many iterations.
    engine : "auto" | "dynamic" | "knn"
        How empty circles are found (module docstring). "auto": dynamic on the torus (unless the set
        is too sparse for it: fewer than 16 points, or an empty circle of radius >= 1/4), kNN in the
        plane.
    kernel : "auto" | "numba" | "numpy"
        How the dynamic engine's triangulation updates run: "numba" compiles them
        (``core/points/_torus_kernel.py``; needs the optional numba, ``pip install .[fast]``),
        "numpy" runs the numpy methods of :class:`~core.points.torus_dt.TorusTriangulation` (the
        reference implementation). Both give bit-identical results; numba is several times faster.
        "auto": numba when it can be imported and the set has at least ``AUTO_KERNEL_MIN_POINTS``
        (256) points, else numpy; the environment variable ``CORNER_TILES_FPO_KERNEL=numpy|numba``
        overrides "auto". Ignored by the kNN engine.
    schedule : "auto" | "sequential" | "batched"
        How the dynamic engine takes the points of an iteration. "sequential": one at a time (the
        reference algorithm's loop), every iteration in decreasing order of the points' empty
        circles (ties by index; measured to need fewer iterations than a random order, and it does
        not depend on ``seed``): remove the point, re-insert it at the largest empty circle (global
        phase: of the whole set; local phase: around its old place) or where it was. "batched": in
        rounds of points at least three edges apart (module docstring), which numpy needs to run
        fast. "auto": sequential when the compiled kernel runs, no ``allowed`` region is given and
        at least ``AUTO_KERNEL_MIN_POINTS`` (256) points move, else batched. (On small sets every
        variant sometimes stalls below the target, the sequential one most: of 40 random sets of
        64 / 128 points, sequential 9 / 8, batched 5 / 5, the C++ reference 4 / 3; from 256 points
        on none of 90 sets (256 and 512 points) did.) Both kernels give bit-identical points for
        the same schedule; ``info["schedule"]`` says which ran. Ignored by the kNN engine.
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
        ``iterations, rounds, passes, moves, proposed, engine, delta_min, delta_avg, d_max, history``
        (per iteration ``(delta_min, delta_avg)``), ``floor_breaks`` (dynamic engine: insertion
        passes that had to place a point closer than the iteration's mindist; 0 in practice),
        ``stopped`` ("target", "converged", "max_iterations",
        "nothing to move"), ``kernel`` ("numba" or "numpy"; None for the kNN engine), ``schedule``
        ("sequential" or "batched"; None for the kNN engine) and ``seconds``.
    """
    t0 = time.perf_counter()
    mov, fix, dm, allow, rng = _checked_arguments(points, fixed, allowed, torus, max_iterations, seed,
                                                  d_max, mode, batch)
    if schedule not in ("auto", "sequential", "batched"):
        raise CornerTilesError(f"unknown FPO schedule {schedule!r}; use 'auto', 'sequential' or 'batched'.")
    n = len(mov)
    allp = np.vstack([mov, fix])
    info = {"iterations": 0, "rounds": 0, "passes": 0, "floor_breaks": 0, "moves": 0, "proposed": 0,
            "d_max": dm, "history": [],
            "engine": engine, "kernel": None, "schedule": None}
    if n == 0:
        return _finished(allp, n, torus, dm, "nothing to move", info, progress, t0)
    engine, tri = _chosen_engine(engine, torus, allp, kernel)
    info["engine"] = engine
    if tri is not None:
        info["kernel"] = "numpy" if tri.kernel is None else "numba"
    if engine == "dynamic":
        if schedule == "auto":
            schedule = ("sequential" if tri.kernel is not None and allowed is None and n >= AUTO_KERNEL_MIN_POINTS
                        else "batched")
        info["schedule"] = schedule
        allp, stopped = _fpo_dynamic(tri, n, allow, dm, target, max_iterations, rng, mode,
                                     1.0 if batch is None else batch, hybrid_switch, patience,
                                     progress, info, schedule == "sequential")
    else:
        allp, stopped = _fpo_knn(allp, n, torus, allow, dm, target, max_iterations, rng, mode, batch,
                                 hybrid_switch, patience, neighbours, worst_fraction, progress, info)
    return _finished(allp, n, torus, dm, stopped, info, progress, t0)


def _checked_arguments(points, fixed, allowed, torus, max_iterations, seed, d_max, mode, batch):
    """Validate the arguments of :func:`fpo`; returns ``(movable points, fixed points, d_max,
    allowed callable or None, random generator)`` or raises :class:`CornerTilesError`."""
    mov = as_points(points, name="points", min_points=0, torus=torus)
    if fixed is None:
        fix = np.zeros((0, 2))
    else:
        fix = as_points(fixed, name="fixed points", min_points=0, torus=torus)
    if mode not in ("hybrid", "global", "local"):
        raise CornerTilesError(f"unknown FPO mode {mode!r}; use 'hybrid', 'global' or 'local'.")
    if batch is not None and not 0.0 < batch <= 1.0:
        raise CornerTilesError(f"FPO batch must be in (0, 1], got {batch}.")
    if max_iterations is not None and (
            isinstance(max_iterations, bool)
            or not isinstance(max_iterations, (int, float, np.integer, np.floating)) or not max_iterations >= 0):
        raise CornerTilesError(f"max_iterations must be a number >= 0 or None, got {max_iterations!r}.")
    total = len(mov) + len(fix)
    if total < 4:
        raise CornerTilesError(f"FPO needs at least 4 points (movable + fixed), got {total}.")
    dm = float(d_max) if d_max is not None else _d_max(total)
    if not dm > 0:
        raise CornerTilesError(f"d_max must be positive, got {d_max}.")
    if allowed is not None and not callable(allowed):
        raise CornerTilesError(f"'allowed' must be a callable (k, 2) -> (k,) bool, not {type(allowed).__name__}.")
    allow = allowed if allowed is not None else _default_allowed(torus)
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the FPO seed must be a non-negative integer, got {seed!r}.") from None
    return mov, fix, dm, allow, rng


def _nearest_distances(tree, allp, n):
    """Distance from each of the first ``n`` points of ``allp`` to its nearest other point."""
    d, _ = tree.query(allp[:n], k=2)
    return d[:, 1]


def _finished(allp, n, torus, dm, stopped, info, progress, t0):
    """The result of :func:`fpo`: the movable points and ``info`` completed with the final δX, δ̄X,
    the reason for stopping and the time taken."""
    o = _nearest_distances(_tree(allp, torus), allp, n) if n else np.zeros(1)
    info.update(stopped=stopped, delta_min=float(o.min() / dm), delta_avg=float(o.mean() / dm),
                seconds=time.perf_counter() - t0)
    if progress is not None:
        progress(1.0)
    return allp[:n].copy(), info


def _chosen_engine(engine, torus, allp, kernel="auto"):
    """Resolve ``engine`` ("auto", "dynamic", "knn") for these points: ``(engine, triangulation)``,
    the triangulation built for the dynamic engine (None for kNN), with the compiled kernels when
    ``kernel`` asks for them (:func:`core.points.torus_dt.kernel_module`)."""
    if engine not in ("auto", "dynamic", "knn"):
        raise CornerTilesError(f"unknown FPO engine {engine!r}; use 'auto', 'dynamic' or 'knn'.")
    small = len(allp) < AUTO_KERNEL_MIN_POINTS  # importing numba costs more than it saves here
    if kernel not in CHOICES:
        kernel_module(kernel)  # raises: unknown kernel
    if engine == "knn":
        return "knn", None
    if not torus:
        if engine == "dynamic":
            raise CornerTilesError("the dynamic FPO engine works on the torus only; use engine='knn'.")
        return "knn", None
    kmod = kernel_module(kernel, small)  # imports numba (when asked for and installed) only here
    try:
        return "dynamic", TorusTriangulation(allp, kernel=kmod)  # too sparse / degenerate sets raise here
    except CornerTilesError:
        if engine == "dynamic":
            raise
        return "knn", None


def _fpo_knn(allp, n, torus, allow, dm, target, max_iterations, rng, mode, batch, hybrid_switch,
             patience, neighbours, worst_fraction, progress, info):
    """FPO with the kNN engine (module docstring): every iteration takes the movable points (the
    first ``n`` of ``allp``) in a random order, in rounds of ``batch`` of them plus the worst ones.
    Returns (all points, stopped)."""
    total = len(allp)
    tree = _tree(allp, torus)
    own = _nearest_distances(tree, allp, n)
    nnidx = tree.query(allp[:n], k=2)[1][:, 1]
    kk = int(min(neighbours, total - 1))
    if kk < 3:
        raise CornerTilesError(f"FPO needs at least 3 neighbours per point, got {neighbours}.")
    nrounds = max(1, int(math.ceil(1.0 / (0.125 if batch is None else batch))))
    extra_worst = int(round(worst_fraction * n)) if n > 8 else 0
    watch = _Watch(own, info, dm, target, patience, max_iterations, progress)
    while not watch.stopped:
        use_global = mode == "global" or (mode == "hybrid" and own.mean() / dm < hybrid_switch)
        holes = _global_holes(allp, torus, allow) if use_global else None
        order = rng.permutation(n)
        for R in np.array_split(order, min(nrounds, n)):
            if total - len(R) < 3:
                R = R[: total - 3]
            if len(R) == 0:
                continue
            if extra_worst:
                worst = np.argpartition(own, min(extra_worst, n - 1))[:extra_worst]
                R = np.union1d(R, worst)
            allp, own, nnidx, tree, moved = _round_knn(allp, own, nnidx, tree, R, n, torus, allow,
                                                       holes, kk, info)
            info["rounds"] += 1
            info["moves"] += moved
        watch.done(own)
    return allp, watch.stopped


def _global_holes(allp, torus, allow):
    """The empty circles of the whole set where points may go (kNN engine, global phase):
    ``(centres, radii, used)``, ``used`` all False."""
    hc, hr = empty_circles(allp, torus)
    if allow is not None and len(hc):
        ok = _allowed_mask(allow, hc)
        hc, hr = hc[ok], hr[ok]
    return hc, hr, np.zeros(len(hr), dtype=bool)


class _Watch:
    """What both engines do after every iteration: history, progress, and when to stop ("target":
    δX reached ``target``; "converged": δX has not grown for ``patience`` iterations;
    "max_iterations", only with a bound). ``stopped`` is None while the optimisation goes on."""

    def __init__(self, own, info, dm, target, patience, max_iterations, progress):
        self.info, self.dm, self.target, self.patience = info, dm, target, patience
        self.max_iterations, self.progress = max_iterations, progress
        self.best, self.stale = own.min(), 0
        self.stopped = ("target" if own.min() / dm >= target
                        else "max_iterations" if max_iterations == 0 else None)

    def done(self, own):
        info = self.info
        info["iterations"] += 1
        info["history"].append((float(own.min() / self.dm), float(own.mean() / self.dm)))
        if self.progress is not None:
            self.progress(info["iterations"] / max(1, self.max_iterations) if self.max_iterations is not None
                          else min(0.99, float(own.min() / self.dm / self.target)))
        if own.min() > self.best * (1.0 + 1e-9):
            self.best, self.stale = own.min(), 0
        else:
            self.stale += 1
        if own.min() / self.dm >= self.target:
            self.stopped = "target"
        elif self.stale >= self.patience:
            self.stopped = "converged"
        elif self.max_iterations is not None and info["iterations"] >= self.max_iterations:
            self.stopped = "max_iterations"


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


# --------------------------------------------------------------------------------------------------
# k-nearest-neighbour engine (the plane): no triangulation per round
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
        cen, rho = circumcircles(vec[:, ta], vec[:, tb], vec[:, tc])  # degenerate: radius 0
        ux, uy = cen[..., 0], cen[..., 1]
        dist_c = np.hypot(ux, uy)
        floor = own_R[s:s + chunk, None] if own_R is not None else 0.0
        keep = (rho > floor) & (dist_c < dk[:, None])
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
            res = _allowed_mask(allow, pos)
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



# --------------------------------------------------------------------------------------------------
# dynamic engine: one toroidal Delaunay triangulation, updated locally (core/points/torus_dt.py)
# --------------------------------------------------------------------------------------------------
def _fpo_dynamic(tri, n, allow, dm, target, max_iterations, rng, mode, batch, hybrid_switch, patience,
                 progress, info, sequential=False):
    """FPO on the locally updated triangulation ``tri`` (module docstring). The movable points are
    vertices 0..n-1. Returns (all points, stopped)."""
    own = tri.nearest_distances(use_kernel=False)  # the sequential kernel computes the later ones itself
    queue = np.zeros(0, dtype=np.intp)
    size = max(1, int(round(batch * n)))
    watch = _Watch(own[:n], info, dm, target, patience, max_iterations, progress)
    while not watch.stopped:
        use_global = mode == "global" or (mode == "hybrid" and own[:n].mean() / dm < hybrid_switch)
        floor = own[:n].min()
        if sequential:
            # the largest empty circles first (measured: fewer iterations than a random order)
            key = -own[:n]
            own = _sequential_iteration(tri, np.argsort(key, kind="stable"), use_global, allow, floor, info)
            watch.done(own[:n])
            continue
        # one iteration takes n points; points kept out of a round by an earlier neighbour stay at
        # the front of the queue
        fresh = rng.permutation(n)
        mark = np.zeros(n, dtype=bool)
        mark[queue] = True
        queue = np.concatenate([queue, fresh[~mark[fresh]]])
        taken = 0
        while taken < n:
            S = tri.independent(queue[:size], hops=2)
            mark[:] = False
            mark[S] = True
            queue = queue[~mark[queue]]
            taken += max(1, len(S))
            removed, rem = tri.remove(S)
            if len(removed):
                info["moves"] += _reinsert(tri, removed, rem, use_global, allow, floor, info)
            info["rounds"] += 1
        own = tri.nearest_distances()
        watch.done(own[:n])
    return tri.P.copy(), watch.stopped


def _sequential_iteration(tri, order, use_global, allow, floor, info):
    """One iteration of the sequential schedule: every vertex of ``order`` in turn is removed and
    re-inserted by :func:`_reinsert` (a batch of one). With the compiled kernel and no ``allowed``
    region the whole iteration is one call of ``core/points/_fpo_kernel.sequential`` (the same
    steps, bit-identical). Returns the nearest-neighbour distances afterwards."""
    if allow is None and tri.kernel is not None:
        from ._fpo_kernel import sequential

        moved, passes, breaks, free, own, status = sequential(
            tri.P, tri.T, tri.N, tri.C, tri.R, tri.VT, tri.free, order, bool(use_global), float(floor),
            _GAIN_EPS, tri.n)
        tri.free = free
        info["passes"] += int(passes)
        info["floor_breaks"] += int(breaks)
        info["rounds"] += len(order)
        if status:
            raise CornerTilesError(_KERNEL_STATUS[int(status)])
        info["moves"] += int(moved)
        return own
    one = np.zeros(1, dtype=np.intp)
    for v in order:
        one[0] = v
        removed, rem = tri.remove(one)
        if len(removed):
            info["moves"] += _reinsert(tri, removed, rem, use_global, allow, floor, info)
        info["rounds"] += 1
    return tri.nearest_distances()


_KERNEL_STATUS = {1: "internal error: no free triangle slots (torus triangulation).",
                  2: "internal error: FPO could not re-insert a point.",
                  3: "internal error: point location did not terminate (torus triangulation).",
                  4: "internal error: FPO could not re-insert all points."}


def _reinsert_compiled(tri, pending, old, own, near, t0, use_global, floor, info):
    """:func:`_reinsert` in one call of the compiled kernel (core/points/_fpo_kernel.py; same
    passes, same result)."""
    from ._fpo_kernel import reinsert

    moved, passes, breaks, used, status = reinsert(
        tri.P, tri.T, tri.N, tri.C, tri.R, tri.VT, tri.free, pending, np.ascontiguousarray(old),
        own, near, t0, bool(use_global), float(floor), _GAIN_EPS, tri.n)
    tri.free = tri.free[used:]
    info["passes"] += int(passes)
    info["floor_breaks"] += int(breaks)
    if status:
        raise CornerTilesError(_KERNEL_STATUS[int(status)])
    return int(moved)


# a move must gain more than rounding: a circumcentre recomputed for "the same" circle (a point held
# between fixed points) can land an ulp closer than the point was
_GAIN_EPS = 1e-12


def _ring_triangles(tri, t0):
    """t0, its 3 neighbours and their neighbours: (k, 13) triangle ids around each t0."""
    n1 = tri.N[t0]
    n2 = tri.N[n1.ravel()].reshape(len(t0), 9)
    return np.concatenate([t0[:, None], n1, n2], axis=1)


def _reinsert(tri, removed, rem, use_global, allow, floor, info):
    """Insert the removed vertices again. Every pass gives each pending point one candidate: the
    largest empty circle around its old place (the triangles within two steps of the one containing
    it) if that is larger than its old nearest-neighbour distance, else its old place; in the
    global mode, the pending points with the smallest such radii are offered the largest circles of
    the whole set instead when those are larger (largest circle to the worst point). The
    triangulation's batch insertion keeps the non-conflicting candidates (larger radius first) and
    refuses any that would come closer than ``floor`` (the global mindist at the start of the
    iteration) to a point, so δX never decreases; the rest try again in the next pass. Returns how
    many points went to a new place."""
    pending, old, own, near = removed, rem["old"], rem["own"], rem["near"]
    t0 = rem["cell"]  # the new triangles holding the old places (valid until the first insertion)
    if allow is None and tri.kernel is not None:
        return _reinsert_compiled(tri, pending, old, own, near, t0, use_global, floor, info)
    moved = 0
    strict = True
    for npass in range(64):
        if len(pending) == 0:
            return moved
        info["passes"] += 1
        k = len(pending)
        if npass:
            t0 = tri.locate(old, tri.VT[near])  # old neighbours are still vertices, near the old places
        ring = _ring_triangles(tri, t0)
        rad = tri.R[ring]
        if allow is not None:
            ok = _allowed_mask(allow, tri.C[ring.ravel()]).reshape(ring.shape)
            rad = np.where(ok, rad, -1.0)
        j = np.argmax(rad, axis=1)
        bt = ring[np.arange(k), j]
        gain = rad[np.arange(k), j]
        # the old place's current empty radius (points inserted this round may have come close)
        d = wrap(tri.P[tri.T[ring].reshape(k, -1)] - old[:, None, :])
        stay = np.minimum(own, np.sqrt((d * d).sum(-1)).min(axis=1))
        go = gain > stay * (1.0 + _GAIN_EPS)
        seed = np.where(go, bt, t0)
        xy = np.where(go[:, None], tri.C[bt], old)
        radius = np.where(go, gain, stay)
        if use_global:
            # the largest circles away from the pending points' own holes (those are their local
            # candidates already)
            reff = tri.R.copy()
            reff[ring.ravel()] = -1.0
            m = min(len(reff), k + 8)
            top = np.argpartition(-reff, m - 1)[:m]
            top = top[reff[top] > 0]
            if allow is not None:
                top = top[_allowed_mask(allow, tri.C[top])]
            top = top[np.lexsort((top, -tri.R[top]))][:k]  # equal radii: lower id first
            worst = np.argsort(radius, kind="stable")[:len(top)]
            better = tri.R[top] > radius[worst] * (1.0 + _GAIN_EPS)
            w, g = worst[better], top[better]
            seed[w], xy[w], radius[w] = g, tri.C[g], tri.R[g]
            go[w] = True
        order = np.argsort(-radius, kind="stable")
        acc = np.zeros(k, dtype=bool)
        acc[order] = tri.insert(xy[order], seed[order], pending[order],
                                min_dist=floor * (1.0 - 1e-9) if strict else 0.0)
        if not acc.any():
            if not strict:
                raise CornerTilesError("internal error: FPO could not re-insert a point.")
            strict = False  # nothing fits above the floor: place the best of them anyway (rare)
            info["floor_breaks"] += 1
            continue
        strict = True
        moved += int((acc & go).sum())
        keep = ~acc
        pending, old, own, near, t0 = pending[keep], old[keep], own[keep], near[keep], t0[keep]
    raise CornerTilesError("internal error: FPO could not re-insert all points.")
