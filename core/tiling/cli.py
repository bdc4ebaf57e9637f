# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core tiling`` and ``python -m core packing``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import CornerTilesError
from .formula import MODES, mode_name
from .tiles import check_colors


def mode_argument(name_of, names):
    """An argparse ``type`` for a mode option: ``name_of(text)`` gives the one name or None."""
    def mode(text):
        m = name_of(text)
        if m is None:
            raise argparse.ArgumentTypeError(f"unknown mode {text!r}; choose one of {', '.join(names)}")
        return m
    return mode


def add_parser(sub) -> None:
    p = sub.add_parser("tiling", help="evaluate a color distribution function on a lattice window")
    p.add_argument("--colors", type=int, required=True, help="number of corner colors C (2..8)")
    p.add_argument("--mode", type=mode_argument(mode_name, MODES), default="deterministic",
                   help=f"corner-color mode: {', '.join(MODES)} (semi-stochastic may be written semi)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--origin", type=int, nargs=2, default=(0, 0), metavar=("I", "J"))
    p.add_argument("--size", type=int, nargs=2, required=True, metavar=("W", "H"))
    p.add_argument("--what", choices=["corners", "tiles"], default="tiles")
    p.add_argument("--probability", nargs="+", metavar="IMG",
                   help="semi-stochastic mode: one grayscale image per color, stretched over the window")
    p.add_argument("--out", required=True, help="output .npy (row = j, column = i, from the origin); - for stdout")
    p.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    p.set_defaults(func=run_tiling)

    q = sub.add_parser("packing", help="print, write or check a tile packing")
    q.add_argument("--colors", type=int, help="number of colors C (2..8)")
    q.add_argument("--out", help="write the packing as JSON (- for stdout: the JSON alone)")
    q.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    q.add_argument("--check", metavar="FILE.json", help="validate a packing file")
    q.add_argument("--generate", action="store_true", help="construct instead of reading the shipped one")
    q.set_defaults(func=run_packing)


def load_probability_images(paths, shape_hint=None) -> np.ndarray:
    """(C, H, W) float64 weights, one grayscale image per color (RGB: the mean of R, G, B; alpha is
    ignored), read by the one image reader :func:`core.texture.imageio.read_image`."""
    from ..texture.imageio import read_image

    imgs = []
    for path in paths:
        if not Path(path).is_file():
            raise CornerTilesError(f"probability image {path}: no such file")
        try:
            img = read_image(path).astype(np.float64)
        except CornerTilesError as exc:
            raise CornerTilesError(f"probability image {exc}") from None
        imgs.append(img[..., :3].mean(axis=2) if img.shape[2] >= 3 else img[..., 0])
    shapes = {im.shape for im in imgs}
    if len(shapes) > 1:
        raise CornerTilesError(
            "probability images have different sizes: "
            + ", ".join(f"{p} {im.shape[1]}x{im.shape[0]}" for p, im in zip(paths, imgs))
        )
    return np.stack(imgs)


def run_tiling(args) -> int:
    from ..atomic import check_output, info_stream
    from .lattice import ProbabilityMap, check_seed, corner_grid, tile_grid

    if args.out != "-" and Path(args.out).suffix.lower() != ".npy":
        raise CornerTilesError(f"--out must be a .npy file, not {args.out}")
    target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)
    c = check_colors(args.colors)
    check_seed(args.seed)
    w, h = args.size
    if w <= 0 or h <= 0:
        raise CornerTilesError(f"--size must be positive, not {w} {h}")
    i0, j0 = args.origin
    prob = None
    if args.mode == "semi-stochastic":
        if not args.probability:
            raise CornerTilesError("--mode semi-stochastic needs --probability with one image per color")
        if len(args.probability) != c:
            raise CornerTilesError(f"--probability needs {c} images (one per color), got {len(args.probability)}")
        prob = ProbabilityMap(load_probability_images(args.probability), (i0, j0, i0 + w + 1, j0 + h + 1))
    elif args.probability:
        raise CornerTilesError("--probability only applies to --mode semi-stochastic")
    fn = corner_grid if args.what == "corners" else tile_grid
    arr = fn(i0, j0, w, h, c, args.mode, args.seed, prob)
    _save_npy(target, arr.astype(np.int32))
    print(f"wrote {'stdout' if target.stdout else args.out}: {args.what} {arr.shape[1]}x{arr.shape[0]} "
          f"({args.mode}, C={c}, seed {args.seed})", file=info_stream(target))
    return 0


def _save_npy(target, arr) -> None:
    from ..atomic import atomic_write

    with atomic_write(target) as fh:
        np.save(fh, arr)


def run_packing(args) -> int:
    from .packing import explain_packing, get_packing, read_packing_file, write_packing_file
    from .packing_search import generate_packing

    if args.check:
        colors, rows, _ = read_packing_file(args.check)
        check_colors(colors)
        if args.colors is not None and args.colors != colors:
            raise CornerTilesError(f"{args.check} is a packing of {colors} colors, not {args.colors}")
        problems = explain_packing(rows, colors)
        if problems:
            print(f"{args.check}: INVALID packing of {colors} colors:", file=sys.stderr)
            for line in problems:
                print(f"  - {line}", file=sys.stderr)
            return 1
        print(f"{args.check}: valid packing of {colors} colors ({colors ** 4} tiles, {rows.shape[0]}x{rows.shape[1]})")
        return 0
    if args.colors is None:
        raise CornerTilesError("packing needs --colors C (or --check FILE)")
    c = check_colors(args.colors)
    target = None
    if args.out is not None:
        from ..atomic import check_output
        target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)
    elif args.no_clobber:
        raise CornerTilesError("--no-clobber needs --out FILE")
    if args.generate:
        rows, method = generate_packing(c)
    else:
        rows, method = get_packing(c), "shipped"
    width = len(str(c ** 4 - 1))
    if target is None or not target.stdout:  # with --out - stdout holds the JSON alone
        for r in rows:
            print(" ".join(f"{int(t):>{width}d}" for t in r))
    if target is not None:
        write_packing_file(target, rows, c, method=method)
        print(f"wrote {'stdout' if target.stdout else args.out}", file=sys.stderr)
    return 0
