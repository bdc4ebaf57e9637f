# SPDX-License-Identifier: GPL-3.0-or-later
"""Texture tile sets against what artists use instead (issue 12): lattice visibility, seams and cuts,
repetition, far view and fidelity, per example and method, on 2048 x 2048 px renders at one pixel per
texel. Writes the "texture" section of docs/benchmarks.md and the pictures in docs/previews/.

Methods (all from the same 512 px example, all 2048 x 2048 px):

* ``repeat``   the plain example repeated 4 x 4 (lattice = the example, 512 px; seams at its borders)
* ``periodic`` the tile set's periodic mode (tile 0 repeated: a seamless periodic texture)
* ``rot``      random offset + 90-degree rotation per T px cell with a 16 px linear cross-fade
* ``hex``      hex-tiling with histogram-preserving blending after Heitz & Neyret 2018 (our own
               reference implementation below; not in the product)
* ``ct-sC`` / ``ct-dC``  corner tiles, ``core.texture.build_tileset`` + ``render``, stochastic /
               deterministic, C colors, T px tiles, nearest, px_per_cell = T

Measures: ``core.texture.measures`` (definitions in docs/texture.md, "Measures").

Run from the repository root::

    .venv/bin/python bench/texture.py                 # full run (T = 128, C = 2 and 4, 2 seeds), writes docs
    .venv/bin/python bench/texture.py --tile-size 64 128   # both tile sizes (twice as long)
    .venv/bin/python bench/texture.py --quick         # gravel + brick, 1 seed, prints only
    .venv/bin/python bench/texture.py --quick --colors 2 3 --tile-size 128   # a new build, quickly
    .venv/bin/python bench/texture.py --core /tmp/snap   # the core package in /tmp/snap (a snapshot)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import skimage.data  # noqa: E402
from scipy import ndimage  # noqa: E402
from scipy.special import ndtr, ndtri  # noqa: E402

from bench._report import write_section  # noqa: E402


def _core_override(argv) -> str | None:
    """``--core DIR``: benchmark the ``core`` package in DIR (e.g. a committed snapshot made with
    ``git archive HEAD core | tar -x -C DIR`` while the working tree is being edited) instead of the
    working tree's; docs are still written into this repository."""
    for i, a in enumerate(argv):
        if a == "--core" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--core="):
            return a.split("=", 1)[1]
    return None


CORE_DIR = _core_override(sys.argv[1:]) if __name__ == "__main__" else None
if CORE_DIR:
    sys.path.insert(0, str(Path(CORE_DIR).resolve()))
from core.texture import build_tileset, load_example, render  # noqa: E402
from core.texture import measures as M  # noqa: E402
from core.tiling.measures import cluster_stats  # noqa: E402
from core.texture.imageio import from_float, write_png  # noqa: E402

PREVIEWS = ROOT / "docs" / "previews"
OUT = 2048            # output size, px
FADE = 16             # cross-fade width of the rot method, px
SIGMA = 16.0          # low-pass sigma of the far-view figures, px
FAR = 8               # downsampling factor of the far-view pictures


# ------------------------------------------------------------------------------------------ examples


def planks(seed: int = 3, size: int = 512) -> np.ndarray:
    """A synthetic structured example: wooden planks, 64 px courses with staggered joints, per-plank
    colour and grain direction variation, anisotropic grain noise, dark gaps. (size, size, 3) uint8."""
    rng = np.random.default_rng(seed)
    h = 64
    img = np.zeros((size, size, 3))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    grain = ndimage.gaussian_filter(rng.standard_normal((size, size)), (1.2, 14.0), mode="wrap")
    grain /= grain.std()
    fine = ndimage.gaussian_filter(rng.standard_normal((size, size)), (0.7, 3.0), mode="wrap")
    fine /= fine.std()
    base = np.array([0.55, 0.38, 0.22])
    for r in range(size // h):
        y0 = r * h
        x = -int(rng.integers(0, 200))
        while x < size:
            length = int(rng.integers(140, 300))
            xa, xb = max(x, 0), min(x + length, size)
            tint = base * (1 + 0.18 * rng.standard_normal()) + 0.03 * rng.standard_normal(3)
            ph = rng.uniform(0, 2 * np.pi)
            rings = 0.5 + 0.5 * np.sin((yy[y0 : y0 + h, xa:xb] - y0) * rng.uniform(0.15, 0.4)
                                       + 0.004 * xx[y0 : y0 + h, xa:xb] * rng.uniform(-3, 3) + ph
                                       + 1.5 * grain[y0 : y0 + h, xa:xb])
            v = 1 + 0.10 * grain[y0 : y0 + h, xa:xb] + 0.05 * fine[y0 : y0 + h, xa:xb] + 0.12 * (rings - 0.5)
            img[y0 : y0 + h, xa:xb] = tint[None, None, :] * v[..., None]
            img[y0 : y0 + h, max(xb - 2, 0) : xb] *= 0.35            # end joint
            x += length
        img[y0 : y0 + 2] *= 0.3                                     # gap between courses
    return np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)


def examples(names) -> dict[str, np.ndarray]:
    out = {}
    for n in names:
        if n in ("gravel", "grass", "brick", "moon"):      # moon: the whole 512 px lunar surface
            out[n] = getattr(skimage.data, n)()
        elif n == "hubble":                                  # a 512 px colour crop
            out[n] = skimage.data.hubble_deep_field()[180:692, 244:756]
        elif n == "planks":
            out[n] = planks()
        else:
            raise SystemExit(f"unknown example {n!r}")
    return out


def as_float(ex: np.ndarray) -> np.ndarray:
    f = ex.astype(np.float64) / 255.0
    return f[..., None] if f.ndim == 2 else f


# ------------------------------------------------------------------------------------- competitors


def _identity_map(h, w):
    yy, xx = np.mgrid[0:h, 0:w]
    return np.stack([np.zeros_like(yy), yy, xx], -1)


def repeat_example(ex: np.ndarray):
    """The plain example repeated: (image, source map)."""
    f = as_float(ex)
    n = -(-OUT // f.shape[0])
    img = np.tile(f, (n, n, 1))[:OUT, :OUT]
    sm = np.tile(_identity_map(*f.shape[:2]), (n, n, 1))[:OUT, :OUT]
    return img, sm


def rot_tiling(ex: np.ndarray, cell: int, seed: int, fade: int = FADE):
    """Random offset + random 90-degree rotation per cell, neighbouring cells cross-faded linearly over
    ``fade`` px centred on the cell border (weights a partition of unity). Returns (image, source map
    of the dominant = own cell)."""
    f = as_float(ex)
    rng = np.random.default_rng([seed, 7001])
    pad = fade // 2
    L = cell + fade
    n = OUT // cell
    u = np.arange(L) - pad + 0.5
    w1 = np.clip((u + pad) / fade, 0, 1) * np.clip((cell + pad - u) / fade, 0, 1)
    w2 = (w1[:, None] * w1[None, :])[..., None]
    acc = np.zeros((OUT + fade, OUT + fade, f.shape[2]))
    wsum = np.zeros((OUT + fade, OUT + fade, 1))
    sm = np.zeros((OUT, OUT, 3), np.int64)
    ident = _identity_map(L, L)
    for cy in range(n):
        for cx in range(n):
            oy, ox = rng.integers(0, f.shape[0] - L + 1), rng.integers(0, f.shape[1] - L + 1)
            r = int(rng.integers(0, 4))
            patch = np.rot90(f[oy : oy + L, ox : ox + L], r)
            src = np.rot90(ident, r) + np.array([0, oy, ox])
            ys, xs = cy * cell, cx * cell
            acc[ys : ys + L, xs : xs + L] += w2 * patch
            wsum[ys : ys + L, xs : xs + L] += w2
            sm[ys : ys + cell, xs : xs + cell] = src[pad : pad + cell, pad : pad + cell]
    img = acc[pad : pad + OUT, pad : pad + OUT] / wsum[pad : pad + OUT, pad : pad + OUT]
    return img, sm


class HexTiler:
    """Hex-tiling with histogram-preserving blending (Heitz & Neyret 2018), our own implementation.

    The example's colours are decorrelated (PCA), each decorrelated channel is Gaussianised by a
    histogram transform (rank -> standard normal quantile). The output plane is covered by a triangle
    grid (vertex spacing s, so each vertex owns a hexagon); every vertex gets a random offset into the
    example, every pixel blends the three vertices of its triangle with barycentric weights w_i (raised
    to ``gamma`` and renormalised; gamma = 1 is the paper's plain version) as
    mean + sum w_i (G_i - mean) / sqrt(sum w_i^2), which keeps the Gaussian's variance; the inverse
    histogram transform and the inverse PCA give the colours back. Offsets keep every sample inside the
    example (no wrapping of a non-periodic example). Nearest sampling, one pixel per texel."""

    def __init__(self, ex: np.ndarray, gamma: float = 1.0):
        f = as_float(ex)
        self.h, self.w, self.k = f.shape
        x = f.reshape(-1, self.k)
        self.mu = x.mean(axis=0)
        if self.k >= 3:
            cov = np.cov((x - self.mu).T)
            _, self.vec = np.linalg.eigh(cov)
        else:
            self.vec = np.eye(self.k)
        y = (x - self.mu) @ self.vec
        n = y.shape[0]
        self.sorted = np.sort(y, axis=0)
        g = np.empty_like(y)
        z = ndtri((np.arange(n) + 0.5) / n)
        for c in range(self.k):
            g[np.argsort(y[:, c], kind="stable"), c] = z
        self.gauss = g.reshape(self.h, self.w, self.k)
        self.gamma = gamma

    def inverse(self, g: np.ndarray) -> np.ndarray:
        n = self.sorted.shape[0]
        pos = np.clip(ndtr(g) * n - 0.5, 0, n - 1)
        i0 = np.floor(pos).astype(np.int64)
        i1 = np.minimum(i0 + 1, n - 1)
        a = pos - i0
        y = np.empty_like(g)
        for c in range(self.k):
            y[..., c] = (1 - a[..., c]) * self.sorted[i0[..., c], c] + a[..., c] * self.sorted[i1[..., c], c]
        return y @ self.vec.T + self.mu

    def render(self, spacing: float, seed: int, rows: int = 256):
        s = float(spacing)
        hy = s * np.sqrt(3) / 2
        rng = np.random.default_rng([seed, 7002])
        margin = int(np.ceil(s)) + 1
        if self.h - 2 * margin < 1 or self.w - 2 * margin < 1:
            raise ValueError("the hex spacing is too large for the example")
        nb = int(OUT / hy) + 3
        na = int(OUT / s + nb / 2) + 4
        a_off = nb // 2 + 2
        cy = rng.integers(margin, self.h - margin, (nb, na))
        cx = rng.integers(margin, self.w - margin, (nb, na))
        img = np.empty((OUT, OUT, self.k))
        sm = np.empty((OUT, OUT, 3), np.int64)
        xs = np.arange(OUT) + 0.5
        for y0 in range(0, OUT, rows):
            yv = (np.arange(y0, min(y0 + rows, OUT)) + 0.5)[:, None]
            b = yv / hy + 0 * xs[None, :]
            a = xs[None, :] / s - b / 2
            ia, ib = np.floor(a).astype(np.int64), np.floor(b).astype(np.int64)
            fa, fb = a - ia, b - ib
            low = fa + fb < 1
            verts = [(np.where(low, ia, ia + 1), np.where(low, ib, ib + 1), np.where(low, 1 - fa - fb, fa + fb - 1)),
                     (ia + 1, ib, np.where(low, fa, 1 - fb)),
                     (ia, ib + 1, np.where(low, fb, 1 - fa))]
            acc = 0.0
            ws = []
            samples = []
            for va, vb, wt in verts:
                px = va * s + vb * s / 2                       # vertex position
                py = vb * hy
                sy = np.rint(yv - py + cy[vb, va + a_off]).astype(np.int64)
                sx = np.rint(xs[None, :] - px + cx[vb, va + a_off]).astype(np.int64)
                samples.append((sy, sx))
                ws.append(np.maximum(wt, 0) ** self.gamma)
            wsum = ws[0] + ws[1] + ws[2]
            ws = [w / wsum for w in ws]
            norm = np.sqrt(ws[0] ** 2 + ws[1] ** 2 + ws[2] ** 2)
            for (sy, sx), wt in zip(samples, ws):
                acc = acc + wt[..., None] * self.gauss[sy, sx]
            img[y0 : y0 + rows] = self.inverse(acc / norm[..., None])
            dom = np.argmax(np.stack(ws), axis=0)
            for i, (sy, sx) in enumerate(samples):
                m = dom == i
                sm[y0 : y0 + rows, :, 0][m] = 0
                sm[y0 : y0 + rows, :, 1][m] = sy[m]
                sm[y0 : y0 + rows, :, 2][m] = sx[m]
        return np.clip(img, 0, 1), sm


# ----------------------------------------------------------------------------------------- measures


COLS = ("share", "peak", "peak4", "cut", "border", "nd", "ac", "lac", "lpvar", "hist", "spec")
HEAD = {"share": "lattice share", "peak": "lattice peak", "peak4": "peak orders <= 4", "cut": "cut ratio",
        "border": "border ratio", "nd": "near-dup 32 px", "ac": "AC peak", "lac": "local AC peak",
        "lpvar": "low-pass var ratio", "hist": "hist W1 / sd", "spec": "spectrum dB"}


def measure(img, sm, ex_f, lattice: int, tile: int) -> dict:
    img, ex_f = M.luminance(img), M.luminance(ex_f)      # once; every measure works on luminance
    r = {"share": M.lattice_share(img, lattice)}
    try:
        r["peak"] = M.lattice_peak(img, lattice)
        r["peak4"] = M.lattice_peak_orders(img, lattice, 4)
    except ValueError:                         # too few cells (the 512 px repeat)
        r["peak"] = r["peak4"] = float("nan")
    r["cut"] = M.cut_ratio(img, sm) if sm is not None else float("nan")
    r["border"] = M.border_ratio(img, tile)
    r["nd"] = M.near_duplicate_share(img)
    r["ac"] = M.autocorr_peak(img, 32)[0]
    r["lac"] = M.local_autocorr_peak(img, 512, 32)
    r["lpvar"] = M.lowpass_variance_ratio(img, ex_f, SIGMA)
    r["hist"] = M.histogram_distance(img, ex_f)
    r["spec"] = M.spectrum_distance(img, ex_f)
    return r


def fmt(v: float) -> str:
    if v is None or not np.isfinite(v):
        return "-"
    a = abs(v)
    if a >= 1000:
        return f"{v:.2e}"
    if a >= 100:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    return f"{v:.3f}" if a < 1 else f"{v:.2f}"


# ------------------------------------------------------------------------------ corner-color stats


def own_share(ts) -> float:
    """Mean share of a tile's pixels from its own centre patch (NaN if the build records none)."""
    try:
        cs, L = ts.seams["centre_src"], ts.meta["method"]["centre_patch_size"]
    except (AttributeError, KeyError, TypeError):
        return float("nan")
    shares = []
    for t, m in enumerate(ts.tile_maps):
        e, y, x = cs[t]
        own = (m[..., 0] == e) & (m[..., 1] >= y) & (m[..., 1] < y + L) & (m[..., 2] >= x) & (m[..., 2] < x + L)
        shares.append(own.mean())
    return float(np.mean(shares))


# ----------------------------------------------------------------------------------------- previews


def _rgb(img):
    return np.repeat(img, 3, axis=2) if img.shape[2] == 1 else img[..., :3]


def preview_sheet(name, tile, panels: dict, ex_f, path: Path) -> None:
    """Rows: near (1:1, 256 px crop at the top left), far (whole 2048 px, box-downsampled 8x), low-pass
    (luminance, Gaussian sigma = SIGMA, then 8x down, contrast stretched to +-4 sd of the example's own
    low-pass); one column per method, 4 px white gutters. Gray examples stay gray."""
    gray = ex_f.shape[2] == 1
    lp_ex = M.lowpass(ex_f, SIGMA)
    lo, hi = lp_ex.mean() - 4 * lp_ex.std(), lp_ex.mean() + 4 * lp_ex.std()
    size, gap = OUT // FAR, 4
    cols = []
    for img in panels.values():
        near = img[:size, :size]
        far = M.far_view(img, FAR)
        lp = M.far_view(M.lowpass(img, SIGMA), FAR)
        lp = np.clip((lp - lo) / (hi - lo), 0, 1)[..., None]
        rows = [near, far, lp if gray else np.repeat(lp, 3, axis=2)]
        if not gray:
            rows = [_rgb(r) for r in rows]
        cols.append(rows)
    k = 1 if gray else 3
    sheet = np.ones((3 * size + 2 * gap, len(cols) * size + (len(cols) - 1) * gap, k))
    for ci, rows in enumerate(cols):
        for ri, r in enumerate(rows):
            sheet[ri * (size + gap) : ri * (size + gap) + size, ci * (size + gap) : ci * (size + gap) + size] = r
    write_png(path, from_float(sheet[..., 0] if gray else sheet, 8))


# --------------------------------------------------------------------------------------------- main


def run(args) -> str:
    from core.tiling import lattice

    exs = examples(args.examples)
    seeds = list(range(1, args.seeds + 1))
    results = {}          # (example, T, method) -> list of dicts over seeds
    builds = []           # (example, C, T, seconds, own share, atlas)
    color_stats = {}      # (C, mode) -> list of cluster tuples
    sheets = []
    t_all = time.perf_counter()
    args.provenance = provenance()       # at the start: a snapshot is taken before the run
    for name, ex in exs.items():
        ex_f = as_float(ex)
        for T in args.tile_size:
            n = OUT // T
            sets = {}
            for C in args.colors:
                t0 = time.perf_counter()
                sets[C] = build_tileset([load_example(ex, name=name)], C, T, gutter=0, seed=1)
                sec = time.perf_counter() - t0
                builds.append((name, C, T, sec, own_share(sets[C]), sets[C].meta["atlas_size"]))
                print(f"build {name} C={C} T={T}: {sec:.1f} s", flush=True)
            hexer = HexTiler(ex)
            panels = {}

            def add(method, img, sm, lattice_px, seed):
                t0 = time.perf_counter()
                r = measure(img, sm, ex_f, lattice_px, T)
                results.setdefault((name, T, method), []).append(r)
                print(f"{name} T={T} {method} seed {seed}: " + " ".join(f"{k}={fmt(v)}" for k, v in r.items())
                      + f"  ({time.perf_counter() - t0:.1f} s)", flush=True)
                if seed == seeds[0] and T == args.tile_size[0] and method != "repeat":
                    panels[method] = img

            if T == args.tile_size[0]:
                img, sm = repeat_example(ex)
                add("repeat", img, sm, ex.shape[0], 1)
                rep = results[(name, T, "repeat")]
            else:                                       # the same image whatever T (border ratio at the first T)
                results[(name, T, "repeat")] = rep
            ts0 = sets[args.colors[0]]
            img = render(ts0, cells=(n, n), px_per_cell=T, mode="periodic", seed=0)
            add("periodic", img, M.render_source_map(ts0, (n, n), (0, 0), "periodic", 0), T, 1)
            for seed in seeds:
                img, sm = rot_tiling(ex, T, seed)
                add("rot", img, sm, T, seed)
                img, sm = hexer.render(T * np.sqrt(2 / np.sqrt(3)), seed)
                add("hex", img, sm, T, seed)
                for C, ts in sets.items():
                    for mode, tag in (("stochastic", "s"), ("deterministic", "d")):
                        img = render(ts, cells=(n, n), px_per_cell=T, mode=mode, seed=seed)
                        sm = M.render_source_map(ts, (n, n), (0, 0), mode, seed)
                        add(f"ct-{tag}{C}", img, sm, T, seed)
                        if name == args.examples[0] and T == args.tile_size[0]:
                            st = cluster_stats(lattice.corner_grid(0, 0, n, n, C, mode, seed), C)
                            color_stats.setdefault((C, mode), []).append(
                                (st["cluster_mean"], st["cluster_max"], st["equal_neighbour_fraction"]))
            if panels and args.previews:
                PREVIEWS.mkdir(parents=True, exist_ok=True)
                path = PREVIEWS / f"texture_compare_{name}_t{T}.png"
                preview_sheet(name, T, panels, ex_f, path)
                sheets.append((path, list(panels)))
                print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} KiB)", flush=True)
    total = time.perf_counter() - t_all
    return report(args, exs, seeds, results, builds, color_stats, sheets, total)


def report(args, exs, seeds, results, builds, color_stats, sheets, total) -> str:
    L = []
    L.append(f"Measured: {args.provenance}.\n")
    L.append(f"Examples: {', '.join(exs)} (512 px; skimage's gravel, grass, brick, moon = the lunar surface, "
             "hubble = a 512 px colour crop of hubble_deep_field, planks = a synthetic planks floor made in the "
             "bench). Every method renders 2048 x 2048 px at one pixel per texel (nearest). Corner tiles: "
             f"`build_tileset(colors=C, tile_size=T, gutter=0, seed=1)`, C in {args.colors}, T in "
             f"{args.tile_size} px; render seeds {seeds} (competitors: the same seeds); figures are means over "
             "the seeds (`repeat` and `periodic` do not depend on the seed). Lattice figures at the tile "
             "lattice T (peak orders <= 4: the lattice peak averaged over the 80 harmonics up to 4 cycles "
             "per tile; `repeat`: at its own 512 px period; its peak needs 6 cells, so `-`). `rot`: random "
             f"offset + 90-degree rotation per T px cell, {FADE} px linear cross-fade; `hex`: Heitz & Neyret "
             "2018 histogram-preserving hex-tiling, vertex spacing T x sqrt(2/sqrt 3) (one vertex per T^2), "
             "plain barycentric weights; both written in this bench. Cut ratio for blended methods: pairs "
             "whose dominant source is not an example neighbour (< 1 = blurred, not a cut). Low-pass: "
             f"Gaussian sigma = {SIGMA:g} px. Measures defined in docs/texture.md (\"Measures\"). "
             f"Total run time {total / 60:.1f} min.\n")
    methods = []
    for (_, _, m) in results:
        if m not in methods:
            methods.append(m)
    hdr = "| example | T | method | " + " | ".join(HEAD[c] for c in COLS) + " |"
    sep = "|" + "---|" * (3 + len(COLS))
    L.append("### Per example\n")
    L.append(hdr)
    L.append(sep)
    means = {}
    for (name, T, m), rs in results.items():
        row = {c: float(np.nanmean([r[c] for r in rs])) if any(np.isfinite(r[c]) for r in rs) else float("nan")
               for c in COLS}
        means.setdefault((T, m), []).append(row)
        L.append(f"| {name} | {T} | {m} | " + " | ".join(fmt(row[c]) for c in COLS) + " |")
    L.append("\n### Means over the examples\n")
    L.append("| T | method | " + " | ".join(HEAD[c] for c in COLS) + " |")
    L.append("|" + "---|" * (2 + len(COLS)))
    avg = {}
    for (T, m), rows in means.items():
        avg[(T, m)] = {c: float(np.nanmean([r[c] for r in rows])) if any(np.isfinite(r[c]) for r in rows)
                       else float("nan") for c in COLS}
        L.append(f"| {T} | {m} | " + " | ".join(fmt(avg[(T, m)][c]) for c in COLS) + " |")
    rc = ("peak", "peak4", "nd", "ac", "lac", "hist", "spec")
    L.append("\n### Ratios vs hex-tiling (means over the examples; < 1 = better than hex for these "
             "lower-is-better figures)\n")
    L.append("| T | method | " + " | ".join(HEAD[c] for c in rc) + " |")
    L.append("|" + "---|" * (2 + len(rc)))
    for (T, m), a in avg.items():
        hx = avg.get((T, "hex"))
        if hx is None or m == "hex":
            continue
        L.append(f"| {T} | {m} | " + " | ".join(fmt(a[c] / hx[c]) if hx[c] else "-" for c in rc) + " |")
    if color_stats:
        L.append(f"\n### Corner colors of the rendered windows ({args.examples[0]}, T = {args.tile_size[0]})\n")
        L.append("| C | mode | cluster mean | cluster max | same-color pairs |")
        L.append("|---|---|---|---|---|")
        for (C, mode), cl in color_stats.items():
            L.append(f"| {C} | {mode} | {np.mean([x[0] for x in cl]):.2f} | {max(x[1] for x in cl)} | "
                     f"{np.mean([x[2] for x in cl]):.3f} |")
    L.append("\n### Build time\n")
    L.append("Wall time of `build_tileset` (gutter 0, seed 1, one run, shared machine); own centre patch "
             "share = mean share of a tile's pixels from its own centre patch.\n")
    L.append("| example | C | T | tiles | atlas px | build s | own centre patch share |")
    L.append("|---|---|---|---|---|---|---|")
    for name, C, T, sec, own, atlas in builds:
        L.append(f"| {name} | {C} | {T} | {C ** 4} | {atlas[0]}x{atlas[1]} | {sec:.1f} | {fmt(own)} |")
    if sheets:
        L.append("\n### Pictures\n")
        L.append("Per example: rows near (1:1, the top-left 256 px), far (the whole 2048 px, 8x box "
                 f"down), low-pass (sigma {SIGMA:g} px, 8x down, contrast stretched to +-4 sd of the "
                 "example's own low-pass, so a lattice shows as a pattern of blobs); columns "
                 + ", ".join(f"`{m}`" for m in sheets[0][1]) + ", seed 1:\n")
        for path, _ in sheets:
            L.append(f"- `{path.relative_to(ROOT).as_posix()}`")
    return "\n".join(L)


def provenance() -> str:
    """Which core was measured: the working tree (commit, whether core/ has uncommitted changes) or the
    --core directory."""
    import subprocess

    import core

    where = Path(core.__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "core"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        sha, dirty = "unknown", ""
    if where != ROOT:
        return f"core from `{where}` (this repository was at {sha} when the run started)"
    return f"core of the working tree at {sha}" + (" with uncommitted changes in core/" if dirty else "")


def legacy_previews() -> str:
    """The preview images docs/texture.md refers to (gravel C = 2 modes, atlas, semi, grass)."""
    ex = {n: getattr(skimage.data, n)() for n in ("gravel", "grass")}
    PREVIEWS.mkdir(parents=True, exist_ok=True)
    gravel = build_tileset([load_example(ex["gravel"], name="gravel")], 2, 128, gutter=4, seed=1)
    written = []
    for mode in ("periodic", "stochastic", "deterministic"):
        img = render(gravel, cells=(10, 10), px_per_cell=64, mode=mode, seed=1, filter="bilinear")
        path = PREVIEWS / f"texture_gravel_c2_{mode}.png"
        write_png(path, from_float(img, 8))
        written.append(path.relative_to(ROOT).as_posix())
    write_png(PREVIEWS / "texture_gravel_c2_atlas.png", gravel.images["color"])
    written.append("docs/previews/texture_gravel_c2_atlas.png")
    L = ["\n### Previews of the product\n",
         "Gravel, C = 2, 128 px tiles, 10x10 cells at 64 px per cell, bilinear, seed 1: "
         + ", ".join(f"`{w}`" for w in written) + " (the atlas has 4 px gutters).\n"]
    t0 = time.perf_counter()
    mixed = build_tileset([load_example(ex["gravel"], name="gravel"),
                           load_example(ex["grass"], name="grass")], 4, 64, seed=1, assign="by-color")
    secs = time.perf_counter() - t0

    def prob(i, j):
        g = np.clip((np.asarray(i, float) - 6) / 12, 0, 1)
        return np.stack([1 - g, g, 1 - g, g])

    img = render(mixed, cells=(24, 10), px_per_cell=48, mode="semi", seed=2, filter="bilinear", probability=prob)
    write_png(PREVIEWS / "texture_semi_gravel_grass_c4.png", from_float(img, 8))
    L.append("Semi-stochastic (`assign=\"by-color\"`, C = 4, colors 0 and 2 = gravel, 1 and 3 = grass, 64 px "
             f"tiles, built in {secs:.1f} s; probability of the grass colors rising from 0 at i = 6 to 1 at "
             "i = 18), 24x10 cells at 48 px: `docs/previews/texture_semi_gravel_grass_c4.png`.\n")
    grass = build_tileset([load_example(ex["grass"], name="grass")], 2, 128, gutter=4, seed=1)
    img = render(grass, cells=(10, 10), px_per_cell=64, mode="deterministic", seed=1, filter="bilinear")
    write_png(PREVIEWS / "texture_grass_c2_deterministic.png", from_float(img, 8))
    L.append("Grass, C = 2, deterministic, same settings: `docs/previews/texture_grass_c2_deterministic.png`.\n")
    return "\n".join(L)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="gravel + brick, 1 seed, no docs written")
    ap.add_argument("--examples", nargs="+", default=None,
                    help="gravel grass brick moon hubble planks (default all; --quick: gravel brick)")
    ap.add_argument("--colors", nargs="+", type=int, default=[2, 4])
    ap.add_argument("--tile-size", nargs="+", type=int, default=[128])
    ap.add_argument("--seeds", type=int, default=None, help="render seeds 1..N (default 2; --quick: 1)")
    ap.add_argument("--write", action="store_true", help="write docs/benchmarks.md and pictures even with --quick")
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--core", default=None, help="directory holding the core package to benchmark")
    args = ap.parse_args(argv)
    if args.examples is None:
        args.examples = ["gravel", "brick"] if args.quick else ["gravel", "grass", "brick", "moon", "hubble", "planks"]
    if args.seeds is None:
        args.seeds = 1 if args.quick else 2
    write = (args.write or not args.quick) and not args.no_write
    args.previews = write
    for t in args.tile_size:
        if OUT % t:
            raise SystemExit(f"the tile size must divide {OUT}, not {t}")
    body = run(args)
    print(body)
    if write:
        if not args.quick:
            body += "\n" + legacy_previews()
        cmd = ".venv/bin/python bench/texture.py" + ("" if not args.quick else " --quick")
        if args.colors != [2, 4] or args.tile_size != [128]:
            cmd += " --colors " + " ".join(map(str, args.colors)) + " --tile-size " + " ".join(map(str, args.tile_size))
        write_section("texture", "Texture tile sets vs periodic, rot, hex", cmd, body)
        print("wrote docs/benchmarks.md section texture")


if __name__ == "__main__":
    main()
