# SPDX-License-Identifier: GPL-3.0-or-later
"""Local repetition of rendered corner-tile textures per color function (issue #12).

Run: .venv/bin/python bench/tiling_texture.py   (writes the "tiling-texture" section of docs/benchmarks.md)

Does the deterministic color function show less local repetition *in the texture* than the
stochastic one? For each example (scikit-image gravel, grass), C = 2 and 3 with 64 px tiles and C = 4
with 128 px tiles (the builder's defaults for these examples), one tile
set (core.texture.build_tileset, seed 1) is rendered at one pixel per texel (2048 x 2048 px,
core.texture.render_tiles) with the tile layouts of the stochastic function, our deterministic
function and the previous deterministic function (kept in bench/tiling.py for comparison), for
several tiling seeds, and measured with core.texture.measures: the local autocorrelation peak (mean
over 512 px windows of the strongest autocorrelation at a shift beyond 32 px: local repetition), the
global autocorrelation peak, and the share of 32 px patches with a near duplicate elsewhere.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from bench._report import write_section  # noqa: E402
from bench.tiling import old_deterministic  # noqa: E402
from core.tiling import lattice
from core.texture import measures  # noqa: E402
from core.texture.build import build_tileset  # noqa: E402
from core.texture.preview import render_tiles  # noqa: E402
from core.tiling.tiles import tiles_from_corners  # noqa: E402

EXAMPLES = ("gravel", "grass")
CONFIGS = ((2, 64), (3, 64), (4, 128))  # (C, tile size in px)
SIZE = 2048  # px of the square render
SEEDS = (0, 1, 2)
ORIGIN = (100, -40)


def layouts(c: int, seed: int, cells: int) -> dict:
    """Tile grids (row 0 = south, as core.texture.preview.tile_grid_for gives them)."""
    i0, j0 = ORIGIN
    j, i = np.mgrid[j0 : j0 + cells + 1, i0 : i0 + cells + 1]
    return {
        "stochastic": lattice.tile_grid(i0, j0, cells, cells, c, "stochastic", seed),
        "deterministic (ours)": lattice.tile_grid(i0, j0, cells, cells, c, "deterministic", seed),
        "deterministic, old (rejected)": tiles_from_corners(old_deterministic(i, j, c, seed), c),
    }


def main() -> None:
    rows = []
    for ex in EXAMPLES:
        for c, tile in CONFIGS:
            t0 = time.perf_counter()
            ts = build_tileset([f"skimage:{ex}"], colors=c, tile_size=tile, seed=1)
            build = time.perf_counter() - t0
            res: dict = {}
            for seed in SEEDS:
                for name, tiles in layouts(c, seed, SIZE // tile).items():
                    img = render_tiles(ts, tiles, tile)
                    g = measures.luminance(img)
                    r = res.setdefault(name, {"local": [], "global": [], "nd": []})
                    r["local"].append(measures.local_autocorr_peak(g, 512, 32))
                    r["global"].append(measures.autocorr_peak(g, 32)[0])
                    r["nd"].append(measures.near_duplicate_share(g))
            for name, r in res.items():
                rows.append(f"| {ex} | {c} | {tile} | {name} "
                            f"| {np.mean(r['local']):.3f} ({min(r['local']):.3f}-{max(r['local']):.3f}) "
                            f"| {np.mean(r['global']):.3f} "
                            f"| {np.mean(r['nd']):.3f} ({min(r['nd']):.3f}-{max(r['nd']):.3f}) |")
                print(rows[-1], f"(build {build:.0f} s)", flush=True)
    body = (
        f"Examples scikit-image {', '.join(EXAMPLES)}; (C, tile px) = {', '.join(map(str, CONFIGS))}, no gutter, "
        f"tile-set seed 1 (`core.texture.build_tileset` defaults otherwise); renders of {SIZE} px square at one "
        f"pixel per texel (nearest) from lattice point {ORIGIN}; means "
        f"(and ranges) over tiling seeds {SEEDS}. Local AC peak: mean over 512 px windows of the strongest "
        "normalised autocorrelation at a shift beyond 32 px (`measures.local_autocorr_peak`); global AC "
        "peak: the same over the whole image (`measures.autocorr_peak`); near duplicates: share of 32 px "
        "patches with a near copy elsewhere (`measures.near_duplicate_share`, d < 0.1). Lower is less "
        "repetition.\n\n"
        "| example | C | tile px | tiling | local AC peak | global AC peak | near-duplicate patches |\n"
        "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )
    print(write_section("tiling-texture", "Corner tilings on rendered textures: local repetition per color function",
                        "python bench/tiling_texture.py", body))


if __name__ == "__main__":
    main()
