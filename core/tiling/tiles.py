# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner tiles: the index <-> corner-color convention, complete and pruned tile sets.

Convention (docs/architecture.md): cell (i, j) has corners SW=(i,j), SE=(i+1,j), NW=(i,j+1), NE=(i+1,j+1) and

    index = NW + C*SW + C**2*SE + C**3*NE,    every color in 0..C-1.

With this digit order the thesis' 2-color packing (rows north to south ``2 12 7 6 / 5 14 15 11 /
8 9 13 3 / 0 4 10 1``) is a valid toroidal packing.
"""

from __future__ import annotations

import numpy as np

from ..errors import CornerTilesError

MIN_COLORS = 2
MAX_COLORS = 8


def check_colors(colors, lo: int = MIN_COLORS, hi: int = MAX_COLORS) -> int:
    """Validate a number of corner colors and return it as int."""
    try:
        c = int(colors)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the number of colors must be a whole number, not {colors!r}") from None
    if c != colors or not lo <= c <= hi:
        raise CornerTilesError(f"the number of colors must be between {lo} and {hi}, not {colors}")
    return c


def tile_index(nw, sw, se, ne, colors: int):
    """Tile index from the four corner colors (scalars or arrays)."""
    c = colors
    return np.asarray(nw) + c * np.asarray(sw) + c * c * np.asarray(se) + c * c * c * np.asarray(ne)


def tile_corners(index, colors: int):
    """Inverse of :func:`tile_index`: ``(nw, sw, se, ne)``."""
    t = np.asarray(index)
    c = colors
    return t % c, (t // c) % c, (t // (c * c)) % c, (t // (c * c * c)) % c


def tiles_from_corners(corners: np.ndarray, colors: int) -> np.ndarray:
    """Tile indices of a corner-color grid (rows = j from south to north, columns = i).

    ``corners`` has shape (H+1, W+1); the result has shape (H, W), cell (r, c) having SW corner
    ``corners[r, c]``.
    """
    k = np.asarray(corners)
    sw, se = k[:-1, :-1], k[:-1, 1:]
    nw, ne = k[1:, :-1], k[1:, 1:]
    return tile_index(nw, sw, se, ne, colors)


def pruned_tile_set(colors: int, allowed_pairs: np.ndarray) -> np.ndarray:
    """Tiles all of whose six corner pairs may share a tile.

    ``allowed_pairs`` is a symmetric (C, C) boolean matrix; ``allowed_pairs[a, b]`` says colors a and b
    can occur on corners of the same tile (the diagonal says whether a color can occur twice, which is
    always true for a color that occurs at all).
    """
    c = check_colors(colors)
    ok = np.asarray(allowed_pairs, bool)
    if ok.shape != (c, c):
        raise CornerTilesError(f"allowed_pairs must be a {c}x{c} matrix, got shape {ok.shape}")
    t = np.arange(c ** 4)
    nw, sw, se, ne = tile_corners(t, c)
    keep = np.ones(t.shape, bool)
    for a, b in ((nw, sw), (nw, se), (nw, ne), (sw, se), (sw, ne), (se, ne)):
        keep &= ok[a, b]
    return t[keep]
