# SPDX-License-Identifier: GPL-3.0-or-later
"""Color distribution functions on the integer lattice, evaluated with numpy.

A color distribution function maps lattice point (i, j) to a corner color in 0..C-1; cell (i, j) is
the corner tile with corners SW=(i,j), SE=(i+1,j), NW=(i,j+1), NE=(i+1,j+1) (docs/architecture.md). The math
itself lives in :mod:`core.tiling.formula` and is shared with the shader and geometry nodes; this module
evaluates it on int64 arrays and adds the user-facing pieces (validation, probability maps, grids).

Modes:

* ``"stochastic"``: an i.i.d.-like uniform color per point (integer hash, period 2039 cells).
* ``"deterministic"``: ours, in the spirit of the thesis' deterministic tilings: corner colors
  spread evenly with small same-color clusters and no local repetition (see docs/tiling.md).
* ``"semi-stochastic"`` (also spelled ``"semi"``): colors drawn with per-point probabilities from a
  :class:`ProbabilityMap` (or a callable), by inverse-CDF sampling of a per-point hash.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .. import validate

from . import formula
from ..errors import CornerTilesError
from .tiles import check_colors, pruned_tile_set

MODES = formula.MODES
WEIGHT_LEVELS = 255  # probabilities are quantised to k/255 (what 8-bit maps and nodes carry exactly)


def check_seed(seed) -> int:
    """A core seed (:func:`core.validate.seed`)."""
    return validate.seed(seed, "the seed")


def check_mode(mode: str) -> str:
    """The one name of a tiling mode (:func:`core.validate.tiling_mode`)."""
    return validate.tiling_mode(mode, "the tiling mode")


class ProbabilityMap:
    """Per-color probability images stretched over a rectangle of the lattice.

    ``images``: array (C, H, W) of values >= 0 (row 0 = north edge, as images are stored), one
    image per color. ``extent = (i0, j0, i1, j1)``: lattice rectangle the images cover; lattice
    point (i, j) reads the pixel containing ((i - i0)/(i1 - i0), (j - j0)/(j1 - j0)) (clamped at the
    borders). Values are normalised per point and quantised to integer weights 0..255.
    """

    def __init__(self, images, extent):
        arr = np.asarray(images, dtype=np.float64)
        if arr.ndim != 3 or arr.shape[0] < 2:
            raise CornerTilesError("probability maps must be one 2-D image per color (at least two colors)")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise CornerTilesError("probability maps must hold finite values >= 0")
        i0, j0, i1, j1 = (float(v) for v in extent)
        if not all(np.isfinite((i0, j0, i1, j1))):
            raise CornerTilesError(f"the probability map extent {tuple(extent)} must be finite")
        if not (i1 > i0 and j1 > j0):
            raise CornerTilesError(f"the probability map extent {tuple(extent)} is empty")
        self.colors = arr.shape[0]
        self.extent = (i0, j0, i1, j1)
        self.weights = quantise_weights(arr)  # (C, H, W) ints

    def __call__(self, i, j):
        c, h, w = self.weights.shape
        i0, j0, i1, j1 = self.extent
        col = np.clip(np.floor((np.asarray(i) - i0) / (i1 - i0) * w), 0, w - 1).astype(np.int64)
        row_from_south = np.clip(np.floor((np.asarray(j) - j0) / (j1 - j0) * h), 0, h - 1).astype(np.int64)
        return self.weights[:, h - 1 - row_from_south, col]

    def covers_whole_cells(self) -> bool:
        """Is the extent whole lattice points with every pixel covering whole cells (spans a multiple
        of the image size)? Then each lattice point reads one pixel exactly (what node lookups need)."""
        c, h, w = self.weights.shape
        i0, j0, i1, j1 = self.extent
        return all(lo == int(lo) and hi == int(hi) and (hi - lo) % n == 0
                   for lo, hi, n in ((i0, i1, w), (j0, j1, h)))

    def on_lattice(self, max_points: int = 2048 * 2048) -> "ProbabilityMap":
        """The same map with one pixel per lattice point: equal weights at every lattice point.

        Lattice points outside the extent read the border pixels (clamping), so sampling the points
        ``floor(i0) .. ceil(i1)`` (and likewise in j) and clamping to those is exact. Returns ``self``
        when it already :meth:`covers_whole_cells`.
        """
        if self.covers_whole_cells():
            return self
        i0, j0, i1, j1 = self.extent
        a, b = int(np.floor(i0)), int(np.ceil(i1))
        c, d = int(np.floor(j0)), int(np.ceil(j1))
        n, m = b - a + 1, d - c + 1
        if n * m > max_points:
            raise CornerTilesError(
                f"the probability map covers {n} x {m} lattice points, more than {max_points} at one weight "
                "per point; use whole-number extents that are a multiple of the image size, or a smaller extent")
        jj, ii = np.mgrid[d:c - 1:-1, a:b + 1]  # row 0 = north, as images are stored
        return ProbabilityMap(self(ii, jj).astype(np.float64), (a, c, b + 1, d + 1))


def quantise_weights(p) -> np.ndarray:
    """Integer weights 0..255 from probabilities (C, ...): normalised so the largest is 255."""
    p = np.asarray(p, dtype=np.float64)
    top = p.max(axis=0, keepdims=True)
    scaled = np.divide(p, top, out=np.zeros_like(p), where=top > 0)
    return np.floor(scaled * WEIGHT_LEVELS + 0.5).astype(np.int64)


def _weights_at(probability, i, j, colors):
    if probability is None:
        raise CornerTilesError("semi-stochastic tilings need a color probability function or maps")
    if isinstance(probability, ProbabilityMap):
        w = probability(i, j)
    elif callable(probability):
        w = quantise_weights(probability(i, j))
    else:
        raise CornerTilesError("the probability must be a ProbabilityMap or a callable f(i, j) -> (C, ...)")
    if w.shape[0] != colors:
        raise CornerTilesError(f"the probability function gives {w.shape[0]} colors, the tiling has {colors}")
    return [w[c] for c in range(colors)]


def corner_colors(i, j, colors: int, mode: str = "deterministic", seed: int = 0,
                  probability: ProbabilityMap | Callable | None = None) -> np.ndarray:
    """Corner color at lattice point(s) (i, j); any integers, any broadcastable shapes."""
    c = check_colors(colors)
    mode = check_mode(mode)
    s = np.int64(check_seed(seed))
    ii = np.asarray(i, dtype=np.int64)
    jj = np.asarray(j, dtype=np.int64)
    ii, jj = np.broadcast_arrays(ii, jj)
    weights = _weights_at(probability, ii, jj, c) if mode == "semi-stochastic" else None
    return np.asarray(formula.corner_color(formula.NP, ii, jj, c, mode, s, weights), dtype=np.int64)


def corner_grid(i0: int, j0: int, width: int, height: int, colors: int, mode: str = "deterministic",
                seed: int = 0, probability=None) -> np.ndarray:
    """Corner colors of the lattice points of ``width x height`` cells from cell (i0, j0).

    Shape (height+1, width+1); array row r is lattice row j0 + r (rows grow north), column c is
    i0 + c.
    """
    _check_size(width, height)
    check_origin(i0, j0, width, height)
    mode = check_mode(mode)
    nx, ny = width + 1, height + 1
    band = max(1, BAND_POINTS // nx)  # rows per band: arrays that fit the CPU cache
    return np.concatenate([_corner_rows(i0, j0 + r, nx, min(band, ny - r), colors, mode, seed, probability)
                           for r in range(0, ny, band)])


# lattice points per band of corner_grid (arrays that fit the CPU cache; measured: 2039² deterministic
# 2.8 s, not 5.4 s in one band, on a loaded 2-core machine)
BAND_POINTS = 1 << 17


def _corner_rows(i0, j0, nx, ny, colors, mode, seed, probability):
    if mode == "deterministic":
        return _deterministic_grid(i0, j0, nx, ny, colors, seed)
    j, i = np.mgrid[j0 : j0 + ny, i0 : i0 + nx]
    return corner_colors(i, j, colors, mode, seed, probability)


def _deterministic_grid(i0, j0, nx, ny, colors, seed):
    """Deterministic colors of an nx x ny block of lattice points, hashing every point once.

    Same formula functions as :func:`corner_colors` (tests hold them equal), composed so that the
    field of a padded block is computed once and sliced for the neighbours (one hash per point instead
    of one per stencil point).
    """
    c = check_colors(colors)
    ops = formula.NP
    offsets = formula.hash_offsets(ops, np.int64(check_seed(seed)), formula.STREAM_DETERMINISTIC)
    r = formula.DET_RADIUS
    jp, ip = np.mgrid[j0 - r : j0 + ny + r, i0 - r : i0 + nx + r].astype(np.int64)
    a, b = formula.deterministic_field(ops, ip, jp, offsets)

    def at(dx, dy):
        sl = (slice(r + dy, r + dy + ny), slice(r + dx, r + dx + nx))
        return a[sl], b[sl]

    i, j = ip[r:-r, r:-r], jp[r:-r, r:-r]
    out = formula.deterministic_from_field(ops, i, j, c, at(0, 0), [at(dx, dy) for dx, dy in formula.DET_NEIGHBOURS])
    return np.asarray(out, dtype=np.int64)


def tile_grid(i0: int, j0: int, width: int, height: int, colors: int, mode: str = "deterministic",
              seed: int = 0, probability=None) -> np.ndarray:
    """Tile indices of ``width x height`` cells from cell (i0, j0); shape (height, width), row = j - j0."""
    k = corner_grid(i0, j0, width, height, colors, mode, seed, probability)
    c = colors
    return k[1:, :-1] + c * k[:-1, :-1] + c * c * k[:-1, 1:] + c ** 3 * k[1:, 1:]


def cell_tiles(i, j, colors: int, mode: str = "deterministic", seed: int = 0, probability=None) -> np.ndarray:
    """Tile index of cell(s) (i, j) (arrays of any shape)."""
    ii = np.asarray(i, dtype=np.int64)
    jj = np.asarray(j, dtype=np.int64)
    sw = corner_colors(ii, jj, colors, mode, seed, probability)
    se = corner_colors(ii + 1, jj, colors, mode, seed, probability)
    nw = corner_colors(ii, jj + 1, colors, mode, seed, probability)
    ne = corner_colors(ii + 1, jj + 1, colors, mode, seed, probability)
    return nw + colors * sw + colors ** 2 * se + colors ** 3 * ne




def check_origin(i0, j0, width=0, height=0):
    for name, v, extent in (("i", i0, width), ("j", j0, height)):
        if int(v) != v or abs(int(v)) + int(extent) + 2 > formula.COORD_LIMIT_CORE:
            raise CornerTilesError(
                f"lattice coordinate {name} = {v} is out of range (|{name}| must stay below 2**40; "
                f"shader and geometry nodes take |i|, |j| up to {formula.COORD_LIMIT_NODES:,})")


def _check_size(width, height, limit: int = 1 << 28):
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise CornerTilesError(f"the window size must be positive whole numbers, not {width} x {height}")
    if (width + 1) * (height + 1) > limit:
        raise CornerTilesError(f"a {width} x {height} window is too large to compute at once; split it up")


# ----------------------------------------------------------------------------- pruning

def possible_pairs(probability: ProbabilityMap, colors: int) -> np.ndarray:
    """Which colors can share a tile under a probability map: (C, C) bool matrix.

    Two colors can meet on one tile when both have a non-zero weight at lattice points within one
    cell of each other (the 2x2 corner window of some cell). Computed on the map's pixel grid, with
    a one-pixel dilation so neighbouring pixels' colors count as able to meet.
    """
    from scipy import ndimage

    w = probability.weights > 0  # (C, H, W)
    present = np.stack([ndimage.binary_dilation(w[c], structure=np.ones((3, 3), bool)) for c in range(colors)])
    flat = present.reshape(colors, -1).astype(np.int64)
    return (flat @ flat.T) > 0


def pruned_set_for(probability: ProbabilityMap, colors: int) -> dict:
    """Tiles that can occur under a probability map, and the texture memory the pruning saves."""
    pairs = possible_pairs(probability, colors)
    tiles = pruned_tile_set(colors, pairs)
    total = colors ** 4
    return {"pairs": pairs, "tiles": tiles, "count": int(len(tiles)), "complete": total,
            "memory_saved": 1.0 - len(tiles) / total}
