# SPDX-License-Identifier: GPL-3.0-or-later
"""Point-set benchmark (issue #5): FPO, CCVT and baselines at n = 1024 and 4096.

Run: .venv/bin/python bench/points.py [--quick]   (writes the "points" section of docs/benchmarks.md)

For each method: δX, δ̄X (relative to d_max), ψ6 in both conventions (thesis bond angles; PSA ring
edges, the convention of docs/reference-figures.md), wall and CPU time, peak traced memory, iterations,
and δX of the 1/4 and 1/2 prefixes of the progressive order. FPO: the default engine (locally
updated Delaunay triangulation) for three seeds, the kNN engine for one. Baselines: uniform random, and scipy's
``qmc.PoissonDisk`` (not periodic: measured as an open set, border points left out, as in
docs/reference-figures.md).
"""

from __future__ import annotations

import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from scipy.stats import qmc  # noqa: E402

from bench._report import write_section  # noqa: E402
from core.points.ccvt import ccvt  # noqa: E402
from core.points.fpo import fpo  # noqa: E402
from core.points.measures import d_max, measure  # noqa: E402
from core.points.progressive import prefix_quality, progressive_rank  # noqa: E402

# reference C++ times on this kind of machine (docs/reference-figures.md)
REF_TIME = {("FPO", 1024): 0.26, ("FPO", 4096): 2.5, ("CCVT", 1024): 4.7, ("CCVT", 4096): 27.0}


def run(fn, mem_fn=None):
    """Time ``fn`` (wall and CPU), then trace the peak memory of ``mem_fn`` (a short run of the same
    thing: the peak is reached in every round, and tracemalloc would distort the timing)."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    tracemalloc.start()
    (mem_fn or fn)()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, wall, cpu, peak / 2 ** 20


def row(name, n, pts, wall, cpu, mem, iters="–", torus=True, prefix=True, ref=None):
    if torus:
        m = measure(pts)
        psi_b, psi_p = f"{m['psi6_bond']:.3f}", f"{m['psi6_psa']:.3f}"
    else:
        m = measure(pts, torus=False, rect=(0, 0, 1, 1))
        psi_b = psi_p = "–"
    pq = "–"
    if prefix:
        q = prefix_quality(pts, progressive_rank(pts), fractions=(0.25, 0.5))
        r = prefix_quality(pts, progressive_rank(pts, method="greedy"), fractions=(0.25, 0.5))
        pq = (f"{q[0.25]['delta_min']:.3f} / {q[0.5]['delta_min']:.3f} "
              f"(greedy {r[0.25]['delta_min']:.3f} / {r[0.5]['delta_min']:.3f})")
    ratio = f"{cpu / ref:.1f}x" if ref else "–"
    t = f"{wall:.2f} s / {cpu:.2f} s" if wall is not None else "–"
    return (f"| {name} | {len(pts)} | {m['delta_min']:.3f} | {m['delta_avg']:.3f} | {psi_b} | "
            f"{psi_p} | {t} | {ratio} | {mem:.0f} MB | {iters} | {pq} |")


def main(quick=False):
    sizes = (1024,) if quick else (1024, 4096)
    rows = []
    for n in sizes:
        init = np.random.default_rng(n).random((n, 2))
        rows.append(row("uniform random", n, init, None, None, 0.0, prefix=False))
        r = 0.725 * d_max(n)
        (pd, wall, cpu, mem) = run(lambda: qmc.PoissonDisk(d=2, radius=r, seed=n).fill_space())
        rows.append(row("scipy qmc.PoissonDisk fill_space, r = 0.725 d_max (open square)", n, pd,
                        wall, cpu, mem, torus=False, prefix=False))
        for engine, seeds in (("dynamic", (0, 1, 2)), ("knn", (0,))):
            for seed in seeds if not quick else seeds[:1]:
                init = np.random.default_rng(1000 * n + seed).random((n, 2))
                (res, wall, cpu, mem) = run(
                    lambda: fpo(init, seed=seed, engine=engine, max_iterations=1000),
                    lambda: fpo(init, seed=seed, engine=engine, max_iterations=3))
                pts, info = res
                label = ("locally updated Delaunay (default)" if engine == "dynamic"
                         else "kNN engine (the plane's engine)")
                rows.append(row(f"FPO (ours, {label}), seed {seed}", n, pts, wall, cpu, mem,
                                f"{info['iterations']} ({info['stopped']})", ref=REF_TIME[("FPO", n)]))
        pps_list = (256, 512)
        for pps in pps_list:
            init = np.random.default_rng(2000 * n).random((n, 2))
            (res, wall, cpu, mem) = run(lambda: ccvt(init, seed=0, points_per_site=pps),
                                        lambda: ccvt(init, seed=0, points_per_site=pps,
                                                     max_iterations=2))
            pts, info = res
            rows.append(row(f"CCVT (ours), {pps} samples per site", n, pts, wall, cpu, mem,
                            f"{info['iterations']} ({info['stopped']})", ref=REF_TIME[("CCVT", n)]))
    head = ("| method | n | δX | δ̄X | ψ6 thesis (bond) | ψ6 PSA (ring) | time wall / CPU | "
            "CPU vs C++ ref | peak mem | iterations | prefix δX 1/4 / 1/2 |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|")
    body = (
        "All sets on the unit torus unless marked open; δX, δ̄X relative to d_max = "
        "sqrt(2/(sqrt(3) n)). ψ6 thesis = bond-angle form (eq. 4.3), ψ6 PSA = ring-edge form "
        "(docs/reference-figures.md uses PSA's). Time: wall clock and CPU time of this process (the "
        "machine is shared, so wall time can be inflated; the ratio uses CPU time against the "
        "reference C++ figures 0.26 s / 2.5 s (FPO) and 4.7 s / 27 s (CCVT, 1024 samples per site)). "
        "Peak memory: tracemalloc peak of a short run of the same call (2-3 iterations; the peak "
        "is reached every round). Prefix: δX (relative to d_max of the prefix) of "
        "the first 1/4 and 1/2 of the progressive order (`progressive_rank`, the ranks every "
        "optimised set carries), and of the plain greedy farthest-point order "
        "(`progressive_rank(..., method=\"greedy\")`). FPO stops at δX >= 0.925. Engines: the default "
        "keeps one toroidal Delaunay triangulation updated locally (core/points/torus_dt.py); the "
        "kNN engine (used in the plane for tile windows) finds empty circles from nearest "
        "neighbours. Iteration counts vary with the seed (the reference's 62/131 are one run each).\n\n"
        + head + "\n" + "\n".join(rows) + "\n\n"
        "Reference (docs/reference-figures.md, C++/PSA): FPO 1024: δX 0.925, δ̄X 0.933, ψ6 PSA 0.414, "
        "0.26 s (62 it.); FPO 4096: 0.925 / 0.932 / 0.420, 2.5 s (131 it.); CCVT 1024 (1024 samples "
        "per site): 0.710 / 0.856 / 0.404, 4.7 s; uniform random 1024: 0.009 / 0.457 / 0.367; "
        "PoissonDisk fill_space 1033: 0.728 / 0.802."
    )
    cmd = ".venv/bin/python bench/points.py" + (" --quick" if quick else "")
    write_section("points", "Point sets: FPO, CCVT, baselines (issue #5)", cmd, body)
    print(body)


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
