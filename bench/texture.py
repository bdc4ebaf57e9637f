"""Texture tile sets: build time, seamlessness, repetition. Writes the "texture" section of
docs/benchmarks.md and the preview images in docs/previews/.

Run from the repository root: ``.venv/bin/python bench/texture.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import skimage.data  # noqa: E402

from bench._report import write_section  # noqa: E402
from core.texture import build_tileset, load_example, render  # noqa: E402
from core.texture.imageio import from_float, write_png  # noqa: E402

PREVIEWS = ROOT / "docs" / "previews"


def gray(img):
    return img.mean(axis=2) if img.ndim == 3 else img


def border_ratio(img: np.ndarray, k: int, offset: int = 0) -> tuple[float, float]:
    """MSE of neighbouring-pixel differences across cell borders / elsewhere (x and y pooled).

    ``offset`` shifts the lines measured (offset = k/2: the tile middles, a control)."""
    g = gray(img)
    dx = (g[:, 1:] - g[:, :-1]) ** 2          # pair (x, x+1)
    dy = (g[1:, :] - g[:-1, :]) ** 2
    bx = ((np.arange(1, g.shape[1]) - offset) % k) == 0  # pair straddles a border when x+1 = n*k
    by = ((np.arange(1, g.shape[0]) - offset) % k) == 0
    across = np.concatenate([dx[:, bx].ravel(), dy[by, :].ravel()])
    inside = np.concatenate([dx[:, ~bx].ravel(), dy[~by, :].ravel()])
    return float(across.mean() / inside.mean()), float(inside.mean())


def autocorr_peak(img: np.ndarray, exclude: int) -> tuple[float, tuple[int, int]]:
    """Strongest normalised (circular) autocorrelation outside the central (2*exclude+1)^2 window,
    among shifts of at most a quarter of the image size."""
    g = gray(img).astype(np.float64)
    g = g - g.mean()
    f = np.fft.rfft2(g)
    ac = np.fft.irfft2(f * np.conj(f), s=g.shape) / (g ** 2).sum()
    ac = np.fft.fftshift(ac)
    cy, cx = np.array(ac.shape) // 2
    # only shifts up to half the image are meaningful for a non-periodic image (circular wrap)
    ac[cy - exclude : cy + exclude + 1, cx - exclude : cx + exclude + 1] = -np.inf
    qy, qx = ac.shape[0] // 4, ac.shape[1] // 4
    ac[: cy - qy] = -np.inf
    ac[cy + qy + 1 :] = -np.inf
    ac[:, : cx - qx] = -np.inf
    ac[:, cx + qx + 1 :] = -np.inf
    yy, xx = np.mgrid[0 : ac.shape[0], 0 : ac.shape[1]]
    tie = 1e-9 * (np.abs(yy - cy) + np.abs(xx - cx))       # among equal peaks report the nearest shift
    idx = np.unravel_index(int(np.argmax(ac - tie)), ac.shape)
    return float(ac[idx]), (int(idx[1] - cx), int(idx[0] - cy))


def local_peak(img: np.ndarray, window: int, exclude: int) -> float:
    """Mean over non-overlapping windows of the strongest off-centre autocorrelation peak inside each
    window: local repetition (e.g. from clusters of one corner color), which a global measure averages out."""
    g = gray(img)
    peaks = [autocorr_peak(g[y : y + window, x : x + window], exclude)[0]
             for y in range(0, g.shape[0] - window + 1, window) for x in range(0, g.shape[1] - window + 1, window)]
    return float(np.mean(peaks))


def clusters(colors_grid: np.ndarray) -> tuple[float, int, float]:
    """Corner-color clusters: mean and largest 4-connected same-color cluster, same-color pair share."""
    from scipy import ndimage

    sizes = []
    for c in np.unique(colors_grid):
        lab, n = ndimage.label(colors_grid == c)
        sizes.extend(np.bincount(lab.ravel())[1:].tolist())
    same = np.concatenate([(colors_grid[:, 1:] == colors_grid[:, :-1]).ravel(),
                           (colors_grid[1:] == colors_grid[:-1]).ravel()])
    return float(np.mean(sizes)), int(np.max(sizes)), float(same.mean())


def own_share(ts) -> float:
    """Mean share of a tile's pixels that come from its own centre patch (the rest is shared
    corner/edge content)."""
    cs, L = ts.seams["centre_src"], ts.meta["method"]["centre_patch_size"]
    shares = []
    for t, m in enumerate(ts.tile_maps):
        e, y, x = cs[t]
        own = (m[..., 0] == e) & (m[..., 1] >= y) & (m[..., 1] < y + L) & (m[..., 2] >= x) & (m[..., 2] < x + L)
        shares.append(own.mean())
    return float(np.mean(shares))


def corner_colors_of(tiles: np.ndarray, c: int) -> np.ndarray:
    """(H+1, W+1) lattice colors (row 0 = south) decoded from an (H, W) tile grid."""
    from core.tiles import tile_corners

    nw, sw, se, ne = tile_corners(np.asarray(tiles), c)
    h, w = tiles.shape
    out = np.empty((h + 1, w + 1), np.int64)
    out[:h, :w] = sw
    out[h, :w] = nw[-1]
    out[:h, w] = se[:, -1]
    out[h, w] = ne[-1, -1]
    return out


def main() -> None:
    from core import lattice

    lines = []
    examples = {n: getattr(skimage.data, n)() for n in ("gravel", "grass", "brick")}

    # ---------------------------------------------------------------- build times
    lines.append("### Build time\n")
    lines.append("Single example from `skimage.data` (512x512, 8-bit gray), gutter 4 px, seed 1; "
                 "wall time of `build_tileset` (no file writing), best of 2; own centre patch share = "
                 "mean share of a tile's pixels taken from its own centre patch (the rest is corner and "
                 "edge content shared with other tiles).\n")
    lines.append("| example | C | tiles | tile px | atlas px | build s | own centre patch share |")
    lines.append("|---|---|---|---|---|---|---|")
    for name, c, t in (("gravel", 2, 128), ("gravel", 3, 128), ("gravel", 4, 64), ("gravel", 4, 128),
                       ("gravel", 2, 256), ("grass", 2, 128)):
        best = np.inf
        for _ in range(2):
            t0 = time.perf_counter()
            ts = build_tileset([load_example(examples[name], name=name)], c, t, gutter=4, seed=1)
            best = min(best, time.perf_counter() - t0)
        a = ts.meta["atlas_size"]
        lines.append(f"| {name} | {c} | {c ** 4} | {t} | {a[0]}x{a[1]} | {best:.2f} | {own_share(ts):.2f} |")
        print(lines[-1], flush=True)

    # ---------------------------------------------------------------- seamlessness
    lines.append("\n### Seamlessness\n")
    lines.append("20x20 cells rendered at one texel per pixel (nearest); ratio = mean squared "
                 "difference of neighbouring pixels across tile borders / the same inside tiles "
                 "(x and y pooled). ~1.0 means borders are statistically invisible. The control column measures the "
                 "same ratio across the tile middles (x = 32 mod 64), i.e. ordinary texture, to show "
                 "how much the ratio varies by itself. `random crops` is the same measure for a grid of independent random crops of the example "
                 "(what a seam looks like).\n")
    lines.append("| example | C | tiling | ratio across borders | control: ratio across tile middles |")
    lines.append("|---|---|---|---|---|")
    sets = {}
    for name in ("gravel", "grass", "brick"):
        for c in (2, 3):
            ts = build_tileset([load_example(examples[name], name=name)], c, 64, seed=1)
            sets[(name, c)] = ts
            for mode in ("stochastic", "deterministic"):
                img = render(ts, cells=(20, 20), px_per_cell=64, mode=mode, seed=5)
                r, _ = border_ratio(img, 64)
                r2, _ = border_ratio(img, 64, 32)
                lines.append(f"| {name} | {c} | {mode} | {r:.3f} | {r2:.3f} |")
                print(lines[-1], flush=True)
        rng = np.random.default_rng(0)
        ex = examples[name].astype(np.float64) / 255
        crops = np.zeros((20 * 64, 20 * 64))
        for y in range(20):
            for x in range(20):
                oy, ox = rng.integers(0, ex.shape[0] - 64, 2)
                crops[y * 64 : (y + 1) * 64, x * 64 : (x + 1) * 64] = ex[oy : oy + 64, ox : ox + 64]
        lines.append(f"| {name} | - | random crops | {border_ratio(crops, 64)[0]:.3f} | "
                     f"{border_ratio(crops, 64, 32)[0]:.3f} |")
        print(lines[-1], flush=True)

    # ---------------------------------------------------------------- repetition
    lines.append("\n### Repetition\n")
    lines.append("Height of the strongest off-centre peak of the normalised (circular) autocorrelation "
                 "of a 32x32-cell image (64 px tiles, nearest, 2048x2048 px; shifts within 32 px of "
                 "the centre and beyond 512 px excluded) and its shift; `example` = the 512 px example "
                 "itself (its own structure, e.g. the brick rows). Local AC peak: the same measure in "
                 "each 512x512 px (8x8-cell) window, averaged over the 16 windows (local repetition, "
                 "e.g. inside a cluster of one color). Corner-color clusters of the 33x33 lattice "
                 "points: mean / largest 4-connected cluster of one color, share of same-color "
                 "neighbour pairs. Periodic = tile 0 repeated (a seamless periodic texture from the "
                 "same set). Lower peaks = less repetition. Means over seeds 1..4 (AC peak: mean and "
                 "max).\n")
    lines.append("| example | C | tiling | AC peak mean | AC peak max | shift of max | local AC peak (8x8-cell windows) | cluster mean | cluster max | same-color pairs |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    for name in ("gravel", "grass", "brick"):
        p, s = autocorr_peak(examples[name].astype(np.float64), 32)
        lines.append(f"| {name} | - | example | {p:.3f} | {p:.3f} | {s} | - | - | - | - |")
    for (name, c), ts in sets.items():
        for mode in ("periodic", "stochastic", "deterministic"):
            peaks, shifts, cl, loc = [], [], [], []
            for seed in (1, 2, 3, 4):
                img = render(ts, cells=(32, 32), px_per_cell=64, mode=mode, seed=seed)
                p, s = autocorr_peak(img, 32)
                peaks.append(p)
                shifts.append(s)
                loc.append(local_peak(img, 512, 32))
                if mode == "periodic":
                    cl.append(clusters(np.zeros((33, 33), int)))
                else:
                    cl.append(clusters(corner_colors_of(lattice.tile_grid(0, 0, 32, 32, c, mode, seed), c)))
                if mode == "periodic":
                    break
            cm = np.mean([x[0] for x in cl]); cx = max(x[1] for x in cl); sp = np.mean([x[2] for x in cl])
            k = int(np.argmax(peaks))
            lines.append(f"| {name} | {c} | {mode} | {np.mean(peaks):.3f} | {max(peaks):.3f} | "
                         f"{shifts[k]} | {np.mean(loc):.3f} | {cm:.2f} | {cx} | {sp:.3f} |")
            print(lines[-1], flush=True)

    # ---------------------------------------------------------------- previews
    PREVIEWS.mkdir(parents=True, exist_ok=True)
    gravel = build_tileset([load_example(examples["gravel"], name="gravel")], 2, 128, gutter=4, seed=1)
    written = []
    for mode in ("periodic", "stochastic", "deterministic"):
        img = render(gravel, cells=(10, 10), px_per_cell=64, mode=mode, seed=1, filter="bilinear")
        path = PREVIEWS / f"texture_gravel_c2_{mode}.png"
        write_png(path, from_float(img, 8))
        written.append(path.relative_to(ROOT).as_posix())
    write_png(PREVIEWS / "texture_gravel_c2_atlas.png", gravel.images["color"])
    written.append("docs/previews/texture_gravel_c2_atlas.png")
    lines.append("\n### Previews\n")
    lines.append("Gravel, C = 2, 128 px tiles, 10x10 cells at 64 px per cell, bilinear, seed 1: "
                 + ", ".join(f"`{w}`" for w in written) + " (the atlas has 4 px gutters, so every "
                 "cell border shows 8 px of duplicated neighbouring content; renders never show it "
                 "except through filtering).\n")
    # semi-stochastic: gravel (colors 0, 2) turning into grass (colors 1, 3) from west to east
    t0 = time.perf_counter()
    mixed = build_tileset([load_example(examples["gravel"], name="gravel"),
                           load_example(examples["grass"], name="grass")], 4, 64, seed=1, assign="by-color")
    secs = time.perf_counter() - t0

    def prob(i, j):
        g = np.clip((np.asarray(i, float) - 6) / 12, 0, 1)
        return np.stack([1 - g, g, 1 - g, g])

    img = render(mixed, cells=(24, 10), px_per_cell=48, mode="semi", seed=2, filter="bilinear", probability=prob)
    write_png(PREVIEWS / "texture_semi_gravel_grass_c4.png", from_float(img, 8))
    lines.append("Semi-stochastic (`assign=\"by-color\"`, C = 4, colors 0 and 2 = gravel, 1 and 3 = grass, "
                 "64 px tiles, built in "
                 f"{secs:.1f} s; probability of the grass colors rising from 0 at i = 6 to 1 at i = 18), "
                 "24x10 cells at 48 px: `docs/previews/texture_semi_gravel_grass_c4.png`.\n")
    grass = build_tileset([load_example(examples["grass"], name="grass")], 2, 128, gutter=4, seed=1)
    img = render(grass, cells=(10, 10), px_per_cell=64, mode="deterministic", seed=1, filter="bilinear")
    write_png(PREVIEWS / "texture_grass_c2_deterministic.png", from_float(img, 8))
    lines.append("Grass, C = 2, deterministic, same settings: `docs/previews/texture_grass_c2_deterministic.png`.\n")

    write_section("texture", "Texture tile sets", ".venv/bin/python bench/texture.py", "\n".join(lines))
    print("wrote docs/benchmarks.md section texture")


if __name__ == "__main__":
    main()
