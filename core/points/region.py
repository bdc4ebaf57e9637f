# SPDX-License-Identifier: GPL-3.0-or-later
"""Region queries: the tiled blue-noise points inside a world rectangle (what the scatter computes).

World layout: lattice cell (i, j) covers ``[i L, (i+1) L) x [j L, (j+1) L)`` and holds the points of
tile ``core.tiling.lattice.tile_grid(...)[j - j0, i - i0]`` scaled by the tile side

    L = spacing * sqrt(sqrt(3) * n / 2)        (n = mean points per tile of the set),

so the density is ``2 / (sqrt(3) spacing**2)`` points per unit area and ``spacing`` is d_max, the
nearest-neighbour distance of a hexagonal packing of that density.

Boundary convention: the query rectangle is half-open, ``x0 <= x < x1`` and ``y0 <= y < y1``. A world
point's coordinates are computed as ``(i + local) * L`` whatever the query, so any sub-rectangle's
result is exactly (bit for bit, same order within a cell) the rows of a larger query that fall in it.

Density: a point is kept iff ``rank < density(x, y)``; ``density`` is a callable on world coordinates
or an image stretched over ``density_rect`` (default: the query rectangle; pass the whole world's
rectangle to keep the sub-region property with an image). Image row 0 is the north (top) edge; pixels
are sampled nearest (no interpolation); integer images are divided by their type's maximum; RGB(A)
images use the mean of the color channels.

Point ids: :func:`point_ids` gives a stable int64 per point from its cell and its index in the tile:
``((i + 2**22) << 39) | ((j + 2**22) << 16) | k`` (``|i|, |j| < 2**22``, ``k < 2**16``). This does
not fit float32; node trees that need an integer id should build it from (cell, k) themselves.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import validate
from ..errors import CornerTilesError, FormatError
from .hexagonal import expected_points, tile_side_factor
from .pointtiles_io import PointTiles, load

DEFAULT_MAX_POINTS = 20_000_000
_ID_CELL_LIMIT = 2 ** 22


def tile_side(pointtiles: PointTiles, spacing: float) -> float:
    """World side length of one tile so that ``spacing`` is d_max of the tiled density."""
    return float(spacing) * tile_side_factor(pointtiles.mean_points)


def expected_count(x0, y0, x1, y1, spacing) -> float:
    """Expected number of points (full density) in the rectangle: area * 2 / (sqrt(3) spacing^2)."""
    return expected_points((x1 - x0) * (y1 - y0), spacing)


def resolve_pointtiles(pointtiles=None, colors=None, method: str = "fpo") -> PointTiles:
    """A :class:`PointTiles`, a path to one, or None (the bundled set for ``colors``, ``method``)."""
    if isinstance(pointtiles, PointTiles):
        pt = pointtiles
    elif pointtiles is None:
        from .tiled import load_bundled
        pt = load_bundled(2 if colors is None else colors, method)
    elif isinstance(pointtiles, (str, Path)):
        pt = load(pointtiles)
    else:
        raise CornerTilesError(f"pointtiles must be a point tile set or a path, not {type(pointtiles).__name__}")
    if colors is not None and int(colors) != pt.colors:
        raise CornerTilesError(f"the point tile set has C={pt.colors} colors but colors={colors} was asked for")
    return pt


def _check_query(x0, y0, x1, y1, spacing):
    vals = {"x0": x0, "y0": y0, "x1": x1, "y1": y1}
    for k, v in vals.items():
        vals[k] = validate.coordinate(v, k)
    vals["spacing"] = validate.spacing(spacing, "spacing")
    if not (vals["x1"] > vals["x0"] and vals["y1"] > vals["y0"]):
        raise CornerTilesError(
            f"the region ({x0}, {y0}) - ({x1}, {y1}) is empty: need x1 > x0 and y1 > y0")
    return vals["x0"], vals["y0"], vals["x1"], vals["y1"], vals["spacing"]


def density_image_array(image) -> np.ndarray:
    """A density image as a float64 (H, W) array in [0, 1] (see module docstring)."""
    a = np.asarray(image)
    if a.dtype.kind == "b":
        a = a.astype(np.float64)
    elif a.dtype.kind in "iu":
        a = a.astype(np.float64) / float(np.iinfo(a.dtype).max)
    elif a.dtype.kind == "f":
        a = a.astype(np.float64)
    else:
        raise CornerTilesError(f"a density image must hold numbers, not {a.dtype}")
    if a.ndim == 3 and a.shape[2] in (1, 2, 3, 4):
        a = a[:, :, :1] if a.shape[2] <= 2 else a[:, :, :3]
        a = a.mean(axis=2)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise CornerTilesError(f"a density image must be a 2-D (or RGB) array, got shape {np.shape(image)}")
    if not np.all(np.isfinite(a)):
        raise CornerTilesError("the density image contains NaN or infinite values")
    return np.clip(a, 0.0, 1.0)


def sample_image(img: np.ndarray, x, y, rect) -> np.ndarray:
    """Nearest-pixel lookup of ``img`` (row 0 = north) stretched over ``rect`` = (x0, y0, x1, y1)."""
    rx0, ry0, rx1, ry1 = rect
    h, w = img.shape
    col = np.floor((np.asarray(x) - rx0) / (rx1 - rx0) * w).astype(np.int64)
    row = np.floor((ry1 - np.asarray(y)) / (ry1 - ry0) * h).astype(np.int64)
    return img[np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)]


def _gather(pt: PointTiles, grid, i0, j0, L, x0, y0, x1, y1, dens_fn):
    """Pieces ``(x, y, rank, tile, cell i, cell j, k)`` of the grid's points inside the rectangle.

    Works tile by tile: the cells showing tile t (row-major order) times the points of t, by
    broadcasting, so no per-point gather is needed. Row order: tile id, then cell (j, i), then the
    point's index k in its tile -- a global order, so sub-queries keep it.
    """
    g = np.asarray(grid, np.int64)
    h, w = g.shape
    flat = g.ravel()
    order = np.argsort(flat, kind="stable")
    bounds = np.searchsorted(flat[order], np.arange(pt.tiles + 1))
    cells_i = (i0 + order % w).astype(np.float64)
    cells_j = (j0 + order // w).astype(np.float64)
    for t in range(pt.tiles):
        a, b = bounds[t], bounds[t + 1]
        if a == b:
            continue
        s = slice(int(pt.offsets[t]), int(pt.offsets[t + 1]))
        x = (cells_i[a:b, None] + pt.x[None, s]) * L
        y = (cells_j[a:b, None] + pt.y[None, s]) * L
        keep = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
        cell_idx, k = np.nonzero(keep)
        x, y, r = x[keep], y[keep], pt.rank[s][k]
        if dens_fn is not None:
            d = np.broadcast_to(np.asarray(dens_fn(x, y), np.float64), x.shape)
            sel = r < d
            x, y, r, cell_idx, k = x[sel], y[sel], r[sel], cell_idx[sel], k[sel]
        cell = order[a:b][cell_idx]
        yield x, y, r, t, cell % w + i0, cell // w + j0, k


def points_in_region(pointtiles, x0, y0, x1, y1, spacing, seed=0, mode="deterministic",
                     density=None, colors=None, *, density_rect=None, return_ids=False,
                     max_points=DEFAULT_MAX_POINTS, probability=None):
    """Tiled blue-noise points in the world rectangle ``[x0, x1) x [y0, y1)``.

    Returns an ``(k, 4)`` float64 array with columns x, y, rank, tile id (and, with
    ``return_ids=True``, also the int64 ids of :func:`point_ids`). Rows are ordered by tile id, then
    by cell (j, then i), then by the point's index in its tile: a global order, so the rows of a
    sub-query come in the same order as in the larger query.

    ``pointtiles``: a :class:`PointTiles`, a path, or None (bundled set for ``colors``). ``seed`` and
    ``mode`` (and ``probability`` for ``mode="semi"``) go to ``core.tiling.lattice.tile_grid``. ``max_points``:
    refuse requests whose expected count (at full density) exceeds it (None: no limit).
    """
    x0, y0, x1, y1, spacing = _check_query(x0, y0, x1, y1, spacing)
    pt = resolve_pointtiles(pointtiles, colors)
    est = expected_count(x0, y0, x1, y1, spacing)
    if max_points is not None and not est <= max_points:
        raise CornerTilesError(
            f"the region would hold about {validate.count_text(est)} points at spacing {spacing:g}, more than "
            f"the limit of {max_points:,}; use a larger spacing or a smaller region (or raise the limit)")
    validate.instances(est, name="the region", what=f"points at spacing {spacing:g}")
    if density is not None and not callable(density):
        img = density_image_array(density)
        rect = tuple(float(v) for v in (density_rect or (x0, y0, x1, y1)))
        if not (rect[2] > rect[0] and rect[3] > rect[1]):
            raise CornerTilesError(f"density_rect {rect} is empty")
        dens_fn = lambda x, y: sample_image(img, x, y, rect)  # noqa: E731
    else:
        dens_fn = density
    L = tile_side(pt, spacing)
    i0, i1 = math.floor(x0 / L), math.floor(x1 / L)
    j0, j1 = math.floor(y0 / L), math.floor(y1 / L)
    from ..tiling.lattice import tile_grid
    # rows of cells at a time keep memory bounded for large regions
    rows_per_chunk = max(1, int(2_000_000 // max(1.0, (i1 - i0 + 1) * pt.mean_points)))
    pieces = []
    for ja in range(j0, j1 + 1, rows_per_chunk):
        hb = min(rows_per_chunk, j1 + 1 - ja)
        grid = tile_grid(i0, ja, i1 - i0 + 1, hb, pt.colors, mode, seed, probability)
        pieces.extend(_gather(pt, grid, i0, ja, L, x0, y0, x1, y1, dens_fn))
    # tile-major over the whole query (chunks are rows of cells: restore the global order)
    pieces.sort(key=lambda p: p[3])
    total = sum(p[0].size for p in pieces)
    out = np.empty((total, 4))
    ids = np.empty(total, np.int64) if return_ids else None
    pos = 0
    for x, y, r, t, ci, cj, k in pieces:
        m = x.size
        out[pos:pos + m, 0] = x
        out[pos:pos + m, 1] = y
        out[pos:pos + m, 2] = r
        out[pos:pos + m, 3] = t
        if return_ids:
            ids[pos:pos + m] = point_ids(ci, cj, k)
        pos += m
    if return_ids:
        return out, ids
    return out


def point_ids(i, j, k) -> np.ndarray:
    """Stable int64 id of point ``k`` of cell (i, j) (module docstring)."""
    i, j, k = (np.asarray(v, np.int64) for v in (i, j, k))
    if i.size and (np.abs(i).max() >= _ID_CELL_LIMIT or np.abs(j).max() >= _ID_CELL_LIMIT):
        raise CornerTilesError(f"cell coordinates beyond +-{_ID_CELL_LIMIT} cannot be given stable ids")
    if k.size and k.max() >= 2 ** 16:
        raise CornerTilesError("tiles with more than 65536 points cannot be given stable ids")
    return ((i + _ID_CELL_LIMIT) << 39) | ((j + _ID_CELL_LIMIT) << 16) | k


# ----------------------------------------------------------------------------- CLI

def read_density_image(path) -> np.ndarray:
    """A density image file as :func:`density_image_array` (read by the one image reader,
    :func:`core.texture.imageio.read_image`: PNG 8/16 bit, JPEG, TIFF)."""
    from ..texture.imageio import read_image

    path = Path(path)
    if not path.is_file():
        raise FormatError(f"density image {path}: no such file")
    try:
        img = read_image(path)
    except CornerTilesError as exc:
        raise FormatError(f"density image {exc}") from None
    try:
        return density_image_array(img)
    except CornerTilesError as exc:
        raise FormatError(f"density image {path}: {exc}") from None


def add_region_parser(sub):
    """Add the ``region`` command to the ``points`` sub-command's subparsers."""
    p = sub.add_parser(
        "region", help="tiled blue-noise points in a world rectangle",
        description="Write the tiled blue-noise points inside [X0,X1) x [Y0,Y1) (columns x, y, rank, tile id).")
    p.add_argument("--spacing", type=float, required=True, help="d_max of the point density (world units)")
    p.add_argument("--region", type=float, nargs=4, required=True, metavar=("X0", "Y0", "X1", "Y1"))
    p.add_argument("--density", metavar="IMG", help="grayscale density image (row 0 = north), stretched over "
                   "--density-extent")
    p.add_argument("--density-extent", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                   help="world rectangle the density image covers (default: --region); give the whole "
                        "world's rectangle so that a sub-region's points are those of the larger query")
    p.add_argument("--mode", default="deterministic", choices=("deterministic", "stochastic"),
                   help="lattice color function (default: deterministic)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--colors", type=int, default=None, help="number of corner colors (default: the set's)")
    p.add_argument("--tiles", metavar="NPZ", default=None, help="point tile set (default: bundled FPO set)")
    p.add_argument("--method", default="fpo", choices=("fpo", "ccvt"), help="bundled set to use")
    p.add_argument("--out", required=True, metavar="FILE.csv|.npy",
                   help="output file (.csv or .npy); - for stdout (csv unless --format npy)")
    p.add_argument("--format", choices=("csv", "npy"), help="output format (default: from the file name)")
    p.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS)
    p.add_argument("--force", action="store_true", help="ignore --max-points")
    p.set_defaults(func=_cmd_region)
    return p


def _cmd_region(args) -> int:
    from ..atomic import AtomicFile, check_output, info_stream

    fmt = args.format or ("csv" if args.out == "-" else Path(args.out).suffix.lower().lstrip("."))
    if fmt not in ("csv", "npy"):
        raise CornerTilesError(f"--out {args.out}: the file name must end in .csv or .npy (or give --format)")
    target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)
    if args.seed < 0 or args.seed >= 2 ** 32:
        raise CornerTilesError(f"--seed must be an unsigned 32-bit integer, not {args.seed}")
    x0, y0, x1, y1 = args.region
    _check_query(x0, y0, x1, y1, args.spacing)
    density = read_density_image(args.density) if args.density else None
    extent = None
    if args.density_extent:  # the scatter CLI's convention (core/distribution/cli.py)
        if density is None:
            raise CornerTilesError("--density-extent needs --density IMG")
        extent = validate.region(*args.density_extent, name="--density-extent")
    pt = (resolve_pointtiles(args.tiles, args.colors) if args.tiles
          else resolve_pointtiles(None, args.colors, args.method))
    try:
        pts = points_in_region(pt, x0, y0, x1, y1, args.spacing, args.seed, args.mode, density,
                               density_rect=extent, max_points=None if args.force else args.max_points)
    except CornerTilesError as exc:
        if "limit" in str(exc) and not args.force:
            raise CornerTilesError(f"{exc}; --max-points N raises the limit, --force removes it") from None
        raise
    with AtomicFile(target, binary=fmt == "npy") as f:  # renamed into place when complete
        if fmt == "npy":
            np.save(f.fh, pts)
        else:
            np.savetxt(f.fh, pts, delimiter=",", header="x,y,rank,tile", comments="",
                       fmt=["%.17g", "%.17g", "%.17g", "%d"])
    print(f"wrote {pts.shape[0]} points to {'stdout' if target.stdout else args.out}", file=info_stream(target))
    return 0
