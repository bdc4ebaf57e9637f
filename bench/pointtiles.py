# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark of the corner-tile point sets: single tile vs 16x16 tilings, thinning, region throughput.

Run from the repo root: ``.venv/bin/python bench/pointtiles.py``; writes section "pointtiles" of
docs/benchmarks.md.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from bench._report import write_section  # noqa: E402
from core.points import region, tiled  # noqa: E402
from core.points.hexagonal import hex_spacing  # noqa: E402
from core.points.progressive import prefix_quality, progressive_rank  # noqa: E402
from core.tiling.tiles import tiles_from_corners  # noqa: E402

SIZE = 16


def single_tile(pt):
    """Each tile alone (an open set): δX = min within-tile NN, δ̄X over points >= 1 d_max from its border."""
    dm = hex_spacing(pt.mean_points)
    mins, avgs = [], []
    for t in range(pt.tiles):
        p = pt.tile_points(t)
        d, _ = cKDTree(p).query(p, k=2)
        nn = d[:, 1] / dm
        inner = np.all((p >= dm) & (p <= 1 - dm), axis=1)
        mins.append(nn.min())
        avgs.append(nn[inner])
    return float(min(mins)), float(np.concatenate(avgs).mean())


def grids(c):
    yield "i.i.d. random corner colors", tiled.random_grid(SIZE, SIZE, c, seed=1)
    from core.tiling.lattice import tile_grid
    for mode in ("deterministic", "stochastic"):
        yield f"lattice `{mode}`, seed 0", tile_grid(0, 0, SIZE, SIZE, c, mode, 0)
    yield "constant color 0 (adversarial)", tiles_from_corners(np.zeros((SIZE + 1, SIZE + 1), int), c)
    j, i = np.indices((SIZE + 1, SIZE + 1))
    yield "checkerboard colors (adversarial)", tiles_from_corners((i + j) % 2, c)


def f3(v):
    return f"{v:.3f}"


def set_section(name, pt):
    rows = []
    dx, dxa = single_tile(pt)
    rows.append(f"| single tile (each tile alone, open) | {pt.mean_points:.1f}/tile | {f3(dx)} | {f3(dxa)} | – | – |")
    lat_grid = None
    for gname, g in grids(pt.colors):
        m = tiled.measure_tiling(pt, g)
        rows.append(f"| {SIZE}x{SIZE} tiling, {gname} | {m['points']} | {f3(m['delta_x'])} | "
                    f"{f3(m['avg_delta_x'])} | {f3(m.get('psi6_bond', float('nan')))} | "
                    f"{f3(m.get('psi6_psa', float('nan')))} |")
        if lat_grid is None or "deterministic" in gname:
            lat_grid = (gname, g)
    w = tiled.worst_case_mindist(pt)
    rows.append(f"| **every valid tiling** (exact min over all neighbour pairs) | – | **{f3(w['overall'])}** "
                "| – | – | – |")
    thin = []
    gname, g = lat_grid
    full = tiled.tiling_points(pt, g)
    for rho in (0.5, 0.25, 0.125):
        m = tiled.measure_tiling(pt, g, rho)
        thin.append(f"| {rho * 100:g} % | {m['points']} ({m['points'] / len(full):.3f} of {len(full)}) | "
                    f"{f3(m['delta_x'])} | {f3(m['avg_delta_x'])} | {f3(m['psi6_psa'])} |"
                    if "psi6_psa" in m else
                    f"| {rho * 100:g} % | {m['points']} ({m['points'] / len(full):.3f}) | "
                    f"{f3(m['delta_x'])} | {f3(m['avg_delta_x'])} | – |")
    c = rho_curve(pt, g)
    thin.append(f"| every ρ = k/32, 1/8 <= ρ < 1 (28 values) | – | min {f3(c['min'])}, mean {f3(c['mean'])} | "
                f"mean {f3(c['mean_avg'])} | – |")
    size = pt.x.size
    out = [
        f"### `{name}` (C = {pt.colors}, {pt.tiles} tiles, {size} points, method {pt.method})",
        "",
        "δX, δ̄X relative to d_max of the tiling's density; open sets, points closer than one d_max to "
        "the outer border of the tiling left out as queries (neighbours still count). ψ6 over the "
        "open Delaunay triangulation (border included), thesis bond-angle variant and PSA's variant.",
        "",
        "| set | points | δX | δ̄X | ψ6 (bond) | ψ6 (PSA) |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        f"Density thinning (keep rank < ρ) on the {gname} tiling; δX, δ̄X relative to d_max of the kept density:",
        "",
        "| ρ | kept points | δX | δ̄X | ψ6 (PSA) |",
        "|---|---|---|---|---|",
        *thin,
        "",
    ]
    return "\n".join(out)


def rho_curve(pt, g, ks=range(4, 32)):
    """δX over the thinned tilings at ρ = k/32: min and mean, and the mean of δ̄X."""
    ms = [tiled.measure_tiling(pt, g, k / 32, psi=False) for k in ks]
    dx = np.array([m["delta_x"] for m in ms])
    return {"min": float(dx.min()), "mean": float(dx.mean()),
            "mean_avg": float(np.mean([m["avg_delta_x"] for m in ms]))}


def prefix_curve(pts, ranks, step=32):
    """δX of the prefixes rank < k for k = n/8, n/8 + n/32, ... < n: min and mean; mean of δ̄X."""
    n = len(pts)
    q = prefix_quality(pts, ranks, fractions=[k / n for k in range(n // 8, n, n // step)])
    dx = np.array([v["delta_min"] for v in q.values()])
    return float(dx.min()), float(dx.mean()), float(np.mean([v["delta_avg"] for v in q.values()]))


def ranks_section():
    """Nested against farthest-point (greedy) ranks: FPO sets on the torus, and the C = 2 FPO tile
    regions (same positions as the bundled set) thinned on a 16x16 tiling."""
    from core.points.fpo import fpo

    lines = ["### Progressive ranks: nested levels against farthest-point order", "",
             "Same positions, two orders (`core.points.progressive`): `greedy` = farthest-point order; "
             "`nested` = the 1/4 set as a minimum-degree independent set at the largest spacing (bisection), "
             "the 1/8 set inside it, the 1/2 set around it, swap-refined, farthest-point order inside each "
             "level. FPO sets: `fpo(default_rng(1).random((n, 2)), seed=0)`. δX / δ̄X of the prefix "
             "rank < f·n relative to d_max of the prefix; \"every k\": prefixes k = n/8, n/8 + n/32, ... < n.",
             "", "| set | order | 1/8 | 1/4 | 1/2 | every k: min δX / mean δX / mean δ̄X | ranking time |",
             "|---|---|---|---|---|---|---|"]
    for n in (1024, 4096):
        pts, _ = fpo(np.random.default_rng(1).random((n, 2)), seed=0)
        for method in ("greedy", "nested"):
            t0 = time.perf_counter()
            r = progressive_rank(pts, method=method)
            dt = time.perf_counter() - t0
            q = prefix_quality(pts, r, (0.125, 0.25, 0.5))
            lo, mean, mean_avg = prefix_curve(pts, r)
            cells = " | ".join(f"{f3(q[f]['delta_min'])} / {f3(q[f]['delta_avg'])}" for f in (0.125, 0.25, 0.5))
            lines.append(f"| FPO torus, n = {n} | {method} | {cells} | {f3(lo)} / {f3(mean)} / {f3(mean_avg)} | "
                         f"{dt:.2f} s |")
    lay = tiled.Layout.for_points(128)
    regions = tiled.optimise_regions(2, lay, fpo, 0, 60, None, tiled.DEFAULT_LEVELS)
    g = tiled.random_grid(SIZE, SIZE, 2, seed=1)
    for method in ("greedy", "nested"):
        t0 = time.perf_counter()
        ranks = tiled.rank_regions(2, regions, 0, method=method)
        dt = time.perf_counter() - t0
        pt = tiled.assemble(2, regions, ranks)
        cells = []
        for rho in (0.125, 0.25, 0.5):
            m = tiled.measure_tiling(pt, g, rho, psi=False)
            cells.append(f"{f3(m['delta_x'])} / {f3(m['avg_delta_x'])}")
        c = rho_curve(pt, g)
        lines.append(f"| C = 2 FPO tiles, {SIZE}x{SIZE} random tiling, thinned to ρ | {method} | {' | '.join(cells)} | "
                     f"{f3(c['min'])} / {f3(c['mean'])} / {f3(c['mean_avg'])} (ρ = k/32) | {dt:.2f} s (all regions) |")
    return "\n".join(lines + [""])


def throughput(pt):
    lines = ["| query | points | best of 3 | points/s |", "|---|---|---|---|"]
    s = 0.05
    box = (0.0, 0.0, 100.0, 100.0)
    for label, dens in (("100x100, spacing 0.05, full density", None),
                        ("same, density callable 0.5", lambda x, y: np.full_like(x, 0.5)),
                        ("same, 256x256 density image", np.linspace(0, 1, 256 * 256).reshape(256, 256))):
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            a = region.points_in_region(pt, *box, s, seed=1, density=dens)
            best = min(best, time.perf_counter() - t0)
        lines.append(f"| {label} | {len(a):,} | {best:.3f} s | {len(a) / best / 1e6:.1f} M |")
    t0 = time.perf_counter()
    a = region.points_in_region(pt, 3.0, 7.0, 8.0, 9.0, s, seed=1)
    dt = time.perf_counter() - t0
    lines.append(f"| small query 5x2 (latency) | {len(a):,} | {dt * 1e3:.1f} ms | – |")
    return "\n".join(lines)


def main():
    parts = [
        "Corner-tile point sets (docs/pointtiles.md). Reference figures (docs/reference-figures.md, not "
        "measured by this script): FPO on the torus 1024 points δX 0.925 / δ̄X 0.933 / ψ6(PSA) 0.414; "
        "Blender's Distribute Points on Faces (Poisson) δX 0.722 / δ̄X 0.791; random thinning of it "
        "at 0.5 reaches ρ 0.54.",
        "",
    ]
    for name, *_ in tiled.BUNDLED:
        path = tiled.DATA / name
        if path.is_file():
            print("measuring", name, flush=True)
            parts.append(set_section(name, tiled.load(path)))
    print("measuring progressive ranks", flush=True)
    parts.append(ranks_section())
    pt = tiled.load_bundled(2, "fpo")
    import os
    load = os.getloadavg()[0]
    parts += ["### Region query throughput (`points_in_region`, C = 2 FPO set, one thread)", "",
              throughput(pt), "",
              f"1-minute load average when measured: {load:.1f} on {os.cpu_count()} cores (other jobs "
              "share the machine; throughput scales with the free CPU). Points/s counts returned points.", ""]
    body = "\n".join(parts)
    print(body)
    write_section("pointtiles", "Corner-tile point sets", ".venv/bin/python bench/pointtiles.py", body)


if __name__ == "__main__":
    main()
