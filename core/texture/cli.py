# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core texture build|preview``."""

from __future__ import annotations

import math

import argparse
import sys
from pathlib import Path

from ..errors import CornerTilesError
from ..tiling.cli import mode_argument
from .preview import MODES as PREVIEW_MODES, preview_mode


class _Ordered(argparse.Action):
    """Keep --example and --channel in command-line order (a channel belongs to the example before it)."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = getattr(namespace, self.dest, None) or []
        items.append((self.const, values))
        setattr(namespace, self.dest, items)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("texture", help="texture tile sets: build from examples, preview")
    sub = p.add_subparsers(dest="texture_command", metavar="ACTION", parser_class=type(p))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    b = sub.add_parser("build", help="build a corner-tile texture set from example images")
    b.add_argument("--example", dest="inputs", action=_Ordered, const="example", required=True,
                   metavar="IMAGE", help="example texture (PNG/JPEG/TIFF, 8/16 bit, gray/RGB/RGBA) or "
                        "skimage:gravel|grass|brick (bundled with scikit-image); repeatable")
    b.add_argument("--channel", dest="inputs", action=_Ordered, const="channel", metavar="NAME=IMAGE",
                   help="extra channel of the preceding example (normal=N.png, roughness=R.png, ...)")
    b.add_argument("--colors", type=int, default=None,
                   help="corner colors C (2..4; default 4: 256 tiles, the least lattice at a distance)")
    b.add_argument("--tile-size", type=int, default=None,
                   help="tile size in pixels (even; default: up to 128 px, from the example size)")
    b.add_argument("--gutter", type=int, default=0, help="gutter in pixels around each tile in the atlas")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--assign", choices=("balanced", "by-color"), default="balanced",
                   help="balanced: examples share the tiles equally; by-color: color c stands for example c mod E")
    b.add_argument("--out", required=True, metavar="DIR")
    b.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing tile set")
    b.add_argument("--quiet", action="store_true")
    b.set_defaults(func=_build)

    v = sub.add_parser("preview", help="render a tile set with the CPU reference renderer")
    v.add_argument("dir", metavar="DIR")
    v.add_argument("--cells", type=int, nargs=2, default=(8, 8), metavar=("W", "H"))
    v.add_argument("--scale", type=int, default=64, metavar="K", help="output pixels per cell")
    v.add_argument("--mode", type=mode_argument(preview_mode, PREVIEW_MODES), default="deterministic",
                   help=f"{', '.join(PREVIEW_MODES)} (semi-stochastic may be written semi)")
    v.add_argument("--probability", nargs="+", metavar="IMG",
                   help="semi-stochastic mode: one grayscale image per color, stretched over the preview window")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--origin", type=int, nargs=2, default=(0, 0), metavar=("I", "J"))
    v.add_argument("--filter", choices=("nearest", "bilinear"), default="nearest")
    v.add_argument("--channel", default="color")
    v.add_argument("--out", required=True, metavar="PREVIEW.png", help="output PNG; - for stdout")
    v.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    v.set_defaults(func=_preview)


class BuildProgress:
    """``progress(stage, fraction)`` for ``texture build``, on ``stream`` (stderr) only.

    On a terminal: one line "building: corners 40%" rewritten in place and erased at the end.
    Otherwise (log files, pipes): a "building: STAGE N%" line each time a stage passes 25, 50, 75
    or 100 %.
    """

    def __init__(self, stream, enabled: bool = True) -> None:
        self.stream = stream
        self.enabled = enabled
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.last = None  # (stage, shown value)
        self.width = 0

    def __call__(self, stage: str, fraction: float) -> None:
        if not self.enabled:
            return
        pct = int(round(100 * min(max(float(fraction), 0.0), 1.0)))
        shown = pct if self.tty else 25 * (pct // 25)
        if (stage, shown) == self.last or (not self.tty and shown == 0):
            return
        self.last = (stage, shown)
        text = f"building: {stage} {shown}%"
        if self.tty:
            self.stream.write("\r" + text.ljust(self.width))
            self.width = max(self.width, len(text))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()
        self.width = 0


def _build(args) -> int:
    from .build import build_tileset, load_example

    from .tileset_io import check_output

    check_output(args.out, no_clobber=args.no_clobber, option="--out", create_parents=False)
    groups: list[tuple[str, dict]] = []
    for kind, value in args.inputs or []:
        if kind == "example":
            groups.append((value, {}))
        else:
            if not groups:
                raise CornerTilesError(f"--channel {value}: give the --example it belongs to first")
            if "=" not in value:
                raise CornerTilesError(f"--channel {value}: expected NAME=IMAGE, e.g. normal=normal.png")
            name, path = value.split("=", 1)
            if name in groups[-1][1]:
                raise CornerTilesError(f"--channel {name} given twice for {groups[-1][0]}")
            groups[-1][1][name] = path
    exs = [load_example(path, chans, name=path) for path, chans in groups]

    progress = BuildProgress(sys.stderr, enabled=not args.quiet)
    try:
        ts = build_tileset(exs, args.colors, args.tile_size, gutter=args.gutter, seed=args.seed,
                           out=args.out, progress=progress, assign=args.assign, no_clobber=args.no_clobber)
    finally:
        progress.close()
    print(f"wrote {ts.path} ({ts.colors ** 4} tiles of {ts.tile_size} px, atlas "
          f"{ts.meta['atlas_size'][0]}x{ts.meta['atlas_size'][1]}, channels {', '.join(ts.channel_names)}, "
          f"{ts.meta['method']['build_seconds']} s)")
    method = ts.meta["method"]
    per = [p for p in method.get("structure_period", []) if p]
    if per and not method.get("structure_aligned"):
        step = math.lcm(*per, 2)
        print(f"note: the example's courses repeat every {' x '.join(str(p) for p in per)} px; a tile size "
              f"that is a multiple of {step} px keeps them continuous across tiles (e.g. --tile-size "
              f"{max(step, ts.tile_size // step * step)})")
    return 0


def _preview(args) -> int:
    from .imageio import from_float, write_png
    from .preview import render
    from .tileset_io import read_tileset

    from ..atomic import check_output, info_stream

    out = Path(args.out)
    if args.out != "-" and out.suffix.lower() != ".png":
        raise CornerTilesError(f"--out {out}: the preview is written as PNG; the file name must end in .png")
    target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)
    ts = read_tileset(args.dir)
    prob = None
    if args.mode == "semi-stochastic":
        from ..tiling.lattice import ProbabilityMap
        from ..tiling.cli import load_probability_images

        if not args.probability or len(args.probability) != ts.colors:
            raise CornerTilesError(f"--mode semi-stochastic needs --probability with one image per color "
                                   f"({ts.colors} for this tile set)")
        (i0, j0), (w, h) = args.origin, args.cells
        prob = ProbabilityMap(load_probability_images(args.probability), (i0, j0, i0 + w + 1, j0 + h + 1))
    elif args.probability:
        raise CornerTilesError("--probability only applies to --mode semi-stochastic")
    img = render(ts, cells=tuple(args.cells), origin=tuple(args.origin), px_per_cell=args.scale,
                 mode=args.mode, seed=args.seed, filter=args.filter, channel=args.channel, probability=prob)
    depth = next(ch["bit_depth"] for ch in ts.meta["channels"] if ch["name"] == args.channel)
    write_png(target, from_float(img, depth))
    print(f"wrote {'stdout' if target.stdout else args.out} ({img.shape[1]}x{img.shape[0]} px, {args.mode}, "
          f"{args.filter})", file=info_stream(target))
    return 0
