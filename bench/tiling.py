"""Tiling benchmark (issue #2): corner-color clusters, local repetition and throughput.

Run: .venv/bin/python bench/tiling.py   (writes the "tiling" section of docs/benchmarks.md)

Compares our three color distribution functions (stochastic hash, deterministic high-pass sector
field, semi-stochastic with uniform probabilities) with two constructions we tried and rejected: the
digest's Halton/CRT reconstruction (sec. 2.4) and a rank-1 lattice (Kronecker) coloring.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from bench._report import write_section  # noqa: E402
from core import lattice  # noqa: E402
from core.tiling_measures import tiling_report  # noqa: E402

N = 1024  # window of N x N cells
SEEDS = (0, 1, 2)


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


def _grid(fn, c, seed):
    j, i = np.mgrid[0 : N + 1, 0 : N + 1]
    return fn(i, j, c, seed)


def main() -> None:
    uniform = {c: lattice.ProbabilityMap(np.ones((c, 2, 2)), (0, 0, N + 1, N + 1)) for c in (2, 3, 4)}
    methods = {
        "stochastic": lambda i, j, c, s: lattice.corner_colors(i, j, c, "stochastic", s),
        "deterministic (ours)": lambda i, j, c, s: lattice.corner_colors(i, j, c, "deterministic", s),
        "semi (uniform probabilities)": lambda i, j, c, s: lattice.corner_colors(i, j, c, "semi", s, uniform[c]),
        "Halton/CRT (digest 2.4, rejected)": halton_crt,
        "Kronecker rank-1 (rejected)": kronecker,
    }
    rows = []
    for c in (2, 3, 4):
        for name, fn in methods.items():
            reps = [tiling_report(_grid(fn, c, s), c) for s in SEEDS]
            t0 = time.perf_counter()
            _grid(fn, c, SEEDS[0])
            dt = time.perf_counter() - t0
            worst = max(reps, key=lambda r: r["worst_vs_chance"])
            rows.append(
                f"| {c} | {name} | {np.mean([r['cluster_max'] for r in reps]):.0f} "
                f"| {np.mean([r['cluster_p99'] for r in reps]):.1f} | {np.mean([r['cluster_mean'] for r in reps]):.2f} "
                f"| {np.mean([r['equal_neighbour_fraction'] for r in reps]):.3f} "
                f"| {worst['worst_fraction']:.4f} at {worst['worst_offset']} | {worst['worst_vs_chance']:.2f} "
                f"| {(N + 1) ** 2 / dt / 1e6:.1f} |"
            )
            print(rows[-1], flush=True)
    body = (
        f"Window {N}x{N} cells ({N + 1}^2 lattice points), mean over seeds {SEEDS}; repetition = largest "
        "fraction of cells whose tile index equals the tile at an offset within +-32 cells (worst seed), "
        "against chance 1/C^4. Clusters: 4-connected same-color corner clusters. Throughput: numpy, one "
        "thread, lattice points per second.\n\n"
        "| C | method | max cluster | p99 cluster | mean cluster | equal 4-neighbours | worst repetition | x chance | Mpts/s |\n"
        "|---|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
        "Targets (issue #2): max cluster at most half the stochastic one, repetition at most 2x chance."
    )
    print(write_section("tiling", "Corner tilings: clusters, repetition, throughput", "python bench/tiling.py", body))


if __name__ == "__main__":
    main()
