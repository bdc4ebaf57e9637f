# SPDX-License-Identifier: GPL-3.0-or-later
"""Measures of a corner tiling: same-color clusters, color statistics, local repetition."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .tiles import tiles_from_corners


def cluster_sizes(corners: np.ndarray) -> np.ndarray:
    """Sizes of all 4-connected same-color clusters of a corner-color grid."""
    k = np.asarray(corners)
    sizes = []
    for c in np.unique(k):
        lab, n = ndimage.label(k == c)  # default structure = 4-connectivity
        if n:
            sizes.append(np.bincount(lab.ravel())[1:])
    return np.concatenate(sizes) if sizes else np.zeros(0, np.int64)


def cluster_stats(corners: np.ndarray, colors: int) -> dict:
    """Cluster sizes (mean, 99th percentile, max), color frequencies, adjacent color-pair frequencies."""
    k = np.asarray(corners)
    s = cluster_sizes(k)
    freq = np.bincount(k.ravel(), minlength=colors) / k.size
    pairs = np.zeros((colors, colors))
    for a, b in ((k[:, :-1], k[:, 1:]), (k[:-1, :], k[1:, :])):
        np.add.at(pairs, (a.ravel(), b.ravel()), 1)
    pairs = pairs + pairs.T
    pairs /= pairs.sum()
    return {
        "cluster_mean": float(s.mean()),
        "cluster_p99": float(np.percentile(s, 99)),
        "cluster_max": int(s.max()),
        "color_frequency": freq,
        "pair_frequency": pairs,
        "equal_neighbour_fraction": float(np.trace(pairs)),
    }


def repetition(tiles: np.ndarray, colors: int, radius: int = 32) -> dict:
    """Fraction of cells whose tile equals the tile at offset (dx, dy), for all offsets within +-radius.

    Returns the worst offset, its fraction, that fraction relative to chance (1/C^4), and the full
    (2r+1, 2r+1) table (row = dy + r, column = dx + r; the zero offset is NaN). Offsets (dx, dy) and
    (-dx, -dy) compare the same pairs.
    """
    t = np.asarray(tiles)
    h, w = t.shape
    table = np.full((2 * radius + 1, 2 * radius + 1), np.nan)
    for dy in range(-radius, radius + 1):
        for dx in range(0, radius + 1):
            if dx == 0 and dy <= 0:
                continue
            a = t[max(0, dy) : h + min(0, dy), max(0, dx) : w + min(0, dx)]
            b = t[max(0, -dy) : h + min(0, -dy), max(0, -dx) : w + min(0, -dx)]
            f = float(np.mean(a == b))
            table[dy + radius, dx + radius] = f
            table[radius - dy, radius - dx] = f
    r, c = np.unravel_index(np.nanargmax(table), table.shape)
    worst = float(table[r, c])
    return {"worst_offset": (int(c - radius), int(r - radius)), "worst_fraction": worst,
            "chance": 1.0 / colors ** 4, "worst_vs_chance": worst * colors ** 4, "table": table}


def tiling_report(corners: np.ndarray, colors: int, radius: int = 32) -> dict:
    """Cluster statistics and repetition of a corner grid (both measures of issue #2)."""
    out = cluster_stats(corners, colors)
    out.update(repetition(tiles_from_corners(corners, colors), colors, radius))
    return out


# ----------------------------------------------------------------------------- local structure
#
# Measures of *local* order in a corner-color grid (issue #12): a coloring can have small same-color
# clusters and no global repetition and still be locally periodic, e.g. checkerboard domains where
# c(p) = c(p + (1, 1)) and 4-neighbours alternate. Grids are indexed [row, column] = [j, i]; an offset
# d = (dx, dy) is dx columns east and dy rows north. Regions are 4-connected.

def _shifted_pair(k: np.ndarray, d: tuple[int, int]):
    """``(a, b)`` views of ``k`` with ``b[p] = k[p + d]`` over the points where both exist."""
    dx, dy = d
    h, w = k.shape
    a = k[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)]
    b = k[max(0, dy) : h + min(0, dy) or None, max(0, dx) : w + min(0, dx) or None]
    return a, b


def region_sizes(mask: np.ndarray) -> np.ndarray:
    """Sizes of the 4-connected regions of a boolean mask (empty array if none)."""
    lab, n = ndimage.label(np.asarray(mask, bool))
    return np.bincount(lab.ravel())[1:] if n else np.zeros(0, np.int64)


def checkerboard_mask(corners: np.ndarray) -> np.ndarray:
    """Lattice points p whose 2x2 block p, p+(1,0), p+(0,1), p+(1,1) is a checkerboard.

    Checkerboard: ``c(p) = c(p+(1,1))``, ``c(p+(1,0)) = c(p+(0,1))`` and ``c(p) != c(p+(1,0))``.
    Shape (H-1, W-1); entry [r, c] is the block with its SW corner at grid point [r, c]. For i.i.d.
    uniform colors a block is a checkerboard with probability (C-1)/C**3.
    """
    k = np.asarray(corners)
    sw, se, nw, ne = k[:-1, :-1], k[:-1, 1:], k[1:, :-1], k[1:, 1:]
    return (sw == ne) & (se == nw) & (sw != se)


def checkerboard_domains(corners: np.ndarray) -> dict:
    """Checkerboard domains: 4-connected regions of checkerboard 2x2 blocks (:func:`checkerboard_mask`).

    A perfect n x n checkerboard of lattice points is one domain of (n-1)**2 blocks. Returns the
    fraction of checkerboard blocks and the mean and largest domain size (in blocks).
    """
    m = checkerboard_mask(corners)
    s = region_sizes(m)
    return {"checker_fraction": float(m.mean()), "checker_mean": float(s.mean()) if s.size else 0.0,
            "checker_max": int(s.max()) if s.size else 0}


def small_offsets(radius: int = 3) -> list[tuple[int, int]]:
    """Offsets d with |dx|, |dy| <= radius, d != 0, one of each pair {d, -d} (they compare the same pairs)."""
    return [(dx, dy) for dy in range(-radius, radius + 1) for dx in range(0, radius + 1)
            if (dx, dy) > (0, 0) or (dx == 0 and dy > 0)]


def equal_fraction(grid: np.ndarray, d: tuple[int, int]) -> float:
    """P(g(p) = g(p + d)) over the grid."""
    a, b = _shifted_pair(np.asarray(grid), d)
    return float(np.mean(a == b))


def periodic_regions(grid: np.ndarray, offsets=None) -> dict:
    """Locally periodic regions: for each offset d, the 4-connected regions where ``g(p) = g(p + d)``.

    ``grid`` holds corner colors or tile indices. A region of n points where g equals its value at
    +d is a patch of the tiling that repeats with period d (a checkerboard domain is part of the
    region of d = (1, 1) and of (2, 0)). Returns per offset ``{d: (fraction, largest region)}`` and
    the worst offset by largest region. For i.i.d. colors the mask is (pairwise) an independent
    site percolation of density 1/C (1/C**4 for tiles): compare with :func:`iid_reference`.
    """
    g = np.asarray(grid)
    offsets = small_offsets() if offsets is None else [tuple(d) for d in offsets]
    per = {}
    for d in offsets:
        a, b = _shifted_pair(g, d)
        m = a == b
        s = region_sizes(m)
        per[d] = (float(m.mean()), int(s.max()) if s.size else 0)
    worst = max(per, key=lambda d: per[d][1])
    return {"offsets": per, "periodic_max": per[worst][1], "periodic_worst_offset": worst}


ANISOTROPY_OFFSETS = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 2), (2, 1), (1, 2), (2, -1), (1, -2),
                      (2, 2), (2, -2), (3, 0), (0, 3))


def _square_class(d):
    """The class of d under the 8 symmetries of the square (sorted absolute values)."""
    return tuple(sorted((abs(d[0]), abs(d[1]))))


def direction_stats(corners: np.ndarray, offsets=ANISOTROPY_OFFSETS) -> dict:
    """Equal-color probabilities P(c(p) = c(p+d)) per offset, and two isotropy figures.

    ``symmetry_spread``: the largest difference between offsets related by a symmetry of the square
    ((1,0) vs (0,1), (1,1) vs (1,-1), ...); an isotropic function has 0 up to sampling noise.
    ``axis_diagonal``: P(equal at a diagonal neighbour) / P(equal at an axis neighbour) for the 8
    nearest neighbours: 1 when the function does not prefer the diagonal (as i.i.d. colors).
    """
    k = np.asarray(corners)
    eq = {tuple(d): equal_fraction(k, d) for d in offsets}
    classes: dict = {}
    for d, v in eq.items():
        classes.setdefault(_square_class(d), []).append(v)
    spread = max(max(v) - min(v) for v in classes.values())
    axis = np.mean([eq[d] for d in eq if _square_class(d) == (0, 1)])
    diag = np.mean([eq[d] for d in eq if _square_class(d) == (1, 1)])
    return {"equal": eq, "symmetry_spread": float(spread), "axis_equal": float(axis), "diagonal_equal": float(diag),
            "axis_diagonal": float(diag / axis) if axis > 0 else float("inf")}


# ndimage structures connecting a point with its two neighbours along each direction (structure
# index [r, c] is the offset (row r-1, column c-1); rows grow north, so (1, 1) is [r+1, c+1])
RUN_DIRECTIONS = {(1, 0): np.array([[0, 0, 0], [1, 1, 1], [0, 0, 0]]),
                  (0, 1): np.array([[0, 1, 0], [0, 1, 0], [0, 1, 0]]),
                  (1, 1): np.eye(3, dtype=int),
                  (1, -1): np.eye(3, dtype=int)[::-1]}


def runs(corners: np.ndarray) -> dict:
    """Longest and mean run of one color along rows (1,0), columns (0,1) and both diagonals.

    A run is a maximal line of consecutive lattice points of one color in one direction. For i.i.d.
    colors the mean run is C/(C-1) in every direction.
    """
    k = np.asarray(corners)
    out = {}
    for d, st in RUN_DIRECTIONS.items():
        sizes = []
        for c in np.unique(k):
            lab, n = ndimage.label(k == c, structure=st)
            if n:
                sizes.append(np.bincount(lab.ravel())[1:])
        s = np.concatenate(sizes)
        out[d] = (float(s.mean()), int(s.max()))
    return out


def tile_frequency_range(corners: np.ndarray, colors: int) -> tuple[float, float]:
    """Smallest and largest tile frequency relative to uniform (1/C**4) over all C**4 tiles (0 if a
    tile never occurs). Anti-correlated colors make tiles with equal corners rarer."""
    t = tiles_from_corners(np.asarray(corners), colors)
    f = np.bincount(t.ravel(), minlength=colors ** 4) / t.size * colors ** 4
    return float(f.min()), float(f.max())


def local_report(corners: np.ndarray, colors: int, offsets=None) -> dict:
    """Everything local of a corner grid: clusters, checkerboard domains, locally periodic regions of
    corners and of tiles, runs and direction statistics (issue #12)."""
    k = np.asarray(corners)
    out = {k_: v for k_, v in cluster_stats(k, colors).items()
           if k_.startswith("cluster") or k_ == "equal_neighbour_fraction"}
    out.update(checkerboard_domains(k))
    pr = periodic_regions(k, offsets)
    out.update(periodic_max=pr["periodic_max"], periodic_worst_offset=pr["periodic_worst_offset"],
               periodic_offsets=pr["offsets"])
    pt = periodic_regions(tiles_from_corners(k, colors), offsets)
    out.update(tile_periodic_max=pt["periodic_max"], tile_periodic_worst_offset=pt["periodic_worst_offset"])
    out["tile_freq_min"], out["tile_freq_max"] = tile_frequency_range(k, colors)
    out["runs"] = runs(k)
    out["run_max"] = max(v[1] for v in out["runs"].values())
    out.update(direction_stats(k))
    return out


def iid_reference(shape, colors: int, seeds=(0, 1, 2), offsets=None) -> dict:
    """:func:`local_report` of i.i.d. uniform colors (numpy's generator) of the same shape: the mean
    over ``seeds`` of every scalar figure, the baseline the local measures are compared with."""
    reps = [local_report(np.random.default_rng(s).integers(0, colors, shape), colors, offsets) for s in seeds]
    return {k: float(np.mean([r[k] for r in reps])) for k, v in reps[0].items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)}
