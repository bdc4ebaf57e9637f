# SPDX-License-Identifier: GPL-3.0-or-later
"""Point tile sets on disk: ``pointtiles_*.npz`` with a JSON header, and a validating reader.

File layout (format ``corner-tiles-pointtiles``, version 1), one ``.npz`` (``numpy.savez``, no
pickles) holding:

``header``   0-d unicode array: a JSON object, see :data:`REQUIRED_HEADER`.
``offsets``  int64 ``(T + 1,)``, T = C**4 tiles; tile t owns the flat entries ``offsets[t]:offsets[t+1]``.
``x``, ``y`` float64 ``(N,)``: tile-local positions in ``[0, 1)``, multiples of ``2**-20`` (exact in float32).
``rank``     float64 ``(N,)``: progressive rank fraction in ``[0, 1)``; keeping ``rank < rho`` keeps a
             well spaced subset of density ``rho`` over any tiling.
``region``   int8 ``(N,)``: which region of the tile the point comes from, see :data:`REGION_NAMES`.

Tile index convention: ``t = NW + C*SW + C**2*SE + C**3*NE`` (``core.tiling.tiles``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError

FORMAT_NAME = "corner-tiles-pointtiles"
FORMAT_VERSION = 1
QUANTUM = 2.0 ** -20  # positions are stored on this grid (tile units)

# region codes of the ``region`` array
REGION_NAMES = ("interior", "corner_sw", "corner_se", "corner_nw", "corner_ne",
                "edge_s", "edge_e", "edge_n", "edge_w")

REQUIRED_HEADER = {
    "format": str,          # FORMAT_NAME
    "version": int,         # FORMAT_VERSION
    "colors": int,          # C
    "tiles": int,           # C**4
    "points_per_tile": (int, float),  # target (mean) number of points per unit tile
    "method": str,          # "fpo" | "ccvt" | ...
    "parameters": dict,     # geometry and optimiser settings
    "quality": dict,        # measured figures (may be empty)
}


@dataclass
class PointTiles:
    """An in-memory point tile set (see module docstring for the meaning of the arrays)."""

    colors: int
    offsets: np.ndarray
    x: np.ndarray
    y: np.ndarray
    rank: np.ndarray
    region: np.ndarray
    method: str = "unknown"
    points_per_tile: float = 0.0
    parameters: dict = field(default_factory=dict)
    quality: dict = field(default_factory=dict)
    source: str = "<memory>"

    @property
    def tiles(self) -> int:
        return int(self.colors) ** 4

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def mean_points(self) -> float:
        """Mean number of points per tile (the density of any tiling, per unit area)."""
        return float(self.x.size) / self.tiles

    def tile_points(self, t: int) -> np.ndarray:
        """``(k, 2)`` local positions of tile ``t``."""
        s = slice(int(self.offsets[t]), int(self.offsets[t + 1]))
        return np.column_stack([self.x[s], self.y[s]])

    def header(self) -> dict:
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "colors": int(self.colors),
            "tiles": self.tiles,
            "points_per_tile": self.points_per_tile,
            "points_total": int(self.x.size),
            "method": self.method,
            "parameters": self.parameters,
            "quality": self.quality,
            "index_convention": "t = NW + C*SW + C^2*SE + C^3*NE",
            "position_quantum": QUANTUM,
            "regions": list(REGION_NAMES),
        }

    def validate(self) -> "PointTiles":
        validate_arrays(self.colors, self.offsets, self.x, self.y, self.rank, self.region, self.source)
        return self


def validate_arrays(colors, offsets, x, y, rank, region, source="<memory>") -> None:
    """Raise :class:`FormatError` naming ``source`` and the problem if the arrays are inconsistent."""
    def bad(msg):
        raise FormatError(f"point tile set {source}: {msg}")

    if not isinstance(colors, (int, np.integer)) or not 2 <= int(colors) <= 8:
        bad(f"the number of colors must be an integer in 2..8, not {colors!r}")
    t = int(colors) ** 4
    offsets = np.asarray(offsets)
    if offsets.ndim != 1 or offsets.shape[0] != t + 1 or offsets.dtype.kind not in "iu":
        bad(f"'offsets' must be {t + 1} integers (C**4 + 1), got shape {offsets.shape} {offsets.dtype}")
    n = int(offsets[-1])
    if offsets[0] != 0 or np.any(np.diff(offsets) < 0):
        bad("'offsets' must start at 0 and never decrease")
    for name, arr in (("x", x), ("y", y), ("rank", rank), ("region", region)):
        arr = np.asarray(arr)
        if arr.shape != (n,):
            bad(f"'{name}' must have {n} entries (offsets[-1]), got shape {arr.shape}")
    for name, arr in (("x", x), ("y", y), ("rank", rank)):
        arr = np.asarray(arr)
        if arr.dtype.kind != "f":
            bad(f"'{name}' must be floating point, got {arr.dtype}")
        if n and (not np.all(np.isfinite(arr)) or arr.min() < 0.0 or arr.max() >= 1.0):
            bad(f"'{name}' values must lie in [0, 1)")
    reg = np.asarray(region)
    if n and (reg.dtype.kind not in "iu" or reg.min() < 0 or reg.max() >= len(REGION_NAMES)):
        bad(f"'region' must hold region codes 0..{len(REGION_NAMES) - 1}")
    if np.any(np.diff(offsets) == 0):
        bad("every tile must hold at least one point")


def save(pt: PointTiles, path) -> Path:
    """Write ``pt`` (validated first) to ``path`` (.npz), atomically (:mod:`core.atomic`)."""
    from ..atomic import atomic_write, output_error

    pt.validate()
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(path, exc) from None
    header = json.dumps(pt.header(), indent=1, sort_keys=True)
    with atomic_write(path, option=None) as fh:
        np.savez_compressed(
            fh,
            header=np.array(header),
            offsets=np.asarray(pt.offsets, np.int64),
            x=np.asarray(pt.x, np.float64),
            y=np.asarray(pt.y, np.float64),
            rank=np.asarray(pt.rank, np.float64),
            region=np.asarray(pt.region, np.int8),
        )
    return path


def load(path) -> PointTiles:
    """Read and validate a point tile set; raises :class:`FormatError` with the file name on any problem."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"point tile set {src}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:  # zip errors, truncated files, pickled content
        raise FormatError(f"point tile set {src}: not a readable .npz file ({exc})") from None
    missing = [k for k in ("header", "offsets", "x", "y", "rank", "region") if k not in data]
    if missing:
        raise FormatError(f"point tile set {src}: missing array(s) {', '.join(missing)}")
    try:
        header = json.loads(str(data["header"]))
    except (ValueError, TypeError) as exc:
        raise FormatError(f"point tile set {src}: the header is not valid JSON ({exc})") from None
    if not isinstance(header, dict):
        raise FormatError(f"point tile set {src}: the header must be a JSON object")
    if header.get("format") != FORMAT_NAME:
        raise FormatError(f"point tile set {src}: format is {header.get('format')!r}, expected {FORMAT_NAME!r}")
    if header.get("version") != FORMAT_VERSION:
        raise FormatError(
            f"point tile set {src}: format version {header.get('version')!r} is not supported "
            f"(this reader reads version {FORMAT_VERSION})")
    for key, typ in REQUIRED_HEADER.items():
        if key not in header:
            raise FormatError(f"point tile set {src}: the header has no '{key}'")
        if not isinstance(header[key], typ) or isinstance(header[key], bool):
            raise FormatError(f"point tile set {src}: header '{key}' has the wrong type ({header[key]!r})")
    c = header["colors"]
    if header["tiles"] != (c ** 4 if isinstance(c, int) else None):
        raise FormatError(f"point tile set {src}: header says {header['tiles']} tiles, C={c} needs C**4")
    pt = PointTiles(
        colors=int(c), offsets=data["offsets"], x=data["x"], y=data["y"], rank=data["rank"],
        region=data["region"], method=header["method"], points_per_tile=header["points_per_tile"],
        parameters=header["parameters"], quality=header["quality"], source=src,
    )
    return pt.validate()
