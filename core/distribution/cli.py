# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core scatter``: instance transforms of a multi-layer scatter for any world region.

::

    python -m core scatter --region X0 Y0 X1 Y1 [--world X0 Y0 X1 Y1] (--spacing D | --min-distance D) [--seed S]
        | --layer NAME:SPACING[:SEED[:RADIUS]][:slope<=DEG][:alt=LO..HI][:align=F] ... (SPACING may be min=D)
        [--density IMG [--density-extent X0 Y0 X1 Y1]]
        [--terrain IMG --terrain-extent X0 Y0 X1 Y1 --terrain-height LO HI [--terrain-registration area|point]
         [--align F]] [--band H] [--column W] [--tile-of K N]
        [--dask local:N | tcp://HOST:PORT [--parts N]]
        [--mode deterministic|stochastic] [--scale-range MIN MAX] [--tiles SET.npz] [--method fpo|ccvt]
        [--format csv|npy|json|parquet|usd [--prototype NAME=PATH.usd[:/PRIM] ...]]
        --out FILE|-|DIR/ [--no-clobber] [--max-points N | --force] [--quiet]

Rows: x, y, z, qw, qx, qy, qz (orientation quaternion), rotation (radians about Z), scale, layer, id
(the instance model of :mod:`core.instances`; :mod:`core.distribution.engine`). csv and json give the
layer's name, npy (a structured array with those fields, and
a JSON sidecar FILE.npy.json) and Parquet its 0-based index in the order of the ``--layer`` options.
The output is written cell by cell of the grid (:mod:`core.distribution.parts`; bounded memory,
:mod:`core.distribution.writers`) to a temporary file next to FILE, renamed when complete
(:mod:`core.atomic`); ``--out -`` streams csv (default) or json to stdout (npy and Parquet only when
stdout is a seekable file); a progress bar goes to stderr. ``--dask`` writes a folder of parts and a
manifest (:mod:`core.distribution.cluster`). docs/distribution.md.
"""

from __future__ import annotations

import sys

from .. import validate
from ..errors import CornerTilesError
from .progress import Progress as _Progress
from .progress import note_empty as _note_empty
from .writers import FORMATS

DEFAULT_MAX_POINTS = 200_000_000


# ----------------------------------------------------------------------------- command

SPACING_HELP = ("spacing is d_max, the distance of a hexagonal packing of the same density: the closest "
                "pair of a layer is 0.8895 x spacing with the bundled FPO set (0.5961 with --method ccvt), "
                "the mean nearest-neighbour distance about 0.92 x spacing")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "scatter", help="instance transforms of a multi-layer scatter for a world region",
        description="Write instance transforms (x, y, z, orientation quaternion qw qx qy qz, rotation, scale, "
                    "layer, id) of tiled blue-noise "
                    "scatter layers inside [X0,X1) x [Y0,Y1) of an unbounded world. " + SPACING_HELP + ".")
    p.add_argument("--region", type=float, nargs=4, required=True, metavar=("X0", "Y0", "X1", "Y1"))
    p.add_argument("--world", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                   help="bound the world to [X0,X1) x [Y0,Y1): points of any layer outside it do not exist, so they "
                        "neither appear nor block smaller layers (a scene with edges, as Blender's scatter of one "
                        "target: --world its footprint); default: unbounded")
    p.add_argument("--spacing", type=float, help="spacing (d_max) of a single layer named 'default' (" + SPACING_HELP
                   + ")")
    p.add_argument("--min-distance", type=float, metavar="D",
                   help="instead of --spacing: the closest two points of the single layer may be (spacing = "
                        "D / 0.8895 with the FPO set)")
    p.add_argument("--seed", type=int, default=None, help="seed of the single --spacing layer (default 0)")
    p.add_argument("--layer", action="append", default=[], metavar="NAME:SPACING[:SEED[:RADIUS]][:OPTION...]",
                   help="a layer (repeatable); SPACING is d_max, or min=D for a closest-pair distance D; "
                        "smaller layers avoid larger ones by the sum of the radii (radius default: "
                        "spacing/4); layers of EQUAL spacing share one set of sites, split between them "
                        "by a hash of the id (the first one's seed places the sites). Options with --terrain: "
                        "slope<=DEG or slope=LO..HI (degrees), alt=LO..HI (a side may be left out), align=F "
                        "(0..1, overrides --align), e.g. trees:6:1:slope<=30:alt=0..800")
    p.add_argument("--density", metavar="IMG", help="grayscale density image (row 0 = north), all layers")
    p.add_argument("--density-extent", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                   help="world rectangle the density image covers (default: --region)")
    p.add_argument("--terrain", metavar="IMG",
                   help="height image (16-bit PNG/TIFF, EXR; row 0 = north): z of every instance, the layers' "
                        "slope/altitude limits and --align")
    p.add_argument("--terrain-extent", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                   help="world rectangle the terrain image covers (default: --region)")
    p.add_argument("--terrain-height", type=float, nargs=2, metavar=("LO", "HI"),
                   help="heights of the image's 0 and full scale (integer images; a float EXR: LO + (HI - LO) "
                        "x value; default 0 1)")
    p.add_argument("--terrain-registration", choices=("area", "point"), default="area",
                   help="pixel values at pixel centres (area, default) or on the extent's edges (point)")
    p.add_argument("--align", type=float, metavar="F", default=None,
                   help="tilt every instance towards the terrain normal by F in 0..1 (1: its +Z is the normal; "
                        "default 0: upright); a layer's align=F overrides it")
    p.add_argument("--tile-of", type=int, nargs=2, metavar=("K", "N"),
                   help="write only part K (0-based) of N of the region (whole cells of the grid; the parts "
                        "concatenated in order equal the whole)")
    p.add_argument("--band", type=float, help="band height (world units; default: a power of two "
                   "chosen from the region width, or --column); use the same value to concatenate separate runs")
    p.add_argument("--column", type=float, metavar="W",
                   help="also cut bands into columns of width W (west to east inside a band): more parts than "
                        "bands for --tile-of/--dask; changes the row order (the same W gives the same order)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="compute on Dask: local:N (a local cluster of N worker processes) or tcp://HOST:PORT "
                        "(a running scheduler); --out names a folder that gets one file per part and "
                        "manifest.json (needs dask and distributed)")
    p.add_argument("--parts", type=int, metavar="N",
                   help="with --dask: the number of parts (tasks); default: 4 per worker thread, at most one "
                        "per cell")
    p.add_argument("--mode", default="deterministic", choices=("deterministic", "stochastic"))
    p.add_argument("--scale-range", type=float, nargs=2, default=(0.8, 1.2), metavar=("MIN", "MAX"))
    p.add_argument("--tiles", metavar="NPZ", help="point tile set (default: bundled FPO set)")
    p.add_argument("--method", default="fpo", choices=("fpo", "ccvt"), help="bundled point set to use")
    p.add_argument("--format", choices=FORMATS, help="output format (default: from the file name; npy with --dask)")
    p.add_argument("--prototype", action="append", default=[], metavar="NAME=PATH.usd[:/PRIM]",
                   help="with --format usd: the prototype of layer NAME (a reference to PATH's default prim, or "
                        "PRIM); a layer without one gets a placeholder cone")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="output file (npy: FILE.json beside it describes it); - for stdout (csv by default, "
                        "or json; npy only into a file); with --dask a folder")
    p.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS,
                   help=f"refuse regions expected to hold more instances (default {DEFAULT_MAX_POINTS:,})")
    p.add_argument("--force", action="store_true", help="ignore --max-points")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _layers(args, pointtiles):
    from .engine import Layer, check_layer, parse_layer, spacing_for_min_distance
    single = args.spacing is not None or args.min_distance is not None
    if args.spacing is not None and args.min_distance is not None:
        raise CornerTilesError("give either --spacing or --min-distance, not both")
    if args.layer and single:
        raise CornerTilesError("give either --spacing (one layer) or --layer options, not both")
    if args.layer:
        if args.seed is not None:
            raise CornerTilesError("--seed belongs to --spacing; give each --layer its seed as NAME:SPACING:SEED")
        out = []
        for t in args.layer:
            fields = str(t).split(":")
            if len(fields) >= 2 and fields[1].startswith("min="):
                d = fields[1][4:]
                try:
                    d = float(d)
                except ValueError:
                    raise CornerTilesError(f"--layer {t!r}: the minimum distance {d!r} is not a number") from None
                fields[1] = repr(spacing_for_min_distance(pointtiles, d, f"--layer {t!r}: min="))
                t = ":".join(fields)
            out.append(parse_layer(t))
        return out
    if not single:
        raise CornerTilesError("give --spacing D (one layer) or at least one --layer NAME:SPACING[:SEED]")
    spacing = (validate.spacing(args.spacing, "--spacing") if args.spacing is not None
               else spacing_for_min_distance(pointtiles, args.min_distance))
    return [check_layer(Layer("default", spacing, int(args.seed or 0)))]


def run(args) -> int:
    from ..atomic import STDOUT, check_output
    from ..points.region import _check_query, read_density_image, resolve_pointtiles
    from .engine import Distribution
    from .parts import grid_for, part_of
    from .writers import describe, format_of, open_writer, write_cells

    if args.dask:
        from .cluster import check_address
        check_address(args.dask)
        if args.out == STDOUT:
            raise CornerTilesError("--dask writes a folder of parts and manifest.json; give --out DIR/")
        target = check_output(args.out, kind="dir", no_clobber=args.no_clobber)
        from .cluster import check_replaceable
        check_replaceable(target)
        fmt = args.format or "npy"
        if fmt == "json":
            raise CornerTilesError("--dask writes npy, parquet, csv or usd parts, not json")
        if args.tile_of:
            raise CornerTilesError("--tile-of and --dask are two ways to split a run; give one")
    else:
        if args.parts is not None:
            raise CornerTilesError("--parts belongs to --dask (one process writes one file; use --tile-of K N)")
        target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)
        fmt = format_of(args.out, args.format)
        if target.stdout and fmt == "usd":
            raise CornerTilesError("--out - --format usd: a USD stage needs a file name (FILE.usda text, FILE.usdc "
                                   "binary)")
        if target.stdout and fmt in ("npy", "parquet") and not _seekable_stdout():
            raise CornerTilesError(f"--out - --format {fmt}: {fmt} needs a file (or stdout redirected to a file); "
                                   "use --format csv or json for a pipe")
    if fmt == "parquet":
        from .writers import require_pyarrow
        require_pyarrow()
    if fmt == "usd":
        from .usd import require_usd
        require_usd()
    elif args.prototype:
        raise CornerTilesError("--prototype belongs to --format usd")
    x0, y0, x1, y1 = validate.region(*args.region)
    world = validate.region(*args.world, name="--world") if args.world else None
    pointtiles = resolve_pointtiles(args.tiles, None) if args.tiles else resolve_pointtiles(None, None, args.method)
    layers = _layers(args, pointtiles)
    density = None
    extent = None
    if args.density:
        density = read_density_image(args.density)
        extent = (validate.region(*args.density_extent, name="--density-extent") if args.density_extent
                  else (x0, y0, x1, y1))
    elif args.density_extent:
        raise CornerTilesError("--density-extent needs --density IMG")
    prototypes = {}
    if args.prototype:
        from .usd import parse_prototype
        for t in args.prototype:
            name, file, prim = parse_prototype(t, [la.name for la in layers])
            if name in prototypes:
                raise CornerTilesError(f"--prototype: layer {name!r} is given twice")
            prototypes[name] = (file, prim)
    terrain, terrain_info = _terrain(args, (x0, y0, x1, y1))
    align = 0.0
    if args.align is not None:
        if not (args.align == args.align and 0 <= args.align <= 1):
            raise CornerTilesError(f"--align must lie in 0..1, not {args.align!r}")
        align = float(args.align)
    dist = Distribution(layers, mode=args.mode, pointtiles=pointtiles,
                        density=density, density_rect=extent, scale_range=tuple(args.scale_range),
                        terrain=terrain, align=align, world=world)
    if not args.tile_of:  # before the band height, which a huge count makes tiny
        _check_count(args, dist.expected_count(x0, y0, x1, y1))
    region = (x0, y0, x1, y1)
    grid = grid_for(dist, region, args.band, args.column)
    dens_info = None if density is None else {"image": str(args.density), "extent": list(extent)}
    if args.dask:
        from .cluster import job_of, run_dask
        job = dict(job_of(dist, args.tiles, args.method, density, extent), prototypes=prototypes)
        return run_dask(args, dist, grid, target, fmt, density_info=dens_info, job=job, terrain_info=terrain_info)
    part = None
    if args.tile_of:
        k, n = args.tile_of
        n = validate.whole(n, "--tile-of N", 1, validate.MAX_PARTS)
        part = part_of(grid, k, n)
        if grid.slots < n:  # exact sharding cuts only at cell boundaries: say why a part is empty
            _note_empty(f"--tile-of {k} {n}", grid, n, part.empty)
    cells = list(part.cells()) if part is not None else None
    est = (sum(dist.expected_count(*c) for c in cells) if cells is not None else dist.expected_count(*region))
    _check_count(args, est)
    header = describe(dist, grid, part, density=dens_info, terrain=terrain_info)
    writer = open_writer(target, header, fmt, prototypes=prototypes)
    progress = _Progress(int(est), enabled=not args.quiet)
    per_area = dist.density_per_area()
    try:
        if part is None or not part.empty:
            bounds = part.bounds if part is not None else region
            _check_query(*bounds, 1.0)
            write_cells(dist, part.cells() if part is not None else grid.cells(), writer,
                        lambda area, count: progress.update(int(area * per_area), count))
        writer.commit()
    except BaseException:
        writer.abort()
        raise
    progress.update(int(est), writer.count, final=True)
    if not args.quiet:
        print(f"wrote {writer.count:,} instances ({fmt}) to {'stdout' if target.stdout else args.out}",
              file=sys.stderr)
    return 0


def _terrain(args, region):
    """(Terrain or None, its description for the outputs) from --terrain and its options."""
    if not args.terrain:
        for flag, v in (("--terrain-extent", args.terrain_extent), ("--terrain-height", args.terrain_height)):
            if v:
                raise CornerTilesError(f"{flag} needs --terrain IMG")
        return None, None
    from ..terrain import Terrain
    extent = (validate.region(*args.terrain_extent, name="--terrain-extent") if args.terrain_extent
              else tuple(region))
    height = tuple(args.terrain_height) if args.terrain_height else (0.0, 1.0)
    t = Terrain.from_file(args.terrain, extent, height, registration=args.terrain_registration)
    return t, {"image": str(args.terrain)}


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
