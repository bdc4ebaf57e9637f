# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core points ...``: measure and optimise point sets.

- ``points measure FILE [--open [--rect X0 Y0 X1 Y1] [--margin M]] [--spectrum]``: FILE holds one
  "x y" line per point (text; commas allowed, extra columns and one header line such as the
  "x,y,rank,tile" of ``points region --out x.csv`` are skipped) or an (n, >=2) ``.npy`` array; prints
  δX, δ̄X, ψ6 (thesis bond-angle form and PSA's ring-edge form) on the torus, or the border-corrected
  distances with ``--open``.
- ``points optimize --method fpo|ccvt --n N --seed S --out FILE.txt``: optimises N uniform random
  points on the unit torus and writes them in [0,1), in progressive rank order (every prefix of the
  file is well spaced): a real (n, 2) ``.npy`` array for a ``.npy`` name, else one "x y" text line
  per point. The method's target ends the run (FPO: δX 0.925, or δX stopped growing; CCVT: the
  swap tolerance). ``--iterations N`` caps it; a run the cap stopped before its target is still
  written, says so on stderr and exits with status 3 (:data:`EXIT_CAPPED`).

Other point commands (``points region``) plug in through ``core.points.region.add_region_parser``.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from ..errors import CornerTilesError

METHODS = ("fpo", "ccvt")
EXIT_CAPPED = 3  # points optimize: --iterations stopped the run before its target (output written)


def load_points(path: str) -> np.ndarray:
    """Read an (n, 2) point array from a ``.npy`` file or a text file of "x y" lines."""
    if not os.path.exists(path):
        raise CornerTilesError(f"point file not found: {path}")
    if os.path.isdir(path):
        raise CornerTilesError(f"{path} is a folder, not a point file.")
    try:
        if path.lower().endswith(".npy"):
            pts = np.load(path, allow_pickle=False)
        else:
            with open(path) as fh:
                rows = [ln.replace(",", " ").split() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
            if rows and not _is_number(rows[0][0]):  # a header line such as "x,y,rank,tile"
                rows = rows[1:]
            if any(len(r) < 2 for r in rows):
                raise CornerTilesError(f"{path}: every line must hold two numbers 'x y'.")
            pts = np.array([[float(r[0]), float(r[1])] for r in rows], dtype=np.float64).reshape(-1, 2)
    except CornerTilesError:
        raise
    except (ValueError, OSError) as exc:
        raise CornerTilesError(f"cannot read points from {path}: {exc}") from None
    try:
        pts = np.asarray(pts, dtype=np.float64)
    except (TypeError, ValueError):
        raise CornerTilesError(f"{path}: the array does not hold numbers (dtype {pts.dtype}).") from None
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise CornerTilesError(f"{path}: expected an (n, 2) array of points, got shape {pts.shape}.")
    return pts[:, :2]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def save_points(path, pts: np.ndarray) -> None:
    """Write the points atomically (:mod:`core.atomic`): an (n, 2) ``.npy`` array for a ``.npy``
    name, else one "x y" text line per point (round-trip exact). ``path`` may be a checked
    :class:`core.atomic.Target` (``-``: text to stdout)."""
    from ..atomic import AtomicFile, Target

    name = path.given if isinstance(path, Target) else os.fspath(path)
    npy = name.lower().endswith(".npy")
    with AtomicFile(path, option=None, binary=npy) as f:
        if npy:  # np.save(path) would append ".npy" to other names
            np.save(f.fh, np.asarray(pts, dtype=np.float64))
        else:
            np.savetxt(f.fh, pts, fmt="%.17g")


def _cmd_measure(args) -> int:
    from .measures import measure

    pts = load_points(args.file)
    if len(pts) < 3:
        raise CornerTilesError(f"{args.file}: need at least 3 points, got {len(pts)}.")
    if args.open:
        from .. import validate

        if args.rect is not None:
            validate.region(*args.rect, name="--rect")
        if args.margin is not None:
            validate.number(args.margin, "--margin")
        m = measure(pts, torus=False, rect=args.rect, margin=args.margin)
        print(f"points: {m['n']} ({m['n_inner']} away from the border)")
        print(f"d_max: {m['d_max']:.6g}")
        print(f"global mindist (delta_X): {m['delta_min']:.4f}")
        print(f"average mindist (mean delta_X): {m['delta_avg']:.4f}")
        return 0
    if pts.min() < 0 or pts.max() >= 1:
        raise CornerTilesError(
            f"{args.file}: coordinates must lie in [0,1) for toroidal measures; use --open for "
            "other sets.")
    m = measure(pts, spectrum=args.spectrum)
    print(f"points: {m['n']}")
    print(f"d_max: {m['d_max']:.6g}")
    print(f"global mindist (delta_X): {m['delta_min']:.4f}")
    print(f"average mindist (mean delta_X): {m['delta_avg']:.4f}")
    print(f"psi6 bond angles (thesis eq. 4.3): {m['psi6_bond']:.4f}")
    print(f"psi6 ring edges (PSA): {m['psi6_psa']:.4f}")
    if args.spectrum:
        print(f"radial power peak at frequency: {m['peak_frequency']}")
        low = m["radial_power"][: max(1, m["peak_frequency"] // 2)]
        print(f"mean power below half the peak frequency: {float(np.mean(low)):.4f}")
        print(f"mean anisotropy (dB): {float(np.nanmean(m['anisotropy_db'])):.2f}")
    return 0


def optimize(method: str, n: int, seed: int, iterations: int | None = None,
             points_per_site: int | None = None):
    """Optimise n uniform random points with ``method``; returns (points in rank order, info).
    ``iterations``: a cap (None: the method's target ends the run)."""
    from .ccvt import ccvt
    from .fpo import fpo
    from .progressive import progressive_rank

    if method not in METHODS:
        raise CornerTilesError(f"unknown method {method!r}; use one of: {', '.join(METHODS)}.")
    if n < 4:
        raise CornerTilesError(f"--n must be at least 4 points, got {n}.")
    if n > 1_000_000:
        raise CornerTilesError(f"--n {n} is too large (at most 1,000,000 points).")
    if seed < 0 or seed >= 2 ** 32:
        raise CornerTilesError(f"--seed must be a 32-bit unsigned integer, got {seed}.")
    rng = np.random.default_rng(seed)
    init = rng.random((n, 2))
    if method == "fpo":
        kw = {} if iterations is None else {"max_iterations": iterations}
        pts, info = fpo(init, seed=seed, **kw)
    else:
        kw = {} if iterations is None else {"max_iterations": iterations}
        if points_per_site is not None:
            kw["points_per_site"] = points_per_site
        pts, info = ccvt(init, seed=seed, **kw)
    ranks = progressive_rank(pts, seed=seed)
    return pts[np.argsort(ranks)], info


def _cmd_optimize(args) -> int:
    from ..atomic import check_output, info_stream
    from .measures import measure

    target = check_output(args.out, no_clobber=args.no_clobber, allow_stdout=True)  # before the optimisation
    t0 = time.perf_counter()
    pts, info = optimize(args.method, args.n, args.seed, args.iterations, args.points_per_site)
    save_points(target, pts)
    m = measure(pts)
    log = info_stream(target)
    how = ", ".join(x for x in (f"kernel {info['kernel']}" if info.get("kernel") else "",
                                info.get("schedule") or "") if x)
    print(f"{args.method}: {len(pts)} points, {info['iterations']} iterations "
          f"({info['stopped']}), {time.perf_counter() - t0:.2f} s" + (f" ({how})" if how else ""), file=log)
    print(f"delta_X {m['delta_min']:.4f}  mean delta_X {m['delta_avg']:.4f}  "
          f"psi6 (thesis) {m['psi6_bond']:.4f}  psi6 (PSA) {m['psi6_psa']:.4f}", file=log)
    print(f"wrote {'stdout' if target.stdout else args.out} (rank order)", file=log)
    if info["stopped"] == "max_iterations":
        goal = "delta_X 0.925" if args.method == "fpo" else "the swap tolerance"
        print(f"stopped by --iterations {args.iterations} before reaching {goal} "
              f"(exit status {EXIT_CAPPED}); raise or drop --iterations", file=sys.stderr)
        return EXIT_CAPPED
    return 0


def add_parser(subparsers):
    p = subparsers.add_parser("points", help="measure and optimise blue-noise point sets")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    points_sub = p.add_subparsers(dest="points_command", metavar="ACTION")

    pm = points_sub.add_parser("measure", help="print delta_X, mean delta_X, psi6 of a point file")
    pm.add_argument("file", help='text file of "x y" lines (or the CSV of points region), or an (n, >=2) .npy array')
    pm.add_argument("--open", action="store_true",
                    help="not periodic: a set in a rectangle (border points left out)")
    pm.add_argument("--rect", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                    help="rectangle of an --open set (default: bounding box)")
    pm.add_argument("--margin", type=float, help="border margin of an --open set (default 2 d_max)")
    pm.add_argument("--spectrum", action="store_true", help="also the radial power spectrum")
    pm.set_defaults(func=_cmd_measure)

    po = points_sub.add_parser("optimize", help="make a blue-noise set on the unit torus")
    po.add_argument("--method", required=True, help="fpo or ccvt")
    po.add_argument("--n", type=int, required=True, help="number of points")
    po.add_argument("--seed", type=int, default=0, help="32-bit seed (default 0)")
    po.add_argument("--out", required=True, help='output: FILE.npy (an (n, 2) array) or a text file, one "x y" line '
                    'per point; - for stdout (text)')
    po.add_argument("--no-clobber", action="store_true", help="refuse to replace an existing output")
    po.add_argument("--iterations", type=int,
                    help="cap on iterations (CCVT: per coarse-to-fine level; default: none, the target ends "
                    f"the run); a run the cap stopped before its target exits with status {EXIT_CAPPED}")
    po.add_argument("--points-per-site", type=int, help="CCVT samples per site (default 512)")
    po.set_defaults(func=_cmd_optimize)

    from .region import add_region_parser
    add_region_parser(points_sub)
    return p
