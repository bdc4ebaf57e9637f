# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core scatter``: instance transforms of a multi-layer scatter for any world region.

::

    python -m core scatter --region X0 Y0 X1 Y1 (--spacing D [--seed S] | --layer NAME:SPACING[:SEED[:RADIUS]] ...)
        [--density IMG [--density-extent X0 Y0 X1 Y1]] [--tile-of K N] [--band H]
        [--mode deterministic|stochastic] [--scale-range MIN MAX] [--tiles SET.npz] [--method fpo|ccvt]
        [--format csv|npy|json] --out FILE|- [--no-clobber] [--max-points N | --force] [--quiet]

Rows: x, y, rotation (radians about Z), scale, layer, id (see :mod:`core.distribution.engine`). csv and
json give the layer's name, npy (a structured array with fields x, y, rotation, scale, layer, id)
its 0-based index in the order of the ``--layer`` options. The output is written band by band
(bounded memory, :mod:`core.distribution.writers`) to a temporary file next to FILE, renamed when
complete (:mod:`core.atomic`);
``--out -`` streams csv (default) or json to stdout (npy only when stdout is a seekable file); a
progress bar goes to stderr.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from .. import validate
from ..errors import CornerTilesError
from .writers import FORMATS, WRITERS

DEFAULT_MAX_POINTS = 200_000_000


class _Progress:
    """A one-line progress bar on stderr (redrawn at most 5 times a second)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = max(1, total), enabled
        self.t0 = self.last = time.perf_counter()

    def update(self, done: int, count: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not final and now - self.last < 0.2:
            return
        self.last = now
        f = done / self.total
        bar = "#" * int(30 * f) + "." * (30 - int(30 * f))
        rate = count / max(now - self.t0, 1e-9)
        sys.stderr.write(f"\rscatter [{bar}] {100 * f:5.1f}%  {count:,} instances  {rate:,.0f}/s")
        if final:
            sys.stderr.write("\n")
        sys.stderr.flush()


# ----------------------------------------------------------------------------- command

def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "scatter", help="instance transforms of a multi-layer scatter for a world region",
        description="Write instance transforms (x, y, rotation, scale, layer, id) of tiled blue-noise "
                    "scatter layers inside [X0,X1) x [Y0,Y1) of an unbounded world.")
    p.add_argument("--region", type=float, nargs=4, required=True, metavar=("X0", "Y0", "X1", "Y1"))
    p.add_argument("--spacing", type=float, help="spacing (d_max) of a single layer named 'default'")
    p.add_argument("--seed", type=int, default=None, help="seed of the single --spacing layer (default 0)")
    p.add_argument("--layer", action="append", default=[], metavar="NAME:SPACING[:SEED[:RADIUS]]",
                   help="a layer (repeatable); smaller layers avoid larger ones by the sum of the radii "
                        "(radius default: spacing/4)")
    p.add_argument("--density", metavar="IMG", help="grayscale density image (row 0 = north), all layers")
    p.add_argument("--density-extent", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                   help="world rectangle the density image covers (default: --region)")
    p.add_argument("--tile-of", type=int, nargs=2, metavar=("K", "N"),
                   help="write only part K (0-based) of N of the region (whole bands; the parts "
                        "concatenated in order equal the whole)")
    p.add_argument("--band", type=float, help="band height (world units; default: a power of two "
                   "chosen from the region width); use the same value to concatenate separate runs")
    p.add_argument("--mode", default="deterministic", choices=("deterministic", "stochastic"))
    p.add_argument("--scale-range", type=float, nargs=2, default=(0.8, 1.2), metavar=("MIN", "MAX"))
    p.add_argument("--tiles", metavar="NPZ", help="point tile set (default: bundled FPO set)")
    p.add_argument("--method", default="fpo", choices=("fpo", "ccvt"), help="bundled point set to use")
    p.add_argument("--format", choices=FORMATS, help="output format (default: from the file name)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="output file; - for stdout (csv by default, or json; npy only into a file)")
    p.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS,
                   help=f"refuse regions expected to hold more instances (default {DEFAULT_MAX_POINTS:,})")
    p.add_argument("--force", action="store_true", help="ignore --max-points")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _layers(args):
    from .engine import Layer, check_layer, parse_layer
    if args.layer and args.spacing is not None:
        raise CornerTilesError("give either --spacing (one layer) or --layer options, not both")
    if args.layer:
        if args.seed is not None:
            raise CornerTilesError("--seed belongs to --spacing; give each --layer its seed as NAME:SPACING:SEED")
        return [parse_layer(t) for t in args.layer]
    if args.spacing is None:
        raise CornerTilesError("give --spacing D (one layer) or at least one --layer NAME:SPACING[:SEED]")
    return [check_layer(Layer("default", validate.spacing(args.spacing, "--spacing"), int(args.seed or 0)))]


def run(args) -> int:
    from ..atomic import STDOUT, check_output
    from ..points.region import _check_query, read_density_image
    from .engine import Distribution
    from .plan import shard

    target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)
    if args.out == STDOUT:
        fmt = args.format or "csv"
    else:
        fmt = args.format or Path(args.out).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise CornerTilesError(f"--out {args.out}: cannot tell the format from the file name; "
                               "use --format csv|npy|json")
    if target.stdout and fmt == "npy" and not _seekable_stdout():
        raise CornerTilesError("--out - --format npy: an npy header holds the final count, so npy needs a "
                               "file (or stdout redirected to a file); use --format csv or json for a pipe")
    x0, y0, x1, y1 = validate.region(*args.region)
    layers = _layers(args)
    density = None
    extent = None
    if args.density:
        density = read_density_image(args.density)
        extent = (validate.region(*args.density_extent, name="--density-extent") if args.density_extent
                  else (x0, y0, x1, y1))
    elif args.density_extent:
        raise CornerTilesError("--density-extent needs --density IMG")
    dist = Distribution(layers, mode=args.mode, pointtiles=args.tiles if args.tiles else None,
                        density=density, density_rect=extent, scale_range=tuple(args.scale_range))
    if not args.tiles and args.method != "fpo":
        from ..points.region import resolve_pointtiles
        dist.pointtiles = resolve_pointtiles(None, None, args.method)
    if not args.tile_of:  # before the band height, which a huge count makes tiny
        _check_count(args, dist.expected_count(x0, y0, x1, y1))
    if args.band is not None:
        band = validate.bands(args.band, y0, y1)
    else:
        band = validate.bands(dist.band_height(x0, x1), y0, y1, name="the automatic band height")
    region = (x0, y0, x1, y1)
    if args.tile_of:
        k, n = args.tile_of
        n = validate.whole(n, "--tile-of N", 1, validate.MAX_PARTS)
        region = shard(region, k, n, band)
        def count(h):
            return math.ceil(y1 / h) - math.floor(y0 / h)

        bands = count(band)
        if bands < n:  # exact sharding cuts only at band boundaries: say why a part is empty
            finer = band
            while count(finer) < n and finer > 1e-6:
                finer /= 2
            print(f"note: --tile-of {k} {n}: the region has {bands} band(s) of height {band:g}, so "
                  f"{n - bands} of the {n} parts are empty{' (this one is)' if region is None else ''}; "
                  f"--band {finer:g} (same for every part) gives every part rows", file=sys.stderr)
    est = dist.expected_count(*region) if region else 0.0
    _check_count(args, est)
    meta = {"region": list(region) if region else None, "band": band,
            "layers": [{"name": la.name, "spacing": la.spacing, "seed": la.seed, "radius": la.r}
                       for la in layers],
            "mode": args.mode, "scale_range": list(dist.scale_range)}
    writer = WRITERS[fmt](target, [la.name for la in layers], meta)
    progress = _Progress(int(est), enabled=not args.quiet)
    try:
        if region is not None:
            _check_query(*region, 1.0)
            rx0, ry0, rx1, ry1 = region
            done_area = 0.0
            for ya, yb in dist.bands(rx0, ry0, rx1, ry1, band):
                chunk = dist.query_rect(rx0, ya, rx1, yb)
                writer.write(chunk)
                done_area += (yb - ya) * (rx1 - rx0)
                progress.update(int(done_area * dist.density_per_area()), writer.count)
        writer.commit()
    except BaseException:
        writer.abort()
        raise
    progress.update(int(est), writer.count, final=True)
    if not args.quiet:
        print(f"wrote {writer.count:,} instances ({fmt}) to {'stdout' if target.stdout else args.out}",
              file=sys.stderr)
    return 0


def _check_count(args, est: float) -> None:
    """--max-points (unless --force), then the hard ceiling of any run (:data:`validate.MAX_INSTANCES`)."""
    if not args.force and not est <= args.max_points:
        raise CornerTilesError(
            f"the region would hold about {validate.count_text(est)} instances, more than --max-points "
            f"{args.max_points:,}; use a smaller region, larger spacings, --tile-of K N, or --force")
    validate.instances(est, name="the region", hint="use a smaller region, larger spacings or --tile-of K N")


def _seekable_stdout() -> bool:
    try:
        return bool(sys.stdout.buffer.seekable())
    except (AttributeError, ValueError, OSError):
        return False
