# SPDX-License-Identifier: GPL-3.0-or-later
"""CPU reference renderer of a texture tile set: the oracle for the shader nodes.

Sampling convention (exactly what a GPU / Cycles image lookup of the atlas does):

* Output image ``(H*K, W*K, components)`` float64, row 0 at the top (north), ``K = px_per_cell``.
  Values are the atlas' stored values divided by 255 (8 bit) or 65535 (16 bit); no color-space
  conversion (an sRGB atlas gives sRGB-encoded values).
* Output pixel (x, y) (y counted from the top) is sampled at its **centre**: lattice coordinates
  ``u = i0 + (x + 0.5) / K`` and ``v = j0 + H - (y + 0.5) / K`` (v grows north). Cell
  ``(i, j) = (floor u, floor v)``, tile-local ``fx = u - i``, ``fy = v - j`` in [0, 1).
* Tile index from the lattice (``core.tiling.lattice.tile_grid``), packing position (row r from the north,
  column c) from the tile set's packing.
* Atlas texel space with v up (as a GPU texture / Blender image with origin bottom-left):
  ``X = c*cell + G + fx*T`` and ``V = (M - 1 - r)*cell + G + fy*T`` (M = C^2 cells per side,
  cell = T + 2G), in texels from the left / bottom edge. In image rows from the top, V corresponds to
  ``y_top = M*cell - V = r*cell + G + (1 - fy)*T``.
* ``filter="nearest"`` (Blender "Closest"): texel column ``floor(X)``, texel row from the bottom
  ``floor(V)`` (image row from the top ``M*cell - 1 - floor(V)``), wrapped (REPEAT).
* ``filter="bilinear"`` (Blender "Linear", no mipmaps): taps at ``floor(X - 0.5)`` and ``+1``, weight
  ``frac(X - 0.5)``, the same in V, taps wrapped around the atlas (REPEAT). Taps that leave the tile
  land in the gutter or, with G = 0, in the neighbouring packing tile; both hold content that is
  identical to what every valid neighbour has next to that border (the build keeps a margin of
  m >= 1 px at each border that depends only on the border's corner colors), so a bilinear tap half a
  texel outside the tile is exactly right.

Modes: "stochastic", "deterministic" (and "semi" with a probability) from ``core.tiling.lattice``;
"periodic" colors every lattice point 0, so the single tile 0 (all corners color 0, which tiles with
itself) repeats: a seamless periodic texture made from the same example at the same scale, the
baseline for repetition.
"""

from __future__ import annotations

import numpy as np

from ..errors import CornerTilesError
from ..tiling.formula import mode_name
from .tileset_io import TileSet, read_tileset

#: The corner-color modes of ``core.tiling.formula`` and, for comparison, ``periodic`` (one tile everywhere).
MODES = ("deterministic", "stochastic", "semi-stochastic", "periodic")


def preview_mode(mode) -> str | None:
    """The one name of a preview mode (``core.tiling.formula.mode_name`` spellings, or ``periodic``), or None."""
    return "periodic" if isinstance(mode, str) and mode.strip().lower() == "periodic" else mode_name(mode)
FILTERS = ("nearest", "bilinear")


def _load(tileset) -> TileSet:
    return tileset if isinstance(tileset, TileSet) else read_tileset(tileset)


def tile_grid_for(tileset: TileSet, cells, origin, mode: str, seed: int, probability=None) -> np.ndarray:
    """(H, W) tile indices, array row = j - j0 (row 0 = south)."""
    w, h = (int(v) for v in cells)
    i0, j0 = (int(v) for v in origin)
    name = preview_mode(mode)
    if name is None:
        raise CornerTilesError(f"unknown preview mode {mode!r}; use one of {', '.join(MODES)}")
    mode = name
    if mode == "periodic":
        return np.zeros((h, w), np.int64)
    from ..tiling.lattice import tile_grid
    if mode == "semi-stochastic":
        return np.asarray(tile_grid(i0, j0, w, h, tileset.colors, mode, seed, probability=probability), np.int64)
    return np.asarray(tile_grid(i0, j0, w, h, tileset.colors, mode, seed), np.int64)


def render_tiles(tileset, tiles: np.ndarray, px_per_cell: int, filter: str = "nearest",
                 channel: str = "color") -> np.ndarray:
    """Render an explicit tile grid (rows = j from south to north, as ``tile_grid`` returns)."""
    ts = _load(tileset)
    if filter not in FILTERS:
        raise CornerTilesError(f"unknown filter {filter!r}; use nearest or bilinear")
    k = int(px_per_cell)
    if k < 1:
        raise CornerTilesError(f"the scale must be at least 1 pixel per cell, not {px_per_cell}")
    tiles = np.asarray(tiles, np.int64)
    h, w = tiles.shape
    if h * w * k * k > 200_000_000:
        raise CornerTilesError(f"a preview of {w * k}x{h * k} px is too large")
    if channel not in ts.images:
        raise CornerTilesError(f"the tile set has no channel {channel!r} (has {', '.join(ts.images)})")
    raw = ts.images[channel]
    atlas = raw.astype(np.float64) / (65535.0 if raw.dtype == np.uint16 else 255.0)
    ah, aw = atlas.shape[:2]
    M, T, G, cell = ts.colors ** 2, ts.tile_size, ts.gutter, ts.cell_size
    lut = ts.lut
    s = (np.arange(k) + 0.5) / k                      # sub-cell pixel centres
    # output column x -> cell column x // k, fx = s[x % k]; output row y (top) -> cell row from the
    # north y // k, fy = 1 - s[y % k]
    fx = np.tile(s, w)
    fy = np.tile(1.0 - s, h)
    col_cell = np.repeat(np.arange(w), k)
    row_cell = h - 1 - np.repeat(np.arange(h), k)     # array row (south = 0) of each output row
    t = tiles[row_cell[:, None], col_cell[None, :]]   # (H*k, W*k)
    pr, pc = lut[t, 0], lut[t, 1]
    if (pr < 0).any():
        raise CornerTilesError("the tile grid uses tiles that are not in the tile set")
    X = pc * cell + G + fx[None, :] * T
    V = (M - 1 - pr) * cell + G + fy[:, None] * T
    if filter == "nearest":
        xi = np.floor(X).astype(np.int64) % aw
        yi = (ah - 1 - np.floor(V).astype(np.int64)) % ah
        return atlas[yi, xi]
    xs, vs = X - 0.5, V - 0.5
    x0 = np.floor(xs)
    v0 = np.floor(vs)
    ax = (xs - x0)[..., None]
    av = (vs - v0)[..., None]
    x0 = x0.astype(np.int64)
    v0 = v0.astype(np.int64)
    xa, xb = x0 % aw, (x0 + 1) % aw
    ya, yb = (ah - 1 - v0) % ah, (ah - 1 - (v0 + 1)) % ah   # rows from the top of v0 and v0 + 1
    return ((1 - av) * ((1 - ax) * atlas[ya, xa] + ax * atlas[ya, xb])
            + av * ((1 - ax) * atlas[yb, xa] + ax * atlas[yb, xb]))


def render(tileset, cells=(8, 8), origin=(0, 0), px_per_cell: int = 64, mode: str = "deterministic",
           seed: int = 0, filter: str = "nearest", channel: str = "color", probability=None) -> np.ndarray:
    """Render W x H cells starting at lattice point ``origin`` = (i0, j0) (the south-west corner).

    Returns a float array ``(H*px_per_cell, W*px_per_cell, components)``, row 0 = north; see the
    module docstring for the exact sampling convention.
    """
    ts = _load(tileset)
    w, h = (int(v) for v in cells)
    if w < 1 or h < 1:
        raise CornerTilesError(f"the preview needs at least 1x1 cells, not {w}x{h}")
    tiles = tile_grid_for(ts, (w, h), origin, mode, seed, probability)
    return render_tiles(ts, tiles, px_per_cell, filter, channel)
