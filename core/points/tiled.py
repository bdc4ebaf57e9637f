# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner-tile point sets: blue-noise points per corner tile that stay blue noise across any tiling.

Construction (thesis digest §4.4 outlines the idea; the thesis' own procedure was not available, so
the region geometry and the ranking below are our design, measured in docs/pointtiles.md):

Tile = unit square, cell (i, j) of the colored lattice. Three kinds of regions, each generated once
and shared by every tile that touches it, so neighbouring tiles always see the *same* points:

* **corner square** ``max(|x - i|, |y - j|) < a`` around lattice point (i, j): depends only on the
  color of that point (C variants); each of the 4 tiles meeting there holds one quarter.
* **edge strip** along the edge between two lattice points, ``a <= along < 1 - a``, ``|across| < w``:
  depends on the 2 corner colors of the edge (C**2 per orientation); each of the 2 tiles holds half.
* **interior**: the rest of the tile, one per tile (C**4).

``w < a``: the two strips meeting at a corner square are separated by the square (distance
``sqrt(2) (a - w)``), so regions optimised independently never touch. Regions are optimised in order
corner -> edge -> interior, each with everything it touches already fixed:

1. corner color c: a toroidal optimisation of ``n`` points on the unit torus, cut to the square
   around the torus origin (so its border looks like the inside of a blue-noise set);
2. edge (c0, c1): the strip plus a margin window around it is optimised (plane, not torus) with
   both corner squares fixed; only the strip is kept (the margin is a stand-in for whatever the
   neighbouring interiors will hold);
3. interior of tile t: optimised with its whole ring of 4 squares and 4 strips (full, both halves)
   fixed.

Progressive rank: in the same order each region's points are split into nested level sets
1/8 ⊂ 1/4 ⊂ 1/2 ⊂ 1 against the already ranked fixed surroundings (:func:`nested_ranks`; corners
and edges within the optimised context they were cut from), exactly ``round(f m)`` of its m
points below each level f, and ranked by :func:`greedy_ranks` inside each level's interval, so
``rank < rho`` keeps a well spaced subset across tile borders too.

CCVT variant (:func:`optimise_regions_ccvt`): square boxes fully covered by fixed regions and a
periodic filler, since CCVT has no "allowed" region; drifted or crowded sites re-placed by FPO.

Positions are quantised to ``2**-20`` tile units, so ``1 + p`` is exact and every tile-local
coordinate is exact in float32.

Rebuild the bundled sets: ``.venv/bin/python -m core.points.tiled --rebuild``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CornerTilesError
from ..tiling.tiles import check_colors, tile_corners
from .hexagonal import hex_spacing
from .pointtiles_io import QUANTUM, PointTiles, load, save
from .progressive import LEVELS, nested_levels

DATA = Path(__file__).resolve().parent.parent / "data"

# region codes (pointtiles_io.REGION_NAMES)
INTERIOR, C_SW, C_SE, C_NW, C_NE, E_S, E_E, E_N, E_W = range(9)
DEFAULT_LEVELS = (1.0,)  # nested optimisation levels (cumulative rank fractions); see docs/pointtiles.md




@dataclass(frozen=True)
class Layout:
    """Region geometry in tile units (see module docstring)."""

    n: int          # target points per unit tile
    a: float        # corner square half-size
    w: float        # edge strip half-width
    margin: float   # extra window around an edge strip while optimising it

    @classmethod
    def for_points(cls, n: int, corner: float = 1.9, edge: float = 0.8, margin: float = 2.5) -> "Layout":
        d = hex_spacing(n)
        a, w = corner * d, edge * d
        if not (0 < w < a < 0.5 - d):
            raise CornerTilesError(f"{n} points per tile are too few for corner/edge/interior regions")
        return cls(int(n), a, w, margin * d)

    def params(self) -> dict:
        return {"corner_half_size": self.a, "edge_half_width": self.w, "edge_window_margin": self.margin}

    # areas (tile units)
    def corner_area(self) -> float:
        return (2 * self.a) ** 2

    def edge_area(self) -> float:
        return (1 - 2 * self.a) * 2 * self.w

    def interior_area(self) -> float:
        return 1.0 - self.corner_area() - 2 * self.edge_area()


def quantise(p: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(p, np.float64) / QUANTUM) * QUANTUM


def _in_square(p, cx, cy, a):
    return (np.abs(p[:, 0] - cx) < a) & (np.abs(p[:, 1] - cy) < a)


def _strip_mask(p, orient, lay: Layout):
    """Points of a strip whose edge starts at the origin; orient 'h' (east) or 'v' (north)."""
    along, across = (p[:, 0], p[:, 1]) if orient == "h" else (p[:, 1], p[:, 0])
    return (along >= lay.a) & (along < 1 - lay.a) & (np.abs(across) < lay.w)


def _interior_mask(p, lay: Layout):
    x, y = p[:, 0], p[:, 1]
    m = (x >= lay.w) & (x < 1 - lay.w) & (y >= lay.w) & (y < 1 - lay.w)
    for cx, cy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        m &= ~_in_square(p, cx, cy, lay.a)
    return m


def _random_in(rng, count, lo, hi, allowed):
    """``count`` uniform points in the box [lo, hi) where ``allowed`` is true (rejection)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    out = np.empty((0, 2))
    while out.shape[0] < count:
        cand = lo + (hi - lo) * rng.random((max(64, 2 * count), 2))
        out = np.vstack([out, cand[allowed(cand)]])
    return out[:count]


def _optimise_window(optimiser, movable, fixed, allowed, lo, hi, seed, iterations):
    """Run ``optimiser`` (the fpo/ccvt API, plane) on a window, mapped uniformly into [0.05, 0.95]^2."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    allp = np.vstack([fixed, movable, [lo, hi]])
    blo, bhi = allp.min(axis=0), allp.max(axis=0)
    scale = 0.9 / float(np.max(bhi - blo))
    off = 0.05 - blo * scale

    def fwd(p):
        return p * scale + off

    def back(q):
        return (q - off) / scale

    res, _info = optimiser(
        fwd(movable), fixed=fwd(fixed) if len(fixed) else None,
        allowed=lambda q: allowed(back(np.asarray(q, float).reshape(-1, 2))),
        torus=False, target=1.0, max_iterations=iterations, seed=seed,
    )
    out = back(np.asarray(res, float))
    if out.shape != movable.shape:
        raise RuntimeError("optimiser changed the number of points")
    return out


def _periodic_frame(filler, lo, hi, width, rng):
    """Points of the periodic ``filler`` (random shift) in the band of ``width`` around the box [lo, hi)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    f = (filler + rng.random(2)) % 1.0
    blo, bhi = lo - width, hi + width
    ox = np.arange(math.floor(blo[0]), math.ceil(bhi[0]))
    oy = np.arange(math.floor(blo[1]), math.ceil(bhi[1]))
    shifts = np.array([(a, b) for a in ox for b in oy], float)
    p = (f[None, :, :] + shifts[:, None, :]).reshape(-1, 2)
    in_band = np.all((p >= blo) & (p < bhi), axis=1) & ~np.all((p >= lo) & (p < hi), axis=1)
    return p[in_band]


def greedy_ranks(points, fixed=None, fixed_rank=None, rng=None, lo=0.0, hi=1.0):
    """Progressive ranks ``(k + u)/m`` for ``points``, farthest-point order against ranked ``fixed``.

    Ranks ``lo + (hi - lo) (k + u)/m`` are handed out in increasing order ``t``; each goes to the free
    point with the largest *scale-normalised* clearance: distance to an already chosen point times
    ``sqrt(t)``, distance to a fixed point times ``sqrt(max(t, r_f))``. ``1/sqrt(rank)`` is the
    spacing scale of the thinned set, so a fixed point that only appears at a later rank ``r_f`` is
    judged at that (denser) scale: the pair must be well spaced from the moment both are present.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    p = np.asarray(points, float)
    m = p.shape[0]
    times = lo + (hi - lo) * (np.arange(m) + rng.random()) / m
    out = np.empty(m)
    if m == 0:
        return out
    if fixed is not None and len(fixed):
        fp, fr = np.asarray(fixed, float), np.asarray(fixed_rank, float)
        dfix = np.sqrt(((p[:, None, :] - fp[None, :, :]) ** 2).sum(-1))
    else:
        fr = np.empty(0)
        dfix = np.empty((m, 0))
    dself = np.full(m, np.inf)  # distance to the nearest chosen point
    free = np.ones(m, bool)
    for k in range(m):
        t = times[k]
        s = np.sqrt(t) * dself
        if dfix.shape[1]:
            s = np.minimum(s, (dfix * np.sqrt(np.maximum(t, fr))[None, :]).min(axis=1))
        s = np.where(free, s, -1.0)
        if np.isinf(s).any():
            choices = np.flatnonzero(np.isinf(s))
            i = int(choices[rng.integers(choices.size)])
        else:
            i = int(np.argmax(s))
        out[i] = t
        free[i] = False
        dself = np.minimum(dself, np.sqrt(((p - p[i]) ** 2).sum(-1)))
    return out


# ----------------------------------------------------------------------------- construction

def _default_optimiser(method: str):
    if method == "fpo":
        from .fpo import fpo
        return fpo
    if method == "ccvt":
        from .ccvt import ccvt
        return ccvt
    raise CornerTilesError(f"unknown point tile method {method!r} (use 'fpo' or 'ccvt')")


def build(colors: int = 2, n: int = 128, method: str = "fpo", seed: int = 0, *, optimiser=None,
          iterations: int = 60, layout: Layout | None = None, progress=None,
          levels=DEFAULT_LEVELS) -> PointTiles:
    """Build a corner-tile point set with ``colors`` colors and about ``n`` points per tile.

    ``optimiser`` defaults to ``core.points.fpo.fpo`` / ``core.points.ccvt.ccvt`` (by ``method``).
    For FPO-like methods it must follow ``opt(points, *, fixed, allowed, torus, target,
    max_iterations, seed) -> (points, info)``; for ``method="ccvt"`` the ccvt API (``fixed``,
    ``torus``, ``points_per_site``, ``max_iterations``, ``seed``). ``levels`` (FPO only): nested
    optimisation levels, see docs/pointtiles.md (default: one level).
    """
    c = check_colors(colors, 2, 4)
    lay = layout or Layout.for_points(n)
    opt = optimiser or _default_optimiser(method)
    t0 = time.perf_counter()
    if method == "ccvt":
        regions = optimise_regions_ccvt(c, lay, opt, seed, iterations, progress)
        levels = (1.0,)
    else:
        regions = optimise_regions(c, lay, opt, seed, iterations, progress, tuple(levels))
    pt = assemble(c, regions, rank_regions(c, regions, seed))
    pt.method = method
    pt.points_per_tile = lay.n
    extra = {"ccvt_sites_replaced_by_fpo": regions["repaired"]} if "repaired" in regions else {}
    pt.parameters = {**lay.params(), "seed": int(seed), "iterations": int(iterations), **extra,
                     "levels": [float(v) for v in levels],
                     "build_seconds": round(time.perf_counter() - t0, 2)}
    return pt.validate()


def _level_sizes(count: int, levels) -> list[int]:
    b = np.round(np.asarray(levels, float) * count).astype(int)
    return np.diff(np.concatenate([[0], b])).tolist()


def optimise_regions(c, lay: Layout, opt, seed=0, iterations=60, progress=None,
                     levels=DEFAULT_LEVELS) -> dict:
    """Positions of all regions, each as ``(points, level)``: ``corners[c]`` (relative to the lattice
    point), ``edges[o, c0, c1]`` (relative to the edge's first lattice point), ``interiors[t]``
    (tile-local). ``levels`` are cumulative rank fractions (last 1.0): every region is optimised
    level by level, each level with the earlier ones fixed, so the points of rank below a level
    boundary form an optimised set of their own (nested, progressive).
    """
    say = progress or (lambda msg: None)
    if abs(levels[-1] - 1.0) > 1e-12 or any(b <= a for a, b in zip(levels, levels[1:])):
        raise CornerTilesError(f"levels must increase and end with 1.0, not {levels}")
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, c, lay.n])
    rngs = iter(np.random.default_rng(s) for s in ss.spawn(10 * c ** 4 + 10))
    t0 = time.perf_counter()

    def nested(count, base, sample, allowed, lo, hi, rng, torus=False):
        """Optimise ``count`` points level by level against the fixed ``base``."""
        pts, lvl = np.zeros((0, 2)), []
        for k, size in enumerate(_level_sizes(count, levels)):
            if size == 0:
                continue
            init = sample(rng, size)
            fixed = np.vstack([base, pts])
            sd = int(rng.integers(2 ** 31))
            if torus:
                res, _ = opt(init, fixed=fixed if len(fixed) else None, torus=True, target=1.0,
                             max_iterations=iterations, seed=sd)
                res = np.asarray(res, float) % 1.0
            else:
                res = _optimise_window(opt, init, fixed, allowed, lo, hi, sd, iterations)
            pts = np.vstack([pts, res])
            lvl += [k] * size
        return pts, np.array(lvl, np.int64)

    # 1. corners: toroidal optimisation, cut around the torus origin
    corners, corner_ctx = [], []
    for col in range(c):
        rng = next(rngs)
        pts, lvl = nested(lay.n, np.zeros((0, 2)), lambda r, k: r.random((k, 2)), None, None, None,
                          rng, torus=True)
        p = quantise(((pts + 0.5) % 1.0) - 0.5)
        m = _in_square(p, 0, 0, lay.a)
        corners.append((p[m], lvl[m]))
        corner_ctx.append((p, m))
    # a toroidal blue-noise set repeated periodically: a fixed frame around each edge window, so the
    # optimiser does not pile points up against the window's outer border
    rng = next(rngs)
    filler, _ = opt(rng.random((lay.n, 2)), torus=True, target=1.0, max_iterations=iterations,
                    seed=int(rng.integers(2 ** 31)))
    filler = np.asarray(filler, float) % 1.0
    say(f"corners done ({time.perf_counter() - t0:.1f} s)")

    # 2. edges: window around the strip, both corner squares fixed
    edges, edge_ctx = {}, {}
    for orient in ("h", "v"):
        e = np.array([1.0, 0.0]) if orient == "h" else np.array([0.0, 1.0])
        half = np.array([lay.w + lay.margin, lay.w + lay.margin])
        lo = np.where(e > 0, -lay.a - lay.margin, -half)
        hi = np.where(e > 0, 1 + lay.a + lay.margin, half)

        def allowed(q, lo=lo, hi=hi, e=e):
            inside = np.all((q >= lo) & (q < hi), axis=1)
            return inside & ~_in_square(q, 0, 0, lay.a) & ~_in_square(q, e[0], e[1], lay.a)

        area = float(np.prod(hi - lo)) - 2 * lay.corner_area()
        for c0, c1 in itertools.product(range(c), repeat=2):
            rng = next(rngs)
            fixed = np.vstack([corners[c0][0], corners[c1][0] + e])
            frame = _periodic_frame(filler, lo, hi, 2.0 * hex_spacing(lay.n), rng)
            res, lvl = nested(int(round(lay.n * area)), np.vstack([fixed, frame]),
                              lambda r, k, lo=lo, hi=hi, al=allowed: _random_in(r, k, lo, hi, al),
                              allowed, lo, hi, rng)
            res = quantise(res)
            m = _strip_mask(res, orient, lay) & allowed(res)
            edges[orient, c0, c1] = (res[m], lvl[m])
            edge_ctx[orient, c0, c1] = (res, m)
    say(f"edges done ({time.perf_counter() - t0:.1f} s)")

    # 3. interiors: whole ring fixed
    interiors = []
    count_in = int(round(lay.n * lay.interior_area()))
    cpos = {k: v[0] for k, v in edges.items()}
    for t in range(c ** 4):
        nw, sw, se, ne = (int(v) for v in tile_corners(t, c))
        ring = _ring([p for p, _ in corners], None, cpos, None, nw, sw, se, ne)
        fixed = np.vstack([r[0] for r in ring])
        rng = next(rngs)

        def allowed(q):
            return _interior_mask(q, lay)

        res, lvl = nested(count_in, fixed, lambda r, k: _random_in(r, k, (0, 0), (1, 1), allowed),
                          allowed, (0, 0), (1, 1), rng)
        res = quantise(res)
        m = _interior_mask(res, lay)
        interiors.append((res[m], lvl[m]))
        if t % 16 == 15:
            say(f"interiors {t + 1}/{c ** 4} ({time.perf_counter() - t0:.1f} s)")
    out = {"corners": corners, "edges": edges, "interiors": interiors, "levels": list(levels)}
    if len(levels) == 1:  # context for ranking (the optimised surroundings each region was cut from)
        out["corner_context"], out["edge_context"] = corner_ctx, edge_ctx
    return out


def optimise_regions_ccvt(c, lay: Layout, ccvt_fn, seed=0, iterations=100, progress=None,
                          points_per_site: int = 256) -> dict:
    """Like :func:`optimise_regions` with CCVT (``core.points.ccvt.ccvt``), single level.

    CCVT has no ``allowed`` region: its samples fill the unit square and every site, fixed or not,
    takes an equal share. Each window is therefore a square box mapped onto the unit square and
    covered completely at density n: the region's movable sites, the fixed regions it touches and,
    everywhere else in the box, fixed points of a periodic CCVT filler (a stand-in for the regions
    optimised later). Fixed sites own samples too, so movable sites stay in their region.
    """
    say = progress or (lambda msg: None)
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, c, lay.n, 0xCC])
    rngs = iter(np.random.default_rng(s) for s in ss.spawn(10 * c ** 4 + 10))
    t0 = time.perf_counter()
    d = hex_spacing(lay.n)

    def run(movable, fixed, box_lo, side, rng, torus=False):
        if torus:
            res, _ = ccvt_fn(movable, torus=True, points_per_site=points_per_site,
                             max_iterations=iterations, seed=int(rng.integers(2 ** 31)))
            return np.asarray(res, float) % 1.0
        fwd = lambda p: (np.asarray(p, float) - box_lo) / side  # noqa: E731
        res, _ = ccvt_fn(fwd(movable), fixed=fwd(fixed), torus=False, points_per_site=points_per_site,
                         max_iterations=iterations, seed=int(rng.integers(2 ** 31)))
        return np.asarray(res, float) * side + box_lo

    def filler_in(box_lo, side, exclude, rng):
        f = (filler + rng.random(2)) % 1.0
        ox = np.arange(math.floor(box_lo[0]), math.ceil(box_lo[0] + side))
        oy = np.arange(math.floor(box_lo[1]), math.ceil(box_lo[1] + side))
        p = (f[None] + np.array([(a, b) for a in ox for b in oy], float)[:, None]).reshape(-1, 2)
        inside = np.all((p >= box_lo) & (p < box_lo + side), axis=1)
        p = p[inside]
        return p[~exclude(p)]

    repaired = 0
    corners, corner_ctx, edge_ctx = [], [], {}
    for col in range(c):
        rng = next(rngs)
        p = quantise(((run(rng.random((lay.n, 2)), None, None, None, rng, torus=True) + 0.5) % 1.0) - 0.5)
        m = _in_square(p, 0, 0, lay.a)
        corners.append((p[m], np.zeros(int(m.sum()), np.int64)))
        corner_ctx.append((p, m))
    rng = next(rngs)
    filler = run(rng.random((lay.n, 2)), None, None, None, rng, torus=True)
    say(f"corners done ({time.perf_counter() - t0:.1f} s)")

    edges = {}
    for orient in ("h", "v"):
        e = np.array([1.0, 0.0]) if orient == "h" else np.array([0.0, 1.0])
        half = np.array([lay.w + lay.margin, lay.w + lay.margin])
        lo = np.where(e > 0, -lay.a - lay.margin, -half)
        hi = np.where(e > 0, 1 + lay.a + lay.margin, half)
        side = float(np.max(hi - lo)) + 4 * d
        box_lo = (lo + hi) / 2 - side / 2

        def allowed(q, lo=lo, hi=hi, e=e):
            inside = np.all((q >= lo) & (q < hi), axis=1)
            return inside & ~_in_square(q, 0, 0, lay.a) & ~_in_square(q, e[0], e[1], lay.a)

        def window(q, lo=lo, hi=hi):
            return np.all((q >= lo) & (q < hi), axis=1)

        area = float(np.prod(hi - lo)) - 2 * lay.corner_area()
        for c0, c1 in itertools.product(range(c), repeat=2):
            rng = next(rngs)
            fixed = np.vstack([corners[c0][0], corners[c1][0] + e, filler_in(box_lo, side, window, rng)])
            init = _random_in(rng, int(round(lay.n * area)), lo, hi, allowed)
            res = quantise(run(init, fixed, box_lo, side, rng))
            res, k = _repair_close(res, fixed[: len(corners[c0][0]) + len(corners[c1][0])], allowed,
                                   lo, hi, d, rng, only=_strip_mask(res, orient, lay))
            repaired += k
            m = _strip_mask(res, orient, lay)
            edges[orient, c0, c1] = (res[m], np.zeros(int(m.sum()), np.int64))
            edge_ctx[orient, c0, c1] = (res, m)
    say(f"edges done ({time.perf_counter() - t0:.1f} s)")

    def ring_area(q):
        tile = np.all((q >= 0) & (q < 1), axis=1)
        m = tile.copy()
        for cx, cy in ((0, 0), (1, 0), (0, 1), (1, 1)):
            m |= _in_square(q, cx, cy, lay.a)
        for ox, oy, o in ((0, 0, "h"), (0, 1, "h"), (0, 0, "v"), (1, 0, "v")):
            m |= _strip_mask(q - (ox, oy), o, lay)
        return m

    interiors = []
    count_in = int(round(lay.n * lay.interior_area()))
    cpos = [p for p, _ in corners]
    epos = {k: v[0] for k, v in edges.items()}
    side = 1 + 2 * lay.a + 4 * d
    box_lo = np.array([0.5 - side / 2, 0.5 - side / 2])
    for t in range(c ** 4):
        nw, sw, se, ne = (int(v) for v in tile_corners(t, c))
        ring = np.vstack([r[0] for r in _ring(cpos, None, epos, None, nw, sw, se, ne)])
        rng = next(rngs)
        fixed = np.vstack([ring, filler_in(box_lo, side, ring_area, rng)])
        init = _random_in(rng, count_in, (0, 0), (1, 1), lambda q: _interior_mask(q, lay))
        res = quantise(run(init, fixed, box_lo, side, rng))
        # CCVT has no region constraint: sites that drifted out of the interior are re-placed by
        # FPO inside the interior, everything else fixed (a repair of a few % of the points)
        m = _interior_mask(res, lay)
        if not m.all():
            from .fpo import fpo
            allowed = lambda q: _interior_mask(q, lay)  # noqa: E731
            redo = _random_in(rng, int((~m).sum()), (0, 0), (1, 1), allowed)
            res[~m] = quantise(_optimise_window(fpo, redo, np.vstack([ring, res[m]]), allowed, (0, 0), (1, 1),
                                                int(rng.integers(2 ** 31)), 30))
            repaired += int((~m).sum())
            m = _interior_mask(res, lay)
        res = res[m]
        res, k = _repair_close(res, ring, lambda q: _interior_mask(q, lay), (0, 0), (1, 1), d, rng)
        repaired += k
        m = _interior_mask(res, lay)
        interiors.append((res[m], np.zeros(int(m.sum()), np.int64)))
        if t % 16 == 15:
            say(f"interiors {t + 1}/{c ** 4} ({time.perf_counter() - t0:.1f} s)")
    say(f"{repaired} drifted or crowded sites re-placed by FPO")
    return {"corners": corners, "edges": edges, "interiors": interiors, "levels": [1.0],
            "repaired": repaired, "corner_context": corner_ctx, "edge_context": edge_ctx}


REPAIR_BELOW = 0.6  # CCVT sites closer than this (x d_max) to a neighbour are re-placed by FPO


def _repair_close(points, fixed, allowed, lo, hi, d, rng, only=None):
    """Re-place points (where ``only``) closer than ``REPAIR_BELOW * d`` to any other point, by FPO."""
    from scipy.spatial import cKDTree  # here, not at import: loading bundled sets needs no scipy

    p = np.asarray(points, float)
    allp = np.vstack([p, fixed])
    dist, _ = cKDTree(allp).query(p, k=2)
    bad = dist[:, 1] < REPAIR_BELOW * d
    if only is not None:
        bad &= only
    if not bad.any():
        return p, 0
    from .fpo import fpo
    redo = _random_in(rng, int(bad.sum()), lo, hi, allowed)
    p = p.copy()
    p[bad] = quantise(_optimise_window(fpo, redo, np.vstack([p[~bad], fixed]), allowed, lo, hi,
                                       int(rng.integers(2 ** 31)), 30))
    return p, int(bad.sum())


def _level_ranks(points, level, levels, fixed, fixed_rank, rng):
    """Ranks within each level's interval [levels[k-1], levels[k]) by :func:`greedy_ranks`."""
    out = np.empty(len(points))
    lo = 0.0
    for k, hi in enumerate(levels):
        m = level == k
        if m.any():
            own = ~m & (level < k)
            fp = np.vstack([fixed, points[own]]) if fixed is not None else points[own]
            fr = np.concatenate([fixed_rank, out[own]]) if fixed is not None else out[own]
            out[m] = greedy_ranks(points[m], fp, fr, rng, lo, hi)
        lo = hi
    return out


def nested_ranks(points, fixed=None, fixed_rank=None, rng=None, torus=False, group=None):
    """Progressive ranks of ``points`` against ranked ``fixed`` neighbours: nested level sets
    1/8 ⊂ 1/4 ⊂ 1/2 ⊂ 1 (:func:`core.points.progressive.nested_levels`, a fixed point counts for
    level f iff its rank is below f; ``group``: level sizes per group), then :func:`greedy_ranks`
    inside each level's interval. ``torus``: ``points`` (no ``fixed``) are a toroidal set,
    positions taken modulo 1 for the levels.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    p = np.asarray(points, float)
    if len(p) == 0:
        return np.empty(0)
    level = nested_levels(p % 1.0 if torus else p, torus=torus, seed=int(rng.integers(2 ** 31)),
                          fixed=fixed, fixed_rank=fixed_rank, group=group)
    return _level_ranks(p, level, LEVELS, fixed, fixed_rank, rng)


def _context_ranks(ctx, mask, fixed, fixed_rank, rng, torus=False, ranker=None):
    """Ranks of ``ctx[mask]``: ranks over the whole optimised context ``ctx`` (the region plus the
    stand-in surroundings it was optimised with) by :func:`nested_ranks` (level sizes held by the
    region alone) or ``ranker(ctx, fixed, fixed_rank, rng)``; then the region's points of each
    level, in that order, get evenly spaced ranks ``lo + (hi - lo) (k + u)/m`` in the level's
    interval [lo, hi) (one interval [0, 1) with a ``ranker``). Without the context the order would
    start on the region's border, next to the neighbours' early points."""
    if ranker is None:
        r = nested_ranks(ctx, fixed, fixed_rank, rng, torus=torus, group=np.asarray(mask, np.intp))
        levels = LEVELS
    else:
        r, levels = ranker(ctx, fixed, fixed_rank, rng), (1.0,)
    sub = r[mask]
    out = np.empty(sub.size)
    level = np.searchsorted(levels, sub, side="right")
    u = rng.random()
    lo = 0.0
    for k, hi in enumerate(levels):
        idx = np.flatnonzero(level == k)
        idx = idx[np.argsort(sub[idx], kind="stable")]
        out[idx] = lo + (hi - lo) * (np.arange(idx.size) + u) / max(idx.size, 1)
        lo = hi
    return out


def rank_regions(c, regions, seed=0, method: str = "nested") -> dict:
    """Progressive ranks in the order corner -> edge -> interior, each region against its ranked
    surroundings: :func:`nested_ranks` (``method="nested"``), or :func:`greedy_ranks` alone
    (``"greedy"``, the previous ranking, kept for comparison); sets optimised in nested levels
    are ranked by :func:`greedy_ranks` level by level."""
    if method not in ("nested", "greedy"):
        raise CornerTilesError(f"unknown rank method {method!r} (use 'nested' or 'greedy')")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, c, 0x5A4B]))
    levels = regions.get("levels", [1.0])
    corners, edges, interiors = regions["corners"], regions["edges"], regions["interiors"]
    cctx, ectx = regions.get("corner_context"), regions.get("edge_context")
    nested = method == "nested" and len(levels) == 1
    ranker = None if nested else greedy_ranks

    def ranks(p, lv, fixed, frank):
        if nested:
            return nested_ranks(p, fixed, frank, rng)
        return _level_ranks(p, lv, levels, fixed, frank, rng)

    if cctx is not None:
        corner_rank = [_context_ranks(ctx, m, None, None, rng, torus=True, ranker=ranker) for ctx, m in cctx]
    else:
        corner_rank = [ranks(p, lv, None, None) for p, lv in corners]
    cpos = [p for p, _ in corners]
    epos = {k: v[0] for k, v in edges.items()}
    edge_rank = {}
    for (orient, c0, c1), (strip, lv) in edges.items():
        e = np.array([1.0, 0.0]) if orient == "h" else np.array([0.0, 1.0])
        fixed = np.vstack([cpos[c0], cpos[c1] + e])
        frank = np.concatenate([corner_rank[c0], corner_rank[c1]])
        if ectx is not None:
            ctx, m = ectx[orient, c0, c1]
            edge_rank[orient, c0, c1] = _context_ranks(ctx, m, fixed, frank, rng, ranker=ranker)
        else:
            edge_rank[orient, c0, c1] = ranks(strip, lv, fixed, frank)
    interior_rank = []
    for t, (p, lv) in enumerate(interiors):
        nw, sw, se, ne = (int(v) for v in tile_corners(t, c))
        ring = _ring(cpos, corner_rank, epos, edge_rank, nw, sw, se, ne)
        interior_rank.append(ranks(p, lv, np.vstack([r[0] for r in ring]),
                                   np.concatenate([r[1] for r in ring])))
    return {"corners": corner_rank, "edges": edge_rank, "interiors": interior_rank}


def assemble(c, regions, ranks) -> PointTiles:
    """Cut the shared regions into the C**4 tiles (tile-local [0, 1)^2, half-open)."""
    xs, ys, rs, regs, offsets = [], [], [], [], [0]
    for t in range(c ** 4):
        nw, sw, se, ne = (int(v) for v in tile_corners(t, c))
        ring = _ring([p for p, _ in regions["corners"]], ranks["corners"],
                     {k: v[0] for k, v in regions["edges"].items()}, ranks["edges"], nw, sw, se, ne)
        res = regions["interiors"][t][0]
        p = np.vstack([res] + [r[0] for r in ring])
        rk = np.concatenate([ranks["interiors"][t]] + [r[1] for r in ring])
        rg = np.concatenate([np.full(len(res), INTERIOR)] + [np.full(len(r[0]), r[2]) for r in ring])
        inside = np.all((p >= 0.0) & (p < 1.0), axis=1)
        xs.append(p[inside, 0])
        ys.append(p[inside, 1])
        rs.append(rk[inside])
        regs.append(rg[inside])
        offsets.append(offsets[-1] + int(inside.sum()))
    return PointTiles(
        colors=c, offsets=np.array(offsets, np.int64), x=np.concatenate(xs), y=np.concatenate(ys),
        rank=np.concatenate(rs), region=np.concatenate(regs).astype(np.int8))


def _ring(corners, corner_rank, edges, edge_rank, nw, sw, se, ne):
    """The fixed surroundings of a tile interior: (points in tile-local coords, ranks, region code)."""
    out = []
    for col, (cx, cy), code in ((sw, (0, 0), C_SW), (se, (1, 0), C_SE), (nw, (0, 1), C_NW), (ne, (1, 1), C_NE)):
        out.append((corners[col] + (cx, cy), None if corner_rank is None else corner_rank[col], code))
    for key, (ox, oy), code in ((("h", sw, se), (0, 0), E_S), (("h", nw, ne), (0, 1), E_N),
                                (("v", sw, nw), (0, 0), E_W), (("v", se, ne), (1, 0), E_E)):
        out.append((edges[key] + (ox, oy), None if edge_rank is None else edge_rank[key], code))
    return out


# ----------------------------------------------------------------------------- tilings & measures

def tiling_points(pt: PointTiles, grid: np.ndarray, density: float | None = None) -> np.ndarray:
    """World points (tile units) of a tile grid (rows = j from south, columns = i); ``(k, 3)`` x, y, rank.

    ``density`` keeps only points with ``rank < density``.
    """
    g = np.asarray(grid, np.int64)
    jj, ii = np.indices(g.shape)
    t = g.ravel()
    cnt = pt.counts[t]
    start = pt.offsets[t]
    cell = np.repeat(np.arange(t.size), cnt)
    k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    src = start[cell] + k
    out = np.column_stack([pt.x[src] + ii.ravel()[cell], pt.y[src] + jj.ravel()[cell], pt.rank[src]])
    if density is not None:
        out = out[out[:, 2] < density]
    return out


def open_mindist(points: np.ndarray, density: float, lo, hi, margin: float):
    """δX and δ̄X of a non-periodic set in the box [lo, hi], queries at least ``margin`` from its border.

    Normalised by ``hex_spacing(density)`` (density = points per unit area). Returns (δX, δ̄X, count).
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, float)[:, :2]
    tree = cKDTree(p)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    q = np.all((p >= lo + margin) & (p <= hi - margin), axis=1)
    d, _ = tree.query(p[q], k=2)
    nn = d[:, 1] / hex_spacing(density)
    return float(nn.min()), float(nn.mean()), int(q.sum())


def measure_tiling(pt: PointTiles, grid: np.ndarray, density: float | None = None, psi: bool = True) -> dict:
    """δX, δ̄X (and ψ6 when ``core.points.measures`` is available) of a whole tiling, border margin 1 d."""
    g = np.asarray(grid)
    pts = tiling_points(pt, g, density)
    rho = pt.mean_points * (density if density is not None else 1.0)
    margin = hex_spacing(rho)
    dx, dxa, k = open_mindist(pts, rho, (0, 0), (g.shape[1], g.shape[0]), margin)
    out = {"points": int(pts.shape[0]), "delta_x": dx, "avg_delta_x": dxa, "measured": k}
    if psi:
        out.update(_psi6(pts[:, :2]))
    return out


def _psi6(points):
    """ψ6 both ways (thesis bond angles, PSA ring edges) over the open Delaunay triangulation."""
    from .measures import psi6_bond, psi6_psa
    return {"psi6_bond": float(psi6_bond(points, torus=False)),
            "psi6_psa": float(psi6_psa(points, torus=False))}


def worst_case_mindist(pt: PointTiles) -> dict:
    """Exact smallest distance between two points over ALL valid tilings (normalised by d_max).

    Any two points closer than a tile lie in the same tile or in two tiles that are edge or corner
    neighbours; all compatible neighbour pairs are enumerated (C**6 per edge direction, C**7 per
    diagonal). Returns the minimum per kind and overall.
    """
    from scipy.spatial import cKDTree

    c = pt.colors
    dm = hex_spacing(pt.mean_points)
    r = 2.5 * dm
    tiles = np.arange(c ** 4)
    nw, sw, se, ne = tile_corners(tiles, c)
    pts = [pt.tile_points(t) for t in tiles]
    trees = [cKDTree(p) for p in pts]
    res = {}
    res["within"] = min(float(tr.query(p, k=2)[0][:, 1].min()) for tr, p in zip(trees, pts)) / dm

    def pair_min(kind, shift, match):
        best = np.inf
        sx, sy = shift
        for a in tiles:
            pa = pts[a]
            # points of a near the side facing b
            sel = np.ones(len(pa), bool)
            if sx > 0:
                sel &= pa[:, 0] > 1 - r
            if sx < 0:
                sel &= pa[:, 0] < r
            if sy > 0:
                sel &= pa[:, 1] > 1 - r
            qa = pa[sel] - shift
            if not len(qa):
                continue
            for b in tiles[match(a)]:
                d, _ = trees[b].query(qa, k=1, distance_upper_bound=r)
                best = min(best, float(d.min()))
        res[kind] = best / dm

    pair_min("east", (1, 0), lambda a: (nw == ne[a]) & (sw == se[a]))
    pair_min("north", (0, 1), lambda a: (sw == nw[a]) & (se == ne[a]))
    pair_min("northeast", (1, 1), lambda a: sw == ne[a])
    pair_min("northwest", (-1, 1), lambda a: se == nw[a])
    res["overall"] = min(res.values())
    return res


# ----------------------------------------------------------------------------- bundled sets

BUNDLED = (  # (file, colors, n, method, seed); seeds picked with --search (docs/pointtiles.md)
    ("pointtiles_c2_fpo.npz", 2, 128, "fpo", 7),
    ("pointtiles_c2_ccvt.npz", 2, 128, "ccvt", 0),
    ("pointtiles_c3_fpo.npz", 3, 128, "fpo", 6),
)


def bundled_path(colors: int = 2, method: str = "fpo") -> Path:
    return DATA / f"pointtiles_c{int(colors)}_{method}.npz"


def load_bundled(colors: int = 2, method: str = "fpo") -> PointTiles:
    """The shipped point tile set for ``colors`` and ``method`` (validated)."""
    path = bundled_path(colors, method)
    if not path.is_file():
        have = sorted(p.name for p in DATA.glob("pointtiles_*.npz"))
        raise CornerTilesError(f"no bundled point tile set {path.name}; available: {', '.join(have) or 'none'}")
    return load(path)


def random_grid(width, height, colors, seed=0):
    """Tile grid from i.i.d. random corner colors (for validation; the lattice functions live in
    core.tiling.lattice)."""
    from ..tiling.tiles import tiles_from_corners
    rng = np.random.default_rng(seed)
    return tiles_from_corners(rng.integers(0, colors, (height + 1, width + 1)), colors)


def quality_report(pt: PointTiles, size: int = 16, seed: int = 0) -> dict:
    """Figures stored in the header: single tile, random tiling, lattice tilings, worst case."""
    from ..tiling.tiles import tiles_from_corners
    q = {"worst_case_delta_x": worst_case_mindist(pt)["overall"]}
    q["random_16x16"] = measure_tiling(pt, random_grid(size, size, pt.colors, seed))
    q["constant_16x16"] = measure_tiling(pt, tiles_from_corners(np.zeros((size + 1, size + 1), int), pt.colors))
    from ..tiling.lattice import tile_grid
    for mode in ("deterministic", "stochastic"):
        q[f"{mode}_16x16"] = measure_tiling(pt, tile_grid(0, 0, size, size, pt.colors, mode, seed))
    for rho in (0.5, 0.25, 0.125):
        q[f"random_16x16_density_{rho}"] = measure_tiling(pt, random_grid(size, size, pt.colors, seed), rho)
    return q


def search_seeds(name: str, seeds, progress=print) -> list[dict]:
    """Build bundled set ``name`` with each of ``seeds`` and measure what matters for choosing one:
    the worst-case δX over every tiling, and δX / δ̄X of a random 16x16 tiling thinned to 50 %, 25 %
    and 12.5 %. Returns one dict per seed (also printed); nothing is written."""
    (c, n, method), = [(c, n, m) for nm, c, n, m, _ in BUNDLED if nm == name]
    grid = random_grid(16, 16, c, seed=5)
    rows = []
    for sd in seeds:
        pt = build(c, n, method, seed=int(sd))
        row = {"seed": int(sd), "worst": worst_case_mindist(pt)["overall"]}
        for rho in (0.5, 0.25, 0.125):
            m = measure_tiling(pt, grid, rho)
            row[rho] = (m["delta_x"], m["avg_delta_x"])
        rows.append(row)
        progress(f"{name} seed {sd}: every tiling δX {row['worst']:.3f}; thinned δX / δ̄X "
                 + ", ".join(f"{rho:g}: {row[rho][0]:.3f} / {row[rho][1]:.3f}" for rho in (0.5, 0.25, 0.125)))
    return rows


def rebuild(out_dir: Path = DATA, which=None, progress=print) -> list[Path]:
    written = []
    for name, c, n, method, seed in BUNDLED:
        if which and name not in which:
            continue
        progress(f"building {name} (C={c}, n={n}, {method}, seed {seed})")
        pt = build(c, n, method, seed=seed, progress=lambda m: progress("  " + m))
        pt.quality = _rounded(quality_report(pt))
        written.append(save(pt, Path(out_dir) / name))
        progress(f"  wrote {written[-1]} ({written[-1].stat().st_size / 1024:.0f} KiB), "
                 f"worst case δX {pt.quality['worst_case_delta_x']:.3f}")
    return written


def _rounded(obj):
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    if isinstance(obj, float):
        return round(obj, 4)
    return obj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m core.points.tiled", description=__doc__.split("\n")[0])
    ap.add_argument("--rebuild", action="store_true", help="regenerate the bundled sets in core/data/")
    ap.add_argument("--only", nargs="*", help="file names to rebuild (default: all)")
    ap.add_argument("--out-dir", default=str(DATA))
    ap.add_argument("--search", type=int, metavar="K",
                    help="build seeds 0..K-1 of each set (or --only) and print their figures; writes nothing")
    args = ap.parse_args(argv)
    if not args.rebuild and not args.search:
        ap.print_help()
        return 2
    known = [name for name, *_ in BUNDLED]
    unknown = sorted(set(args.only or ()) - set(known))
    if unknown:
        print(f"error: unknown set(s) {', '.join(unknown)}; known: {', '.join(known)}", file=sys.stderr)
        return 2
    if args.search:
        if args.search < 1:
            print("error: --search needs at least 1 seed", file=sys.stderr)
            return 2
        for name in args.only or known:
            search_seeds(name, range(args.search))
        return 0
    rebuild(Path(args.out_dir), args.only)
    return 0


if __name__ == "__main__":
    sys.exit(main())
