# SPDX-License-Identifier: GPL-3.0-or-later
"""Capacity-constrained Voronoi tessellation (CCVT; Balzer, Schlömer & Deussen 2009; digest §4.2).

Discrete variant: the density (uniform here) is represented by ``points_per_site`` sample points
per site; every site owns exactly that many samples from the start, so all capacities are equal at
all times. An iteration

1. triangulates the sites (toroidal Delaunay) and splits its edges into matchings (sets of site
   pairs that share no site, found by random keys: an edge is taken when its key is the smallest
   among the remaining edges at both of its sites);
2. for every pair (i, j) of a matching, all at once: pools the 2m samples of both sites and gives
   site i the m samples with the smallest ``|x − s_i|² − |x − s_j|²`` and site j the rest. This is
   the fixed point of the paper's heap-based swapping for that pair (swap the two tops while the
   sum of their gains is positive), i.e. the lowest-energy split with both capacities kept;
3. moves every movable site to the (toroidal) centroid of its samples.

Steps 2 and 3 run compiled when numba is installed (``kernel``; ``core/points/_ccvt_kernel.py``),
with bit-identical results; the numpy code here is the reference and runs without numba.

It stops when an iteration swaps nothing (the paper's "stable"), or at most ``tolerance`` of the
samples ("tolerance"), or after ``max_iterations`` if one is given.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
from scipy.spatial import cKDTree

from ..errors import CornerTilesError
from .kernels import compiled
from .measures import TorusDelaunay, as_points, d_max as _d_max

__all__ = ["ccvt"]

KERNEL_ENV = "CORNER_TILES_CCVT_KERNEL"  # numpy | numba: overrides kernel="auto"
# kernel="auto" compiles only from this many samples (sites x samples per site) on: below it,
# importing numba and loading the cached kernels (about 0.9 s of CPU) costs about what they save
AUTO_KERNEL_MIN_SAMPLES = 1 << 18


def kernel_module(choice: str = "auto", samples: int | None = None):
    """The compiled CCVT kernels (``core/points/_ccvt_kernel.py``, numba) for ``choice`` ("auto",
    "numba", "numpy"; None: the numpy code), by the rule of :mod:`core.points.kernels`, with
    ``CORNER_TILES_CCVT_KERNEL``; "auto" keeps numpy below ``AUTO_KERNEL_MIN_SAMPLES`` samples."""
    return compiled("._ccvt_kernel", "CCVT", KERNEL_ENV, choice,
                    samples is not None and samples < AUTO_KERNEL_MIN_SAMPLES)


def _energy(X: np.ndarray, Y: np.ndarray, sites: np.ndarray, torus: bool) -> float:
    """Mean squared distance of the samples (coordinates by site ``X``, ``Y``) to their sites; the
    same sums, in the same order, as the mean of ``|samples[members] − site|²`` over all of them,
    with temporaries of a third of the size."""
    q = X - sites[:, 0:1]
    t = Y - sites[:, 1:2]
    if torus:
        q -= np.rint(q)
        t -= np.rint(t)
    q *= q
    t *= t
    q += t
    return float(q.mean())


def _site_edges(sites: np.ndarray, torus: bool) -> np.ndarray:
    # periodic copies only within a margin of a few site spacings (sites are spread evenly)
    margin = min(1.0, 5.0 / math.sqrt(len(sites))) if torus else None
    tri = TorusDelaunay(sites, torus=torus, margin=margin)
    a, b = tri.edge_src, tri.nbr
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = np.unique(lo[lo != hi].astype(np.int64) * len(sites) + hi[lo != hi])
    return np.stack([key // len(sites), key % len(sites)], axis=1).astype(np.intp)


def _matchings_idx(edges: np.ndarray, active: np.ndarray, nsites: int, rng: np.random.Generator):
    """Split the edges ``edges[active]`` into matchings; yields index arrays into ``edges``."""
    remaining = active
    while len(remaining):
        e = edges[remaining]
        key = rng.random(len(remaining))
        best = np.full(nsites, np.inf)
        np.minimum.at(best, e[:, 0], key)
        np.minimum.at(best, e[:, 1], key)
        take = (key == best[e[:, 0]]) & (key == best[e[:, 1]])
        yield remaining[take]
        remaining = remaining[~take]


def _take_nearest(owner, room, un, site, dun):
    """Samples ``un`` offered to sites ``site`` (distances ``dun``) that have less room than
    candidates: each site takes the nearest ones it has room for (ties by sample index)."""
    o = np.lexsort((dun, site))
    un, site = un[o], site[o]
    start = np.searchsorted(site, site, side="left")
    rank = np.arange(len(site)) - start
    ok = rank < room[site]
    owner[un[ok]] = site[ok]
    room -= np.bincount(site[ok], minlength=len(room))


def _initial_assignment(samples: np.ndarray, sites: np.ndarray, m: int, torus: bool,
                        rng: np.random.Generator, k: int = 8) -> np.ndarray:
    """Members matrix (nsites, m): each sample to one of its nearest sites with room left."""
    ns = len(sites)
    tree = cKDTree(sites, boxsize=1.0 if torus else None)
    kk = min(k, ns)
    room = np.full(ns, m, dtype=np.intp)
    # round r offers every sample still without a site its r-th nearest site; the first round needs
    # only the nearest site, the later ones (a few percent of the samples) query k neighbours.
    # A site with room for all its candidates takes them all; the others take the nearest ones
    # (rank within the site's candidates by distance, ties by sample index).
    dist, near = tree.query(samples, k=1)
    count = np.bincount(near, minlength=ns)
    full = count > room
    hard = full[near]  # round 0 offers every sample: no index arrays over all of them
    owner = np.where(hard, -1, near)
    room -= np.where(full, 0, count)
    un = np.flatnonzero(hard)
    site, dun = near[un], dist[un]
    del dist, near, hard, count, full
    _take_nearest(owner, room, un, site, dun)
    sub = np.flatnonzero(owner < 0)
    if len(sub):
        dist, near = tree.query(samples[sub], k=kk)
    for r in range(1, kk):
        if len(sub) == 0:
            break
        live = owner[sub] < 0
        un = sub[live]
        if len(un) == 0:
            break
        site = near[:, r][live]
        dun = dist[:, r][live]
        full = np.bincount(site, minlength=ns) > room
        easy = ~full[site]
        owner[un[easy]] = site[easy]
        room -= np.bincount(site[easy], minlength=ns)
        _take_nearest(owner, room, un[~easy], site[~easy], dun[~easy])
    un = np.flatnonzero(owner < 0)
    if len(un):
        slots = np.repeat(np.arange(ns), room)
        owner[un] = slots[rng.permutation(len(slots))[: len(un)]]
    # stable argsort: each site's samples in index order (16-bit keys sort by radix, much faster)
    key = owner.astype(np.int16) if ns <= np.iinfo(np.int16).max else owner
    order = np.argsort(key, kind="stable")
    return order.reshape(ns, m)


def _stratified_samples(count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` jittered-grid samples of the unit square (a random subset of a G×G jittered grid,
    G = ceil(sqrt(count))): far less area noise per site than uniform random samples."""
    g = int(math.ceil(math.sqrt(count)))
    cells = rng.permutation(g * g)[:count]
    cells.sort()
    out = rng.random((count, 2))  # (cell + jitter) / g, built in place
    out[:, 0] += cells % g
    out[:, 1] += cells // g
    del cells
    out /= g
    out[out >= 1.0] = np.nextafter(1.0, 0.0)
    return out


def _centroids(x: np.ndarray, y: np.ndarray, sites: np.ndarray, torus: bool):
    """Centroids of the sites' samples, coordinates ``x``, ``y`` (k, m) (toroidal: around each
    site)."""
    if torus:
        dx = x - sites[:, 0:1]
        dy = y - sites[:, 1:2]
        dx -= np.round(dx)
        dy -= np.round(dy)
        c = sites + np.stack([dx.mean(axis=1), dy.mean(axis=1)], axis=1)
        c = np.mod(c, 1.0)
        c[c >= 1.0] = 0.0
        return c
    return np.stack([x.mean(axis=1), y.mean(axis=1)], axis=1)


def _half_gain(x, y, si, e, ee, torus):
    """``|p − s_i|² − |p − s_j|²`` for the samples (x, y) (P, K) of pairs with sites s_i (P, 2) and
    e = s_j − s_i (wrapped), ee = |e|² (P, 1). With d = p − s_i (wrapped) this is 2 d·e − |e|², exact
    as long as d − e needs no wrap (always for samples near their sites: max |d| + max |e| <= 0.5,
    per coordinate); the pairs where that does not hold are computed directly. ``x`` and ``y`` are
    fresh copies and are overwritten (no temporaries of their size beyond one)."""
    dx, dy = x, y
    dx -= si[:, 0:1]
    dy -= si[:, 1:2]
    direct = None
    if torus:
        r = np.rint(dx)  # np.round(d) for whole numbers
        dx -= r
        np.rint(dy, out=r)
        dy -= r
        big = np.maximum(np.maximum(dx.max(axis=1), -dx.min(axis=1)),
                         np.maximum(dy.max(axis=1), -dy.min(axis=1)))
        far = np.flatnonzero(big + np.abs(e).max(axis=1) > 0.5)
        if len(far):
            fx = dx[far] - e[far, 0:1]
            fy = dy[far] - e[far, 1:2]
            fx -= np.round(fx)
            fy -= np.round(fy)
            direct = dx[far] * dx[far] + dy[far] * dy[far] - (fx * fx + fy * fy)
    dx *= e[:, 0:1]
    dy *= e[:, 1:2]
    dx += dy
    dx *= 2.0
    dx -= ee
    if direct is not None:
        dx[far] = direct
    return dx


def _split_pairs(X, Y, members, sites, i, j, m, torus, chunk=64):
    """Re-split the samples of the site pairs (i[k], j[k]) (a matching: no site twice): site i
    keeps the m samples of the pair's 2m with the smallest ``|x − s_i|² − |x − s_j|²``, j the rest.

    Pairs are taken ``chunk`` at a time (the temporaries stay small); a pair is re-split only if it
    can improve (some sample of i gains more than one of j loses). ``members`` and the samples'
    coordinates by site ``X``, ``Y`` (ns, m) are updated in place.
    Returns ``(act, ia, ja, swaps)``: which pairs could improve, their sites, and how many samples
    changed owner."""
    act = np.zeros(len(i), dtype=bool)
    swaps = 0
    for s in range(0, len(i), chunk):
        ii, jj = i[s:s + chunk], j[s:s + chunk]
        si = sites[ii]
        e = sites[jj] - si
        if torus:
            e -= np.round(e)
        ee = (e * e).sum(axis=1)[:, None]
        gi = _half_gain(X[ii], Y[ii], si, e, ee, torus)
        gj = _half_gain(X[jj], Y[jj], si, e, ee, torus)
        a = gi.max(axis=1) > gj.min(axis=1) + 1e-15
        act[s:s + chunk] = a
        if not a.any():
            continue
        # the lowest-energy split keeps both capacities: exchange the t-th largest gain of i with
        # the t-th smallest of j while the first exceeds the second (only samples beyond the other
        # half's extreme can take part)
        ai = np.flatnonzero(a)
        gi, gj = gi[ai], gj[ai]
        ri, ci = np.nonzero(gi > gj.min(axis=1)[:, None])
        rj, cj = np.nonzero(gj < gi.max(axis=1)[:, None])
        vi, vj = gi[ri, ci], gj[rj, cj]
        oi = np.lexsort((-vi, ri))
        oj = np.lexsort((vj, rj))
        ri, ci, vi = ri[oi], ci[oi], vi[oi]
        rj, cj, vj = rj[oj], cj[oj], vj[oj]
        # rank within each pair, and the position of rank t of pair r in the other list
        ti = np.arange(len(ri)) - np.searchsorted(ri, ri)
        start_j = np.searchsorted(rj, np.arange(len(ai)))
        count_j = np.searchsorted(rj, np.arange(len(ai)), side="right") - start_j
        has = ti < count_j[ri]
        ri, ci, vi, ti = ri[has], ci[has], vi[has], ti[has]
        k = start_j[ri] + ti
        go = vi > vj[k]
        ri, ci, k = ri[go], ci[go], k[go]
        cj = cj[k]
        si_rows, sj_rows = ii[ai[ri]], jj[ai[ri]]
        for arr in (members, X, Y):
            tmp = arr[si_rows, ci]
            arr[si_rows, ci] = arr[sj_rows, cj]
            arr[sj_rows, cj] = tmp
        swaps += len(ri)
    return act, i[act], j[act], swaps


def _solve(sites, n, ns, m, torus, rng, max_iterations, report, tolerance, kmod=None):
    """Run the swapping iterations at capacity m from the given sites (at most ``max_iterations``,
    None: until the tolerance is met; ``report(iteration)`` after each; ``kmod``: the compiled
    kernels or None); returns state."""
    samples = _stratified_samples(ns * m, rng)
    members = _initial_assignment(samples, sites, m, torus, rng)
    # the samples' coordinates by site (kept in step with members): contiguous rows to read
    X, Y = samples[members, 0], samples[members, 1]
    del samples  # members and X, Y say all that is needed from here on
    if kmod is None:
        def centroids(rows):
            return _centroids(X[rows], Y[rows], sites[rows], torus)

        def split(i, j):
            return _split_pairs(X, Y, members, sites, i, j, m, torus)
    else:
        def centroids(rows):
            return kmod.centroids(X, Y, sites, rows, torus)

        def split(i, j):
            act, nsw = kmod.split_pairs(X, Y, members, sites, i, j, torus)
            return act, i[act], j[act], nsw
    if n:
        sites[:n] = centroids(np.arange(n))
    swaps_hist = []
    stopped = "max_iterations"
    it = 0
    step = 1
    last_change = np.ones(ns, dtype=np.int64)  # step at which a site's samples (or place) changed
    cert_keys = np.zeros(0, dtype=np.int64)  # edges found stable, and the step they were checked
    cert_step = np.zeros(0, dtype=np.int64)
    for it in (range(1, max_iterations + 1) if max_iterations is not None else itertools.count(1)):
        edges = _site_edges(sites, torus)
        keys = edges[:, 0].astype(np.int64) * ns + edges[:, 1]
        # an edge found stable stays stable while neither site's samples change: skip those
        pos = np.searchsorted(cert_keys, keys)
        pos[pos >= len(cert_keys)] = 0
        known = (len(cert_keys) > 0) & (cert_keys[pos] == keys) if len(cert_keys) else \
            np.zeros(len(keys), dtype=bool)
        checked = np.where(known, cert_step[pos] if len(cert_keys) else 0, 0)
        need = ~known | (np.maximum(last_change[edges[:, 0]], last_change[edges[:, 1]]) >= checked)
        edge_step = np.where(need, 0, checked)
        active_edges = np.flatnonzero(need)
        swaps = 0
        changed = np.zeros(ns, dtype=bool)
        for match_idx in _matchings_idx(edges, active_edges, ns, rng):
            step += 1
            i, j = edges[match_idx, 0], edges[match_idx, 1]
            act, ia, ja, nsw = split(i, j)
            edge_step[match_idx[~act]] = step
            if not len(ia):
                continue
            swaps += nsw
            last_change[ia] = step
            last_change[ja] = step
            changed[ia] = True
            changed[ja] = True
        step += 1
        mv = np.flatnonzero(changed[:n])
        if len(mv):
            sites[mv] = centroids(mv)
            last_change[mv] = step
        ok = edge_step > 0
        o = np.argsort(keys[ok])
        cert_keys, cert_step = keys[ok][o], edge_step[ok][o]
        swaps_hist.append(swaps)
        report(it)
        if swaps <= tolerance * ns * m:
            stopped = "stable" if swaps == 0 else "tolerance"
            break
    else:
        it = max_iterations
    return sites, members, X, Y, swaps_hist, stopped, it


def ccvt(points, *, fixed=None, torus: bool = True, points_per_site: int = 512,
         max_iterations: int | None = None, seed: int = 0, progress=None, d_max: float | None = None,
        coarse_to_fine: bool = True, tolerance: float = 3e-4, kernel: str = "auto"):
    """Capacity-constrained Voronoi tessellation of ``points`` (sites), discrete and vectorised.

    Parameters
    ----------
    points : (n, 2) array
        Initial movable sites (e.g. uniform random). On the torus they are wrapped into [0,1)².
    fixed : (m, 2) array, optional
        Sites that never move but own samples like the others (their Voronoi cells take part in the
        capacity constraint, as the tile construction of digest §4.4 needs). Must lie in the unit
        square when ``torus=False``.
    torus : bool
        True: unit torus. False: the unit square without wrap-around (samples fill [0,1)²).
    points_per_site : int
        Capacity m: samples per site. The samples (``(n+m)·points_per_site`` of them, uniform
        jittered) represent the uniform density over the unit square. Higher gives smoother results
        and costs about linearly more; the reference implementation uses 1024.
    max_iterations : int, optional
        Upper bound on iterations per level (each iteration visits every Delaunay edge once).
        Default None: no bound, the tolerance ends each level (info ``stopped`` then says
        "tolerance" or "stable"; "max_iterations" when a bound stopped the last level first).
    coarse_to_fine : bool
        Converge first with m/16 and m/4 samples per site (at least 16), then with m: the coarse
        levels do the long-range moves cheaply, the last one only polishes.
    tolerance : float
        A level ends when an iteration swaps at most ``tolerance`` of all samples (coarse levels:
        10x that, at most 1e-4); 0 runs to the exact fixed point ("stable"). The default 3e-4 ends
        1024 sites at 1024 samples per site after about 100 iterations with δ̄X 0.86 (the reference,
        run until nothing swaps: 0.856 after about 270).
    seed : int
        Seed for the samples and the matchings; deterministic for a given seed.
    progress : callable ``(fraction) -> None``, optional
        Called after every iteration, and with 1.0 at the end.
    d_max : float, optional
        Normalisation of the reported δX/δ̄X (default: hexagonal spacing of n + m points).
    kernel : "auto" | "numba" | "numpy"
        "numba": the pair re-splits and the centroids run compiled (``core/points/_ccvt_kernel.py``;
        needs the optional numba, ``pip install .[fast]``), with bit-identical results; "numpy":
        the numpy code; "auto" (default): numba when it is installed and there are at least
        ``AUTO_KERNEL_MIN_SAMPLES`` samples. The environment variable
        ``CORNER_TILES_CCVT_KERNEL=numpy|numba`` overrides "auto".

    Returns
    -------
    points : (n, 2) array of the optimised movable sites (input order).
    info : dict with ``iterations, swaps`` (per iteration), ``stopped`` ("stable", "tolerance" or
        "max_iterations"), ``delta_min, delta_avg`` (movable sites against all sites),
        ``capacities`` (samples per site, all equal), ``energy`` (mean squared sample-site distance
        at the end), ``kernel`` ("numba" or "numpy") and ``seconds``.
    """
    t0 = time.perf_counter()
    mov = as_points(points, name="points", min_points=0, torus=torus)
    fix = np.zeros((0, 2)) if fixed is None else as_points(fixed, name="fixed sites", min_points=0,
                                                             torus=torus)
    n, nf = len(mov), len(fix)
    ns = n + nf
    if ns < 4:
        raise CornerTilesError(f"CCVT needs at least 4 sites (movable + fixed), got {ns}.")
    m = int(points_per_site)
    if m < 4:
        raise CornerTilesError(f"points_per_site must be at least 4, got {points_per_site}.")
    if ns * m > 50_000_000:
        raise CornerTilesError(
            f"{ns} sites x {m} samples per site is too many samples ({ns * m}); lower points_per_site.")
    if max_iterations is not None and not max_iterations >= 0:
        raise CornerTilesError(f"max_iterations must be >= 0 or None, got {max_iterations}.")
    kmod = kernel_module(kernel, ns * m)
    rng = np.random.default_rng(seed)
    sites = np.vstack([mov, fix])
    levels = [m] if not coarse_to_fine else sorted({max(16, m // 16), max(16, m // 4), m})
    swaps_hist, it_total = [], 0
    stopped, members, X, Y = "max_iterations", None, None, None
    for k, lvl in enumerate(levels):
        def report(it, k=k, done=it_total):
            if progress is None:
                return
            if max_iterations is not None:
                progress(min(1.0, (done + it) / max(1, max_iterations * len(levels))))
            else:  # no cap: each level a share, approached as its iterations go on
                progress(min(0.99, (k + it / (it + 20.0)) / len(levels)))
        # coarse levels: 10x the tolerance, at most 1e-4 (they set up the long-range moves)
        members = X = Y = None  # the previous level's, not needed any more
        sites, members, X, Y, sw, stopped, it = _solve(
            sites, n, ns, lvl, torus, rng, max_iterations, report,
            tolerance if lvl == levels[-1] else min(10 * tolerance, 1e-4), kmod)
        swaps_hist += sw
        it_total += it
    m = levels[-1]
    it = it_total
    dm = float(d_max) if d_max is not None else _d_max(ns)
    tree = cKDTree(sites, boxsize=1.0 if torus else None)
    dd, _ = tree.query(sites[:n], k=2) if n else (np.zeros((1, 2)), None)
    own = dd[:, 1]
    owner = np.empty(ns * m, dtype=np.intp)
    owner[members.ravel()] = np.repeat(np.arange(ns), m)
    info = {
        "iterations": it if max_iterations != 0 else 0,
        "swaps": swaps_hist,
        "energy": _energy(X, Y, sites, torus),
        "stopped": stopped if max_iterations != 0 else "max_iterations",
        "points_per_site": m,
        "capacities": np.bincount(owner, minlength=ns),
        "samples_assigned_once": bool(np.all(np.bincount(members.ravel(), minlength=ns * m) == 1)),
        "d_max": dm,
        "delta_min": float(own.min() / dm),
        "delta_avg": float(own.mean() / dm),
        "kernel": "numpy" if kmod is None else "numba",
        "seconds": time.perf_counter() - t0,
    }
    if progress is not None:
        progress(1.0)
    return sites[:n].copy(), info
