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
