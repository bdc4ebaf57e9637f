# SPDX-License-Identifier: GPL-3.0-or-later
"""Tiling benchmark (issues #2, #12): corner-color clusters, repetition, local structure, throughput.

Run: .venv/bin/python bench/tiling.py   (writes the "tiling" section of docs/benchmarks.md)

Compares our three color distribution functions (stochastic hash, deterministic isotropic high-pass
sector field, semi-stochastic with uniform probabilities) with constructions we tried and rejected:
a Halton/CRT reconstruction of the thesis' construction (sec. 2.4), a rank-1 lattice (Kronecker) coloring, and our
previous deterministic function (4-neighbour kernel, replaced in issue #12; kept here only, for
comparison). The second table holds the local measures of issue #12 (checkerboard domains, locally
periodic regions, runs, isotropy) for i.i.d. colors, stochastic, old and new deterministic, in
257x257 and 1024x1024 windows.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from bench._report import write_section  # noqa: E402
from core.tiling import formula, lattice
from core.tiling.measures import local_report, tiling_report  # noqa: E402

N = 1024  # window of N x N cells
SEEDS = (0, 1, 2)
LOCAL_WINDOWS = ((256, tuple(range(8))), (1024, SEEDS))  # (cells, seeds) of the local table


def _rev(x, base, digits):
    r = np.zeros_like(x)
    for _ in range(digits):
        r = r * base + x % base
        x = x // base
    return r


def _radical_inverse(i, base):
    i = i.astype(np.float64)
    f, r = 1.0 / base, np.zeros_like(i)
    while np.any(i > 0):
        r += f * (i % base)
        i = np.floor(i / base)
        f /= base
    return r


def halton_crt(i, j, colors, seed=0, a=9, b=6):
    """Digest sec. 2.4: the unique Halton index in lattice cell (i mod 2^a, j mod 3^b), color from phi_5."""
    W, H = 2 ** a, 3 ** b
    x = np.mod(i + seed, W)
    y = np.mod(j + 7 * seed, H)
    r2 = _rev(x, 2, a)
    r3 = _rev(y, 3, b)
    # CRT: k = r2 (mod W), k = r3 (mod H)
    inv = pow(W, -1, H)
    k = r2 + W * np.mod((r3 - r2) * inv, H)
    return np.minimum((colors * _radical_inverse(k, 5)).astype(np.int64), colors - 1)


def kronecker(i, j, colors, seed=0):
    a, b = 0.7548776662466927, 0.5698402909980532  # plastic-number rank-1 lattice
    return np.floor(colors * np.mod(i * a + j * b + seed * 0.1234567, 1.0)).astype(np.int64)


OLD_SECTOR_BOUNDS = {2: [(2, 0)], 3: [(1, 100), (2, 156)], 4: [(1, 0), (2, 0), (3, 0)]}


def old_deterministic(i, j, colors, seed=0):
    """The deterministic function before issue #12 (rejected there; here for comparison only):
    sector of the field filtered with ``5*centre - (sum of the 4 axis neighbours)``. Its diagonal
    neighbours correlate positively (+0.07), which makes checkerboard domains and diagonal runs."""
    ops = formula.NP
    i, j = np.broadcast_arrays(np.asarray(i, np.int64), np.asarray(j, np.int64))
    offsets = formula.hash_offsets(ops, np.int64(seed), formula.STREAM_DETERMINISTIC)
    field = [formula.deterministic_field(ops, i + dx, j + dy, offsets) for dx, dy in
             ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))]
    tie = 2 * ((np.mod(i, formula.P) + np.mod(j, formula.P)) % 2) - 1
    x, y = (2 * (5 * field[0][k] - sum(f[k] for f in field[1:])) + tie for k in (0, 1))
    saved = formula.SECTOR_BOUNDS[colors]
    formula.SECTOR_BOUNDS[colors] = OLD_SECTOR_BOUNDS[colors]
    try:
        return np.asarray(formula.sector_color(ops, x, y, colors), np.int64)
    finally:
        formula.SECTOR_BOUNDS[colors] = saved


def _iid(i, j, colors, seed=0):
    return np.random.default_rng(1000 + seed).integers(0, colors, np.shape(i))


def _grid(fn, c, seed):
    j, i = np.mgrid[0 : N + 1, 0 : N + 1]
    return fn(i, j, c, seed)


def _local_rows():
    methods = {
        "i.i.d. (numpy)": _iid,
        "stochastic": lambda i, j, c, s: lattice.corner_colors(i, j, c, "stochastic", s),
        "deterministic, old (4-neighbour kernel, rejected)": old_deterministic,
        "deterministic (ours, isotropic 5x5)": None,  # the grid path users get
    }
    rows = []
    for c in (2, 3, 4):
        for n, seeds in LOCAL_WINDOWS:
            for name, fn in methods.items():
                reps = []
                for s in seeds:
                    if fn is None:
                        k = lattice.corner_grid(0, 0, n, n, c, "deterministic", s)
                    else:
                        j, i = np.mgrid[0 : n + 1, 0 : n + 1]
                        k = fn(i, j, c, s)
                    reps.append(local_report(k, c))
                m = lambda key: np.mean([r[key] for r in reps])  # noqa: E731
                worst = max(reps, key=lambda r: r["periodic_max"])
                rows.append(
                    f"| {c} | {n} | {name} | {m('cluster_max'):.0f} | {m('cluster_mean'):.2f} "
                    f"| {m('checker_fraction'):.3f} | {m('checker_max'):.1f} | {m('periodic_max'):.0f} "
                    f"(worst {worst['periodic_worst_offset']}) | {m('tile_periodic_max'):.1f} | {m('run_max'):.1f} "
                    f"| {m('axis_equal'):.3f} | {m('diagonal_equal'):.3f} | {m('axis_diagonal'):.3f} "
                    f"| {m('tile_freq_min'):.2f} - {m('tile_freq_max'):.2f} |")
                print(rows[-1], flush=True)
    return rows


def main() -> None:
    uniform = {c: lattice.ProbabilityMap(np.ones((c, 2, 2)), (0, 0, N + 1, N + 1)) for c in (2, 3, 4)}
    methods = {
        "stochastic": lambda i, j, c, s: lattice.corner_colors(i, j, c, "stochastic", s),
        "deterministic (ours)": lambda i, j, c, s: lattice.corner_colors(i, j, c, "deterministic", s),
        "semi (uniform probabilities)": lambda i, j, c, s: lattice.corner_colors(i, j, c, "semi", s, uniform[c]),
        "deterministic, old (4-neighbour kernel, rejected)": old_deterministic,
        "Halton/CRT (thesis 2.4, rejected)": halton_crt,
        "Kronecker rank-1 (rejected)": kronecker,
    }
    grid_modes = {"stochastic": "stochastic", "deterministic (ours)": "deterministic"}
    rows = []
    for c in (2, 3, 4):
        for name, fn in methods.items():
            if name in grid_modes:
                reps = [tiling_report(lattice.corner_grid(0, 0, N, N, c, grid_modes[name], s), c) for s in SEEDS]
            else:
                reps = [tiling_report(_grid(fn, c, s), c) for s in SEEDS]
            t0 = time.perf_counter()
            _grid(fn, c, SEEDS[0])
            dt = time.perf_counter() - t0
            grid_rate = "-"
            if name in grid_modes:
                t0 = time.perf_counter()
                lattice.corner_grid(0, 0, N, N, c, grid_modes[name], SEEDS[0])
                grid_rate = f"{(N + 1) ** 2 / (time.perf_counter() - t0) / 1e6:.1f}"
            worst = max(reps, key=lambda r: r["worst_vs_chance"])
            rows.append(
                f"| {c} | {name} | {np.mean([r['cluster_max'] for r in reps]):.0f} "
                f"| {np.mean([r['cluster_p99'] for r in reps]):.1f} | {np.mean([r['cluster_mean'] for r in reps]):.2f} "
                f"| {np.mean([r['equal_neighbour_fraction'] for r in reps]):.3f} "
                f"| {worst['worst_fraction']:.4f} at {worst['worst_offset']} | {worst['worst_vs_chance']:.2f} "
                f"| {(N + 1) ** 2 / dt / 1e6:.2f} | {grid_rate} |"
            )
            print(rows[-1], flush=True)
    local = _local_rows()
    body = (
        f"Window {N}x{N} cells ({N + 1}^2 lattice points), mean over seeds {SEEDS}; repetition = largest "
        "fraction of cells whose tile index equals the tile at an offset within +-32 cells (worst seed), "
        "against chance 1/C^4. Clusters: 4-connected same-color corner clusters. Throughput: numpy, one "
        "thread, lattice points per second, pointwise (`corner_colors` on arbitrary points) and as a "
        "grid (`corner_grid`, which hashes every lattice point once; what the index map and the CLI use).\n\n"
        "| C | method | max cluster | p99 cluster | mean cluster | equal 4-neighbours | worst repetition "
        "| x chance | Mpts/s pointwise | Mpts/s grid |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
        "Targets (issue #2): max cluster at most half the stochastic one, repetition at most 2x chance.\n\n"
        "### Local structure (issue #12)\n\n"
        f"Windows of 256x256 cells (seeds 0-7) and 1024x1024 cells (seeds {SEEDS}); means over the seeds. "
        "Checkerboard blocks: 2x2 blocks with c(p) = c(p+(1,1)), c(p+(1,0)) = c(p+(0,1)) != c(p) (chance "
        "(C-1)/C^3), domain = 4-connected region of such blocks. Periodic: for every offset d with "
        "|dx|, |dy| <= 3, the largest 4-connected region where c(p) = c(p+d) (a patch that repeats with "
        "period d), the worst offset's region (worst offset of the worst seed); tiles: the same on tile "
        "indices. Runs: longest line of one color along a row, column or diagonal. Axis/diagonal: "
        "P(c(p) = c(p+d)) for the 4 axis and the 4 diagonal neighbours, and their ratio (1 = isotropic). "
        "Tile frequencies: the rarest and the most frequent of the C^4 tiles relative to 1/C^4. "
        "Functions: `core/tiling/measures.py` (`local_report`).\n\n"
        "| C | window | method | max cluster | mean cluster | checkerboard blocks | max checkerboard domain "
        "| max periodic region | max periodic region, tiles | longest run | equal axis | equal diagonal "
        "| diagonal / axis | tile frequencies x uniform |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n" + "\n".join(local) + "\n"
    )
    print(write_section("tiling", "Corner tilings: clusters, repetition, local structure, throughput",
                        "python bench/tiling.py", body))


if __name__ == "__main__":
    main()
