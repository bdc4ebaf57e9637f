# SPDX-License-Identifier: GPL-3.0-or-later
"""Splitting a region into parts whose outputs, concatenated in order, are exactly the whole.

The rows of a region are produced cell by cell over a fixed world **grid**:

* *bands*: horizontal strips ``[k H, (k+1) H)`` of height ``H`` (``band``), south to north;
* *columns*: vertical strips ``[c W, (c+1) W)`` of width ``W`` (``column``), west to east inside a
  band. ``column=None`` (the default) is one column as wide as the region, so a cell is a band
  (the order of every output before columns existed).

Both are clipped to the region; the **row order of every output** (one process, ``--tile-of``,
Dask) is: cells in that order (bands south -> north, inside a band columns west -> east), inside
a cell the layers in their given order, inside a layer the region query's own order. The grid is
anchored at world 0, so two runs over different regions with the same ``band`` and ``column``
cut the world at the same lines.

A **plan** of ``n`` parts cuts the list of grid *slots* (``bands x columns``, empty ones
included, so that the cut does not depend on floating-point clipping) into ``n`` contiguous runs
of nearly equal length: part ``k`` holds slots ``[k S // n, (k+1) S // n)``. Concatenating the
parts' outputs in plan order gives the single-process output of the same grid byte for byte. With
columns a part need not be a rectangle (it may end in the middle of a band): it is the list of
its cells. Parallelism is capped by the number of cells, not of bands: give ``column`` (for
example the band height, for square cells) to have more parts than bands.

The band height is always taken from the **whole region** (never from a part), so every part
agrees on it: :func:`grid` chooses it once, and a :class:`Part` carries its grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, Sequence

from .. import validate
from ..errors import CornerTilesError

Rect = tuple[float, float, float, float]
PLAN_FORMAT = "corner-tiles-scatter-plan"
PLAN_VERSION = 1


@dataclass(frozen=True)
class Grid:
    """The cells of ``region``: bands of height ``band``, columns of width ``column`` (None: one
    column, the region's width). Module docstring."""

    region: Rect
    band: float
    column: float | None = None

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = (float(v) for v in self.region)
        object.__setattr__(self, "region", (x0, y0, x1, y1))
        object.__setattr__(self, "band", validate.bands(self.band, y0, y1, name="the band height"))
        if self.column is not None:
            object.__setattr__(self, "column", validate.bands(self.column, x0, x1, name="the column width"))
        if self.slots > validate.MAX_BANDS * 10:
            raise CornerTilesError(
                f"the grid (band {self.band:g}, column {self.column:g}) has {self.slots:,} cells, more than "
                f"{validate.MAX_BANDS * 10:,}; use a larger band height or column width")

    # ---- slots: (band k, column c), row-major
    @property
    def band_range(self) -> tuple[int, int]:
        _, y0, _, y1 = self.region
        return math.floor(y0 / self.band), math.ceil(y1 / self.band)

    @property
    def column_range(self) -> tuple[int, int]:
        if self.column is None:
            return 0, 1
        x0, _, x1, _ = self.region
        return math.floor(x0 / self.column), math.ceil(x1 / self.column)

    @property
    def columns(self) -> int:
        c0, c1 = self.column_range
        return c1 - c0

    @property
    def slots(self) -> int:
        k0, k1 = self.band_range
        return (k1 - k0) * self.columns

    def cell(self, slot: int) -> Rect | None:
        """The rectangle of slot ``slot`` (0-based, row-major), None when clipping leaves it empty."""
        x0, y0, x1, y1 = self.region
        nc = self.columns
        k = self.band_range[0] + slot // nc
        ya, yb = max(y0, k * self.band), min(y1, (k + 1) * self.band)
        if self.column is None:
            xa, xb = x0, x1
        else:
            c = self.column_range[0] + slot % nc
            xa, xb = max(x0, c * self.column), min(x1, (c + 1) * self.column)
        return (xa, ya, xb, yb) if yb > ya and xb > xa else None

    def cells(self, first: int = 0, stop: int | None = None) -> Iterator[Rect]:
        """The non-empty cells of slots ``[first, stop)`` in output order."""
        for s in range(first, self.slots if stop is None else stop):
            r = self.cell(s)
            if r is not None:
                yield r

    def to_dict(self) -> dict:
        return {"region": list(self.region), "band": self.band, "column": self.column}


@dataclass(frozen=True)
class Part:
    """Part ``index`` of ``count``: the grid slots ``[first, stop)``. JSON-able (:meth:`to_dict`),
    so a part can be shipped to another process or machine."""

    grid: Grid
    index: int
    count: int
    first: int
    stop: int

    @property
    def empty(self) -> bool:
        return next(self.cells(), None) is None

    def cells(self) -> Iterator[Rect]:
        return self.grid.cells(self.first, self.stop)

    @property
    def bounds(self) -> Rect | None:
        """The bounding rectangle of the part's cells (None when empty). For one column this is
        the part itself (a run of whole bands)."""
        box = None
        for c in self.cells():
            box = c if box is None else (min(box[0], c[0]), min(box[1], c[1]), max(box[2], c[2]),
                                         max(box[3], c[3]))
        return box

    def to_dict(self) -> dict:
        return {"index": self.index, "count": self.count, "first": self.first, "stop": self.stop,
                "grid": self.grid.to_dict()}

    @staticmethod
    def from_dict(d: dict) -> "Part":
        g = d["grid"]
        return Part(Grid(tuple(g["region"]), g["band"], g.get("column")), int(d["index"]), int(d["count"]),
                    int(d["first"]), int(d["stop"]))


@dataclass(frozen=True)
class Plan:
    """``parts`` (in plan order) of ``grid``: iterate it, index it, ``len()`` it."""

    grid: Grid
    parts: tuple[Part, ...]

    def __iter__(self) -> Iterator[Part]:
        return iter(self.parts)

    def __len__(self) -> int:
        return len(self.parts)

    def __getitem__(self, k: int) -> Part:
        return self.parts[k]

    @property
    def empty_parts(self) -> int:
        return sum(p.empty for p in self.parts)

    def to_dict(self) -> dict:
        return {"format": PLAN_FORMAT, "version": PLAN_VERSION, "grid": self.grid.to_dict(),
                "parts": [{"index": p.index, "first": p.first, "stop": p.stop} for p in self.parts]}


def _count(value, name: str, hi: int = validate.MAX_PARTS) -> int:
    """A whole number of parts (numpy integers welcome)."""
    return validate.whole(value, name, 1, hi)


def _part_number(k, n) -> tuple[int, int]:
    n = _count(n, "--tile-of: the number of parts")
    k = validate.whole(k, "--tile-of: the part")
    if not 0 <= k < n:
        raise CornerTilesError(f"--tile-of: the part must be 0..{n - 1} (0-based), not {k!r}")
    return k, n


def part_of(grid: Grid, k, n) -> Part:
    """Part ``k`` (0-based) of ``n`` of ``grid`` (module docstring); numpy integers are accepted."""
    k, n = _part_number(k, n)
    s = grid.slots
    return Part(grid, k, n, (k * s) // n, ((k + 1) * s) // n)


def grid_for(dist, region: Sequence[float], band: float | None = None, column: float | None = None) -> Grid:
    """The grid of ``region`` for a :class:`~core.distribution.engine.Distribution`: ``band`` given, or
    chosen from the width of a cell (the region's width, or ``column`` when narrower) of the *whole*
    region so that a cell holds about ``DEFAULT_CHUNK_POINTS`` instances."""
    x0, y0, x1, y1 = validate.region(*region)
    if column is not None:
        column = validate.bands(column, x0, x1, name="--column")
    if band is None:
        width = x1 - x0 if column is None else min(column, x1 - x0)
        band = validate.bands(dist.band_height(0.0, width), y0, y1, name="the automatic band height")
    else:
        band = validate.bands(band, y0, y1)
    return Grid((x0, y0, x1, y1), band, column)


def plan(region: Sequence[float], layers, parts, *, band: float | None = None, column: float | None = None,
         **distribution_kw) -> Plan:
    """Cut ``region`` into ``parts`` parts (module docstring) for ``layers`` (a list of
    :class:`~core.distribution.engine.Layer` or a ``Distribution``; ``distribution_kw`` as for
    ``Distribution`` when layers are given). Part ``k`` holds the cells whose outputs, concatenated
    in plan order, are exactly the single-process output of the same grid (``band``, ``column``)."""
    from .engine import Distribution

    dist = layers if isinstance(layers, Distribution) else Distribution(list(layers), **distribution_kw)
    n = _count(parts, "the number of parts")
    g = grid_for(dist, region, band, column)
    return Plan(g, tuple(part_of(g, k, n) for k in range(n)))


def suggest_column(grid: Grid, parts: int) -> float:
    """The largest power-of-two column width that gives ``grid``'s bands at least ``parts`` cells
    (what a note names when a plan has more parts than cells)."""
    x0, _, x1, _ = grid.region
    bands = grid.band_range[1] - grid.band_range[0]
    w = 2.0 ** math.ceil(math.log2(max(x1 - x0, 2.0 ** -60)))
    while bands * (math.ceil(x1 / w) - math.floor(x0 / w)) < parts and w > 2.0 ** -60:
        w /= 2
    return w


def shard(region: Sequence[float], k, n, band: float) -> Rect | None:
    """Part ``k`` (0-based) of ``n`` of ``region`` as a run of whole bands (one column), so that the
    parts concatenated in order are exactly the whole region's rows. None when the part is empty
    (more parts than bands). ``k`` and ``n`` may be numpy integers. See :func:`plan` for 2-D parts."""
    x0, y0, x1, y1 = (float(v) for v in region)
    k, n = _part_number(k, n)
    b0, b1 = math.floor(y0 / band), math.ceil(y1 / band)
    nb = b1 - b0
    a, b = b0 + (k * nb) // n, b0 + ((k + 1) * nb) // n
    ya, yb = max(y0, a * band), min(y1, b * band)
    if yb <= ya:
        return None
    return x0, ya, x1, yb
