# SPDX-License-Identifier: GPL-3.0-or-later
"""The range of every number the add-on takes, and the checks, in one place.

The UI properties (``addon.properties``, the operators' properties) take their ``min``/``max``
from here, and the scripting API checks its arguments with the functions below where they enter
(``api.build_tileset``, ``materials.add_tiling_material``, ``scatter.add_scatter``), so a value
the panel cannot hold is refused by the API too, with a :class:`CornerTilesError` naming it.

Each check refuses what is not a number of the right kind (None, booleans, NaN, the infinities,
text that is not a number; a fraction where a whole number is needed) and what lies outside its
range. The kind is checked by ``core.validate`` (the validators the CLI uses: a numeric string
such as "4" counts, as on the command line); the ranges are the add-on's own. Seeds and spacings
are checked by their ``core.validate`` validators themselves (``node_seed``, ``spacing``), so a
seed or a spacing is refused in the same words by the CLI, the core and the add-on.

This module imports no bpy (the limits are plain numbers).
"""

from __future__ import annotations

import math

from ..core import validate
from ..core.errors import CornerTilesError
from ..core.tiling.formula import SEED_MAX_NODES  # noqa: F401  (the seed fields' maximum, checked by node_seed)

#: seeds (tile set build, tiling, scatter): 0 .. SEED_MAX_NODES, what node sockets carry exactly
SEED_MIN = 0
#: corner colors of a texture tile set: ``core.texture.build.MAX_TEXTURE_COLORS`` (not imported: the
#: builder pulls in numpy/scipy; tests/test_fuzz_api.py checks they agree)
COLORS_MIN, COLORS_MAX = 2, 4
#: tile size in px: even, ``core.texture.build.MIN_TILE`` .. 4096 (0 in the UI = Auto)
TILE_SIZE_MIN, TILE_SIZE_MAX = 16, 4096
#: atlas gutter in px
GUTTER_MIN, GUTTER_MAX = 0, 64
#: tiles per UV unit of a tiling node (the group's Scale socket goes to 1e5)
SCALE_MIN, SCALE_MAX = 1e-3, 1e5
#: scatter spacing (world units, or UV units in UV mode); the node group's Spacing socket starts at 1e-4
SPACING_MIN, SPACING_MAX = 1e-4, 1e6


def _fmt(v) -> str:
    return f"{v:,}" if isinstance(v, int) else f"{v:g}"


def whole(what: str, value, lo: int, hi: int) -> int:
    """``value`` as an int if it is a whole number in ``lo..hi`` (``core.validate.whole``: a float
    like 3.0 or a numeric string counts; booleans, fractions, NaN and the infinities do not)."""
    try:
        v = validate.whole(value, what)
    except CornerTilesError:
        v = None
    if v is None or not lo <= v <= hi:
        raise CornerTilesError(f"{what} must be a whole number from {_fmt(lo)} to {_fmt(hi)}, not {value!r}")
    return v


def real(what: str, value, lo: float, hi: float, *, lo_open: bool = False) -> float:
    """``value`` as a float if it is a finite number (``core.validate.number``) in ``[lo, hi]``
    (``(lo, hi]`` with ``lo_open``)."""
    try:
        v = validate.number(value, what)
    except CornerTilesError:
        v = math.nan
    if not (math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi):
        low = f"above {_fmt(lo)}" if lo_open else f"from {_fmt(lo)}"
        raise CornerTilesError(f"{what} must be a number {low} to {_fmt(hi)}, not {value!r}")
    return v


def check_seed(seed, what: str = "the seed") -> int:
    """A seed node trees evaluate exactly (``core.validate.node_seed``: 0 .. SEED_MAX_NODES)."""
    return validate.node_seed(seed, what)


def check_colors(colors):
    """Corner colors of a texture tile set, or None (the builder's default)."""
    return None if colors is None else whole("the number of colors", colors, COLORS_MIN, COLORS_MAX)


def check_tile_size(tile_size):
    """Tile size in px (even, 16..4096), or None (automatic, from the example size)."""
    if tile_size is None:
        return None
    t = whole("the tile size (px)", tile_size, TILE_SIZE_MIN, TILE_SIZE_MAX)
    if t % 2:
        raise CornerTilesError(f"the tile size (px) must be an even number from {TILE_SIZE_MIN} to "
                               f"{TILE_SIZE_MAX}, not {tile_size!r}")
    return t


def snap_tile_size(value: int) -> int:
    """The valid tile size nearest above ``value`` for a UI field where 0 means Auto: 0 stays 0,
    1..15 become 16, odd sizes the next even one, at most :data:`TILE_SIZE_MAX`."""
    v = int(value)
    if v <= 0:
        return 0
    v = max(v, TILE_SIZE_MIN)
    v += v % 2
    return min(v, TILE_SIZE_MAX)


def check_gutter(gutter) -> int:
    return whole("the gutter (px)", gutter, GUTTER_MIN, GUTTER_MAX)


def check_scale(scale) -> float:
    """Tiles per UV unit of a tiling node."""
    return real("the scale (tiles per UV unit)", scale, SCALE_MIN, SCALE_MAX)


def check_spacing(spacing, what: str = "the spacing") -> float:
    """Distance between neighbouring scatter instances: a spacing (``core.validate.spacing``) within
    the range of the scatter's Spacing socket and the panel's field (:data:`SPACING_MIN` ..
    :data:`SPACING_MAX`), refused in the validator's words."""
    v = validate.spacing(spacing, what)
    if not SPACING_MIN <= v <= SPACING_MAX:
        raise CornerTilesError(f"{what} {v:g} is outside the supported range {SPACING_MIN:g} .. {SPACING_MAX:g}")
    return v


def check_fraction(what: str, value, hi: float = 1.0) -> float:
    return real(what, value, 0.0, hi)

