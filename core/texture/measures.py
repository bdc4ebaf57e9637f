# SPDX-License-Identifier: GPL-3.0-or-later
"""Quality measures for rendered textures (issue 12): lattice visibility, seams and cuts, repetition,
far view and fidelity to the example. Pure numpy/scipy (never imports bpy).

Every function takes float images ``(H, W)`` or ``(H, W, K)`` with values in [0, 1] and works on their
luminance (:func:`luminance`: Rec. 709 weights for RGB(A), the channel itself for gray). Figures are
meant for renders at one output pixel per texel (``render(..., px_per_cell=tile_size,
filter="nearest")``), at least 2048 x 2048 px for the lattice figures. Definitions are in the
docstrings and in docs/texture.md ("Measures").
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import fft as sfft
from scipy import ndimage

REC709 = np.array([0.2126, 0.7152, 0.0722])


def luminance(img) -> np.ndarray:
    """(H, W) float64 luminance: Rec. 709 of the first three channels, or the single (gray) channel
    (gray + alpha: the gray channel)."""
    a = np.asarray(img, dtype=np.float64)
    if a.ndim == 2:
        return a
    if a.ndim != 3:
        raise ValueError(f"expected an (H, W) or (H, W, K) image, not shape {a.shape}")
    if a.shape[2] >= 3:
        return a[..., :3] @ REC709
    return a[..., 0]


# ------------------------------------------------------------------------------------------ lattice


def _whole_cells(g: np.ndarray, tile: int) -> np.ndarray:
    t = int(tile)
    if t < 1:
        raise ValueError(f"the tile size must be at least 1 px, not {tile}")
    ny, nx = g.shape[0] // t, g.shape[1] // t
    if ny < 1 or nx < 2:
        raise ValueError(f"a {g.shape[1]}x{g.shape[0]} px image holds too few {t} px cells")
    return g[: ny * t, : nx * t]


def fold(img, tile: int) -> np.ndarray:
    """(tile, tile) mean over all whole cells of each in-cell pixel position (luminance)."""
    g = _whole_cells(luminance(img), tile)
    t = int(tile)
    return g.reshape(g.shape[0] // t, t, g.shape[1] // t, t).mean(axis=(0, 2))


def lattice_share(img, tile: int) -> float:
    """Share of the variance that is periodic with the ``tile`` px lattice (issue 12).

    The image (whole cells only) is folded onto one cell separately for its left and its right half
    (whole cells each); the covariance of the two folded means over the in-cell positions, divided by
    the variance of the image. A component periodic with the lattice appears in both folds, anything
    else averages out independently in each, so the estimate is unbiased: 0 for a random texture, 1 for
    a periodic one, s for a random texture plus a periodic component holding the share s of the
    variance."""
    g = _whole_cells(luminance(img), tile)
    t = int(tile)
    half = (g.shape[1] // t) // 2
    left = fold(g[:, : half * t], t)
    right = fold(g[:, half * t : 2 * half * t], t)
    cov = np.mean((left - left.mean()) * (right - right.mean()))
    var = g.var()
    return float(cov / var) if var > 0 else 0.0


HARMONICS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def harmonics(order: int) -> list[tuple[int, int]]:
    """Lattice harmonics (a, b) cycles per tile with 1 <= max(|a|, |b|) <= order; order 1 = HARMONICS."""
    if order == 1:
        return list(HARMONICS)
    return [(a, b) for b in range(-order, order + 1) for a in range(-order, order + 1)
            if (a, b) != (0, 0)]


def lattice_peaks(img, tile: int, ring: int = 6, order: int = 1) -> np.ndarray:
    """The per-harmonic ratios behind :func:`lattice_peak`, in the order of :func:`harmonics`
    ((x, y) cycles per tile; order 1: ``HARMONICS``)."""
    g = _whole_cells(luminance(img), tile)
    t = int(tile)
    h, w = g.shape
    ny, nx = h // t, w // t                      # bins per cycle-per-tile in y and x
    if ny < 6 or nx < 6:
        raise ValueError(f"the lattice peak needs at least 6x6 whole cells, not {nx}x{ny}")
    r = int(min(ring, min(nx, ny) // 2 - 1))     # ring stays more than half a spacing from other harmonics
    wy = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(h) / h)   # periodic Hann: a harmonic leaks only
    wx = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(w) / w)   # into its 8 immediate neighbours
    f = sfft.rfft2((g - g.mean()) * wy[:, None] * wx[None, :], workers=1)
    p = f.real ** 2 + f.imag ** 2                # columns 0..w/2; the rest by P(k) = P(-k)

    def at(ky, kx):
        ky, kx = np.asarray(ky) % h, np.asarray(kx) % w
        neg = kx > w // 2
        return p[np.where(neg, (-ky) % h, ky), np.where(neg, w - kx, kx)]

    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    keep = np.maximum(np.abs(dy), np.abs(dx)) >= 2          # exclude the bin and its neighbours
    dy, dx = dy[keep], dx[keep]
    hs = harmonics(order)
    if order * ny > h // 2 or order * nx > w // 2:
        raise ValueError(f"harmonics of order {order} of a {t} px lattice are beyond the Nyquist frequency")
    out = np.empty(len(hs))
    for n, (a, b) in enumerate(hs):
        ky, kx = b * ny, a * nx
        bg = np.median(at(ky + dy, kx + dx)) / math.log(2)
        out[n] = at(ky, kx) / bg if bg > 0 else np.inf
    return out


def lattice_peak(img, tile: int, ring: int = 6) -> float:
    """First-order lattice peak (issue 12): the Hann-windowed periodogram at the 8 first-order
    harmonics of the ``tile`` px lattice ((+-1, 0), (0, +-1), (+-1, +-1) cycles per tile), each divided
    by (median periodogram over the ring of bins at Chebyshev distance 2..``ring`` around it) / ln 2,
    averaged. The image is cropped to whole cells so the harmonics fall on bins. For noise the
    periodogram is exponentially distributed with median = ln 2 x mean, so a random texture scores 1
    (each harmonic ~ Exp(1); a real image has 4 independent ones, so a single image scatters by about
    +-0.5)."""
    return float(np.mean(lattice_peaks(img, tile, ring)))


def lattice_peak_orders(img, tile: int, order: int = 4, ring: int = 6) -> float:
    """Like :func:`lattice_peak` but averaged over all harmonics up to ``order`` cycles per tile in x and
    y (80 for order 4): a lattice whose first harmonics are evened out but whose shared content is finer
    (corner and edge patches at fixed in-tile positions) still shows here. 1 for a random texture
    (40 independent values for order 4, so one image scatters by about +-0.16)."""
    return float(np.mean(lattice_peaks(img, tile, ring, order)))


# ------------------------------------------------------------------------------------ seams and cuts


def _diffs(img):
    g = luminance(img)
    return (g[:, 1:] - g[:, :-1]) ** 2, (g[1:, :] - g[:-1, :]) ** 2


def pair_ratio(img, cut_x: np.ndarray, cut_y: np.ndarray) -> float:
    """Mean squared neighbour-pixel difference over the marked pairs / the same over the unmarked ones.

    ``cut_x`` (H, W-1): pair (y, x)-(y, x+1) marked; ``cut_y`` (H-1, W): pair (y, x)-(y+1, x) marked.
    NaN if either set is empty."""
    dx, dy = _diffs(img)
    cut_x, cut_y = np.asarray(cut_x, bool), np.asarray(cut_y, bool)
    n_cut = cut_x.sum() + cut_y.sum()
    n_in = (~cut_x).sum() + (~cut_y).sum()
    if n_cut == 0 or n_in == 0:
        return float("nan")
    across = (dx[cut_x].sum() + dy[cut_y].sum()) / n_cut
    inside = (dx[~cut_x].sum() + dy[~cut_y].sum()) / n_in
    return float(across / inside) if inside > 0 else float("inf")


def border_ratio(img, period: int, offset: int = 0) -> float:
    """Seam visibility across the lines of a ``period`` px lattice: mean squared neighbour difference
    of pairs straddling a line (x + 1 = offset mod period, same in y) / of all other pairs (x and y
    pooled). 1 = invisible. ``offset = period // 2`` measures across the cell middles (a control)."""
    g = luminance(img)
    bx = ((np.arange(1, g.shape[1]) - offset) % period) == 0
    by = ((np.arange(1, g.shape[0]) - offset) % period) == 0
    return pair_ratio(g, np.broadcast_to(bx[None, :], (g.shape[0], g.shape[1] - 1)),
                      np.broadcast_to(by[:, None], (g.shape[0] - 1, g.shape[1])))


def cut_pairs(source_map: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of horizontally / vertically adjacent output pixels that are NOT 4-neighbours in the
    example (different example, or source offset other than one pixel in any direction, so rotated
    copies count as neighbours). ``source_map`` (H, W, 3): (example, y, x) per output pixel."""
    s = np.asarray(source_map, np.int64)

    def apart(a, b):
        return (a[..., 0] != b[..., 0]) | (np.abs(a[..., 1] - b[..., 1]) + np.abs(a[..., 2] - b[..., 2]) != 1)

    return apart(s[:, 1:], s[:, :-1]), apart(s[1:, :], s[:-1, :])


def cut_ratio(img, source_map: np.ndarray) -> float:
    """Cut roughness: mean squared neighbour difference over pixel pairs that are not neighbours in the
    example (the cuts) / the same over pairs that are. 1 = cuts as smooth as the texture itself, > 1
    rougher (visible seams), < 1 smoother (blur, e.g. blend zones when the map names the dominant
    source). NaN if there are no cuts."""
    cx, cy = cut_pairs(source_map)
    return pair_ratio(img, cx, cy)


def render_source_map(tileset, cells, origin=(0, 0), mode: str = "deterministic", seed: int = 0,
                      probability=None, tiles=None) -> np.ndarray:
    """(H*T, W*T, 3) int64 source map (example, y, x) of a rendering at one pixel per texel (nearest),
    i.e. of ``render(tileset, cells, origin, px_per_cell=T, mode, seed)``; needs a freshly built
    :class:`TileSet` (``source_map`` is not stored in the files). ``tiles``: an explicit tile grid
    instead of (cells, origin, mode, seed)."""
    from dataclasses import replace

    from .preview import render_tiles, tile_grid_for

    if tileset.source_map is None:
        raise ValueError("the tile set carries no source map (only a freshly built one does)")
    if tiles is None:
        tiles = tile_grid_for(tileset, cells, origin, mode, seed, probability)
    sm = np.asarray(tileset.source_map, np.int64)
    if sm.max() >= 2 ** 40:
        raise ValueError("source map values too large")
    ts = replace(tileset, images={"color": sm})
    out = render_tiles(ts, tiles, tileset.tile_size, "nearest", "color")   # stored / 255, exact
    return np.rint(out * 255.0).astype(np.int64)


# --------------------------------------------------------------------------------------- repetition


def autocorr_peak(img, exclude: int) -> tuple[float, tuple[int, int]]:
    """Strongest normalised (circular) autocorrelation outside the central (2*exclude+1)^2 window,
    among shifts of at most a quarter of the image size, and its shift (dx, dy)."""
    g = luminance(img)
    g = g - g.mean()
    f = sfft.rfft2(g, workers=1)
    ac = sfft.irfft2(f * np.conj(f), s=g.shape, workers=1) / max((g ** 2).sum(), 1e-300)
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


def local_autocorr_peak(img, window: int = 512, exclude: int = 32) -> float:
    """Mean over non-overlapping ``window`` px windows of :func:`autocorr_peak` inside each: local
    repetition (e.g. inside a cluster of one corner color), which a global measure averages out."""
    g = luminance(img)
    peaks = [autocorr_peak(g[y : y + window, x : x + window], exclude)[0]
             for y in range(0, g.shape[0] - window + 1, window)
             for x in range(0, g.shape[1] - window + 1, window)]
    return float(np.mean(peaks))


ND_THRESHOLD = 0.1


def query_grid(size: int, patch: int, stride: int, step: int) -> np.ndarray:
    """Top-left coordinates of the query patches along one axis: every ``stride`` px plus a jitter
    (23 i mod 32 px for the i-th), so that the queries fall at spread-out phases of any tile lattice
    (for stride 96: 20 different phases mod 64 and mod 128), rounded down to the ``step`` grid."""
    i = np.arange(0, max(size - patch, 0) // stride + 1)
    y = i * stride + (i * 23) % 32
    y = y[y <= size - patch]
    return y // step * step


def near_duplicates(img, patch: int = 32, stride: int = 96, threshold: float = ND_THRESHOLD,
                    step: int = 4, candidates: int = 4, chunk: int = 64):
    """Near-duplicate search behind :func:`near_duplicate_share`. Returns (is_duplicate, d_min,
    positions): per query patch whether it has a near duplicate, the smallest normalised SSD found
    and the query's top-left (y, x).

    Distance of patches P, Q: d = sum (P - Q)^2 / (sum (P - mean P)^2 + sum (Q - mean Q)^2): 0 for a
    copy, about 1 for unrelated patches of a stationary texture (more if their means differ, so two flat
    patches of different brightness do not match), about 1 - f when a share f of the pixels is copied.
    Search: every position on a ``step`` px grid is ranked by the SSD of low-passed, ``step`` x
    subsampled descriptors (one matrix product per chunk of queries); the ``candidates`` best distinct
    ones at an offset of at least ``patch`` px (Chebyshev: the patches do not overlap) are refined at
    full resolution within +-step/2 px with the exact d. Translations only (rotated copies are not
    searched)."""
    g = luminance(img).astype(np.float32)
    h, w = g.shape
    p, s = int(patch), int(step)
    if p % s:
        raise ValueError("the patch size must be a multiple of the step")
    q = p // s
    low = ndimage.gaussian_filter(g, 0.6 * s, mode="reflect")
    # descriptor of the patch at (s*a, s*b): the low-passed image at the centres of its s x s blocks
    sub = low[s // 2 :: s, s // 2 :: s]
    na, nb = (h - p) // s + 1, (w - p) // s + 1
    desc = sliding_window_view(sub, (q, q))[:na, :nb].reshape(na * nb, q * q)
    desc = np.ascontiguousarray(desc, dtype=np.float32)
    sq = (desc ** 2).sum(axis=1)
    ys, xs = query_grid(h, p, stride, s), query_grid(w, p, stride, s)
    qy, qx = (a.ravel() for a in np.meshgrid(ys, xs, indexing="ij"))
    qi = (qy // s) * nb + qx // s
    full = sliding_window_view(g, (p, p))
    gd = g.astype(np.float64)
    d_min = np.full(len(qi), np.inf)
    r = s // 2
    for c0 in range(0, len(qi), chunk):
        idx = qi[c0 : c0 + chunk]
        score = desc[idx] @ desc.T                       # rank by |Q|^2 - 2 P.Q (= SSD - |P|^2)
        score *= -2
        score += sq[None, :]
        s3 = score.reshape(len(idx), na, nb)
        for row in range(len(idx)):                      # overlapping positions are not candidates
            a0, b0 = qy[c0 + row] // s, qx[c0 + row] // s
            s3[row, max(a0 - q + 1, 0) : a0 + q, max(b0 - q + 1, 0) : b0 + q] = np.inf
        for _ in range(candidates):
            best = score.argmin(axis=1)
            for row, ci in enumerate(best):
                n = c0 + row
                if not np.isfinite(score[row, ci]):
                    continue
                ca, cb = divmod(int(ci), nb)
                s3[row, max(ca - 1, 0) : ca + 2, max(cb - 1, 0) : cb + 2] = np.inf   # next: a distinct one
                if d_min[n] < threshold:
                    continue
                y0, x0 = qy[n], qx[n]
                P = gd[y0 : y0 + p, x0 : x0 + p]
                eP = ((P - P.mean()) ** 2).sum()
                cy0, cx0 = ca * s, cb * s
                ya, yb = max(cy0 - r, 0), min(cy0 + r, h - p)
                xa, xb = max(cx0 - r, 0), min(cx0 + r, w - p)
                Q = full[ya : yb + 1, xa : xb + 1].astype(np.float64)      # (ny, nx, p, p)
                yy, xx = np.mgrid[ya : yb + 1, xa : xb + 1]
                ok = (np.abs(yy - y0) >= p) | (np.abs(xx - x0) >= p)
                eQ = ((Q - Q.mean(axis=(2, 3), keepdims=True)) ** 2).sum(axis=(2, 3))
                dd = ((Q - P) ** 2).sum(axis=(2, 3)) / (eP + eQ + 1e-12)
                dd[~ok] = np.inf
                d_min[n] = min(d_min[n], float(dd.min()))
    return d_min < threshold, d_min, np.stack([qy, qx], axis=1)


def near_duplicate_share(img, patch: int = 32, stride: int = 96, threshold: float = ND_THRESHOLD,
                         **kw) -> float:
    """Share of the ``patch`` px patches on a grid (every ``stride`` px, phases staggered, see
    :func:`query_grid`) that have a near duplicate elsewhere in the image at an offset >= patch (not
    overlapping): normalised SSD d < ``threshold``. Default 0.1: unrelated patches of a stationary
    texture score d ~ 1 and a patch of which a share f is copied d ~ 1 - f, so d < 0.1 means "about 90 %
    of the patch is a copy"; the best chance match among the ~250k positions of a 2048^2 image stays
    above 0.1 for white noise and for Gaussian-smoothed noise up to sigma ~ 3 px (tested), while
    a laxer 0.25 already matches a fifth of the patches of sigma = 4 px noise by chance. The default
    stride gives 441 queries on 2048^2 px (standard error of the share <= 0.024) at spread-out in-tile
    phases (:func:`query_grid`). See :func:`near_duplicates`."""
    dup, _, _ = near_duplicates(img, patch, stride, threshold, **kw)
    return float(dup.mean())


# -------------------------------------------------------------------------------- distance and far


def far_view(img, factor: int) -> np.ndarray:
    """Box downsample by an integer ``factor`` (the image cropped to a multiple), channels kept."""
    a = np.asarray(img, dtype=np.float64)
    f = int(factor)
    h, w = a.shape[0] // f, a.shape[1] // f
    a = a[: h * f, : w * f]
    return a.reshape(h, f, w, f, *a.shape[2:]).mean(axis=(1, 3))


def lowpass(img, sigma: float) -> np.ndarray:
    """Gaussian low-pass of the luminance (reflecting borders)."""
    return ndimage.gaussian_filter(luminance(img), sigma, mode="reflect")


def lowpass_variance_ratio(img, example, sigma: float) -> float:
    """Variance of the Gaussian-low-passed (``sigma`` px) output / the same of the example: how
    irregular the far view is compared with the example's own far view (1 = as the example; > 1 extra
    low-frequency structure such as a lattice of blobs; < 1 washed out, e.g. by blending)."""
    v = lowpass(example, sigma).var()
    return float(lowpass(img, sigma).var() / v) if v > 0 else float("nan")


def histogram_distance(img, example, levels: int = 1024) -> float:
    """Wasserstein-1 distance between the luminance distributions of the output and the example, in
    units of the example's luminance standard deviation (0 = same histogram)."""
    a, b = luminance(img).ravel(), luminance(example).ravel()
    u = (np.arange(levels) + 0.5) / levels
    d = np.abs(np.quantile(a, u) - np.quantile(b, u)).mean()
    sd = b.std()
    return float(d / sd) if sd > 0 else float("nan")


def radial_spectrum(img, edges: np.ndarray) -> np.ndarray:
    """Radially averaged Hann-windowed power spectrum of the luminance, normalised so that its mean over
    all bins is the (windowed) variance whatever the image size; ``edges`` in cycles per pixel."""
    g = luminance(img)
    h, w = g.shape
    win = (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(h) / h))[:, None] * \
          (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(w) / w))[None, :]
    f = sfft.rfft2((g - g.mean()) * win, workers=1)
    p = (f.real ** 2 + f.imag ** 2) / (win ** 2).sum()
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    r = np.hypot(fy, fx)
    b = np.digitize(r.ravel(), edges) - 1
    ok = (b >= 0) & (b < len(edges) - 1)
    wt = np.where(fx == 0, 1.0, 2.0) * np.ones_like(r)        # rfft: columns 1.. stand for two bins
    s = np.bincount(b[ok], (p * wt).ravel()[ok], len(edges) - 1)
    n = np.bincount(b[ok], wt.ravel()[ok], len(edges) - 1)
    return np.where(n > 0, s / np.maximum(n, 1), np.nan)            # NaN: no frequency in the bin


def spectrum_distance(img, example, bins: int = 32) -> float:
    """RMS difference (dB) of the radially averaged log power spectra of output and example, over
    ``bins`` log-spaced radial bins from 2 / (example's smaller side) to 0.5 cycles per pixel (the same
    frequency units for both, whatever their sizes). Both spectra are floored at -60 dB of the
    example's variance, so a strictly periodic output (no power between its harmonics) scores large
    but finite."""
    ge = luminance(example)
    n = min(ge.shape)
    edges = np.geomspace(2.0 / n, 0.5, bins + 1)
    floor = 1e-6 * max(ge.var(), 1e-300)
    a = np.maximum(radial_spectrum(img, edges), floor)          # NaN stays NaN
    b = np.maximum(radial_spectrum(example, edges), floor)
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.sqrt(np.mean((10 * np.log10(a[ok] / b[ok])) ** 2)))
