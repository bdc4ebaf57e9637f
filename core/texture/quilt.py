# SPDX-License-Identifier: GPL-3.0-or-later
"""Image-quilting primitives (Efros & Freeman 2001): minimum-error boundary cuts and patch search.

Written for this project from the paper's description:

* :func:`min_cut_path` — the dynamic-programming cut through an overlap region:
  ``E[i, j] = e[i, j] + min(E[i-1, j-1], E[i-1, j], E[i-1, j+1])``, traced back from the cheapest
  end; one column per row, neighbouring rows differ by at most one column, so the cut is a connected
  8-path.
* :func:`masked_ssd` — sum of squared differences between a template (only where a mask is set) and
  every placement of it inside a source image, via FFT correlation, so the best-fitting patch for a
  tile is found among all positions of all examples.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve


def min_cut_path(err: np.ndarray) -> np.ndarray:
    """Cheapest top-to-bottom path through ``err`` (n rows, w columns); returns its column per row."""
    e = np.asarray(err, np.float64)
    n, w = e.shape
    cost = np.empty_like(e)
    back = np.zeros((n, w), np.int8)  # -1, 0, +1: where the path came from in the row above
    cost[0] = e[0]
    big = np.inf
    left = np.full(w, big)
    right = np.full(w, big)
    for i in range(1, n):
        prev = cost[i - 1]
        left[1:] = prev[:-1]
        right[:-1] = prev[1:]
        take_l = (left <= prev) & (left <= right)        # ties prefer the left-most (deterministic)
        take_m = ~take_l & (prev <= right)
        best = np.where(take_l, left, np.where(take_m, prev, right))
        cost[i] = e[i] + best
        back[i] = np.where(take_l, -1, np.where(take_m, 0, 1))
    path = np.empty(n, np.int64)
    path[-1] = int(np.argmin(cost[-1]))
    for i in range(n - 1, 0, -1):
        path[i - 1] = path[i] + back[i, path[i]]
    return path


def pair_cost(err: np.ndarray) -> np.ndarray:
    """Per-pixel error -> the cost of cutting after each column (last axis): a cut after column p
    separates the pixel pair (p, p+1), and both pixels' errors show in that pair (Kwatra et al.
    2003's seam cost); the last column counts its own error twice."""
    e = np.asarray(err, np.float64)
    return e + np.concatenate([e[..., 1:], e[..., -1:]], axis=-1)


def seam_cost(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cost of cutting after each column of an overlap where ``a`` (n, w, K) is kept on the left
    and ``b`` on the right: :func:`pair_cost` of the per-pixel error plus the squared difference
    of the pair the cut shows, (a[:, p], b[:, p + 1]) (for the last column: its error again)."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    e = ((a - b) ** 2).sum(axis=2)
    shown = ((a[:, :-1] - b[:, 1:]) ** 2).sum(axis=2)
    return pair_cost(e) + np.concatenate([shown, e[:, -1:]], axis=1)


def path_cost(err: np.ndarray, path: np.ndarray) -> float:
    return float(np.asarray(err)[np.arange(len(path)), path].sum())


def masked_ssd(source: np.ndarray, template: np.ndarray, mask: np.ndarray,
               source_sq: np.ndarray | None = None) -> np.ndarray:
    """SSD of ``template`` vs every valid window of ``source`` over the pixels where ``mask`` is 1.

    ``source`` (H, W, K), ``template`` (h, w, K), ``mask`` (h, w). Returns (H-h+1, W-w+1).
    ``source_sq`` may pass the precomputed ``sum_k corr(source_k**2, mask)`` (it does not depend on
    the template).
    """
    m = np.asarray(mask, np.float64)
    if source_sq is None:
        source_sq = masked_energy(source, m)
    cross = 0.0
    for k in range(source.shape[2]):
        cross = cross + fftconvolve(source[:, :, k], (template[:, :, k] * m)[::-1, ::-1], mode="valid")
    const = float((template ** 2 * m[:, :, None]).sum())
    out = source_sq - 2.0 * cross + const
    return np.maximum(out, 0.0)


def masked_energy(source: np.ndarray, mask: np.ndarray) -> np.ndarray:
    mf = np.asarray(mask, np.float64)[::-1, ::-1]
    total = 0.0
    for k in range(source.shape[2]):
        total = total + fftconvolve(source[:, :, k].astype(np.float64) ** 2, mf, mode="valid")
    return total


class Correlator:
    """Masked SSD of many templates against one source image, reusing the source's FFT.

    Same result as :func:`masked_ssd` for templates of one fixed ``shape`` and ``mask``.
    """

    def __init__(self, source: np.ndarray, mask: np.ndarray):
        from scipy import fft as sfft

        self._fft = sfft
        self.mask = np.asarray(mask, np.float64)
        h, w = self.mask.shape
        H, W, K = source.shape
        self.valid = (H - h + 1, W - w + 1)
        self.hw = (h, w)
        self.shape = (sfft.next_fast_len(H + h - 1, real=True), sfft.next_fast_len(W + w - 1, real=True))
        self.src = [sfft.rfft2(source[:, :, k].astype(np.float64), self.shape) for k in range(K)]
        mf = sfft.rfft2(self.mask[::-1, ::-1], self.shape)
        sq = sum(sfft.rfft2(source[:, :, k].astype(np.float64) ** 2, self.shape) for k in range(K))
        self.energy = self._valid(sfft.irfft2(sq * mf, self.shape))
        self._mf = mf
        self._sums = None

    def window_variance(self) -> np.ndarray:
        """Variance of the source under the mask at every valid placement (summed over components,
        per masked pixel): what :meth:`relative_ssd` measures SSDs against."""
        if self._sums is None:
            sfft = self._fft
            n = float(self.mask.sum())
            sums = [self._valid(sfft.irfft2(fs * self._mf, self.shape)) for fs in self.src]
            self._sums = np.maximum(self.energy / n - sum(x * x for x in sums) / (n * n), 0.0)
        return self._sums

    def relative_ssd(self, template: np.ndarray) -> np.ndarray:
        """Masked SSD per masked pixel in units of the template's and the window's variance.

        A plain SSD favours flat, dark, detail-poor places (they match everything a little); this
        measure does not, so patches chosen by it keep the example's contrast and brightness."""
        m = self.mask
        n = float(m.sum())
        t = template * m[:, :, None]
        mu = t.sum(axis=(0, 1)) / n
        tvar = float(((template - mu) ** 2 * m[:, :, None]).sum() / n)
        return self.ssd(template) / n / (self.window_variance() + tvar + 1e-12)

    def _valid(self, full):
        h, w = self.hw
        return full[h - 1 : h - 1 + self.valid[0], w - 1 : w - 1 + self.valid[1]]

    def ssd(self, template: np.ndarray) -> np.ndarray:
        sfft = self._fft
        m = self.mask
        acc = 0
        for k, fs in enumerate(self.src):
            acc = acc + fs * sfft.rfft2((template[:, :, k] * m)[::-1, ::-1], self.shape)
        cross = self._valid(sfft.irfft2(acc, self.shape))
        const = float((template ** 2 * m[:, :, None]).sum())
        return np.maximum(self.energy - 2.0 * cross + const, 0.0)


def min_cut_paths(err: np.ndarray) -> np.ndarray:
    """:func:`min_cut_path` for a batch: ``err`` (k, n rows, w columns) -> (k, n) columns.

    Same paths as calling :func:`min_cut_path` on each ``err[i]`` (same tie-breaking)."""
    e = np.asarray(err, np.float64)
    k, n, w = e.shape
    back = np.zeros((k, n, w), np.int8)
    cost = e[:, 0].copy()
    left = np.full((k, w), np.inf)
    right = np.full((k, w), np.inf)
    for i in range(1, n):
        left[:, 1:] = cost[:, :-1]
        right[:, :-1] = cost[:, 1:]
        take_l = (left <= cost) & (left <= right)
        take_m = ~take_l & (cost <= right)
        best = np.where(take_l, left, np.where(take_m, cost, right))
        back[:, i] = np.where(take_l, -1, np.where(take_m, 0, 1))
        cost = e[:, i] + best
    path = np.empty((k, n), np.int64)
    path[:, -1] = np.argmin(cost, axis=1)
    rows = np.arange(k)
    for i in range(n - 1, 0, -1):
        path[:, i - 1] = path[:, i] + back[rows, i, path[:, i]]
    return path


def staircase_cut(side, top, out_side, out_top, out_in_side, out_in_top):
    """Monotone cut through an n x n overlap square between a side strip (left/below, ``side``)
    and a top strip (right/above, ``top``), both (n, n, K); row i keeps its first b(i)
    pixels from the side strip, b non-decreasing. ``out_side`` (n, K): the side strip just left
    of the square; ``out_top`` (n, K): the top strip just above it; ``out_in_side`` (n, K): the
    side strip just below it; ``out_in_top`` (n, K): the top strip just right of it. Every
    pixel pair the cut shows costs its squared difference."""
    side = np.asarray(side, np.float64)
    top = np.asarray(top, np.float64)
    n = side.shape[0]

    def sq(a, b):
        return ((a - b) ** 2).sum(axis=-1)

    # horizontal pair in row i at boundary b (0..n)
    hcost = np.empty((n, n + 1))
    hcost[:, 0] = sq(out_side, top[:, 0])
    hcost[:, 1:n] = sq(side[:, :-1], top[:, 1:])
    hcost[:, n] = sq(side[:, -1], out_in_top)
    # vertical pairs between row i-1 (top strip) and row i (side strip) in columns [b', b)
    above = np.concatenate([out_top[None], top[:-1]], axis=0)                  # (n, n, K)
    vpair = sq(above, side)                                                     # (n, n)
    pref = np.concatenate([np.zeros((n, 1)), np.cumsum(vpair, axis=1)], axis=1)  # (n, n + 1)
    last = sq(top[-1], out_in_side)                                             # row n-1 over the strip below
    last_suffix = np.concatenate([np.cumsum(last[::-1])[::-1], [0.0]])          # sum_{j >= b}
    cost = np.full(n + 1, np.inf)
    cost[0] = 0.0                      # the boundary before the first row is b = 0 (all top)
    back = np.zeros((n, n + 1), np.int64)
    for i in range(n):
        g = cost - pref[i]
        run = np.minimum.accumulate(g)
        arg = np.zeros(n + 1, np.int64)
        for_b = np.arange(n + 1)
        # index of the running minimum (first occurrence)
        is_new = np.concatenate([[True], g[1:] < run[:-1]])
        arg = np.maximum.accumulate(np.where(is_new, for_b, 0))
        back[i] = arg
        cost = hcost[i] + pref[i] + run
    cost = cost + last_suffix
    b = np.empty(n, np.int64)
    b[-1] = int(np.argmin(cost))
    for i in range(n - 1, 0, -1):
        b[i - 1] = back[i, b[i]]
    return b
