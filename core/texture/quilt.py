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
    for i in range(1, n):
        prev = cost[i - 1]
        left = np.concatenate(([big], prev[:-1]))
        right = np.concatenate((prev[1:], [big]))
        stack = np.stack([left, prev, right])
        k = np.argmin(stack, axis=0)  # ties prefer the left-most (deterministic)
        cost[i] = e[i] + stack[k, np.arange(w)]
        back[i] = k - 1
    path = np.empty(n, np.int64)
    path[-1] = int(np.argmin(cost[-1]))
    for i in range(n - 1, 0, -1):
        path[i - 1] = path[i] + back[i, path[i]]
    return path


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
    mf = m[::-1, ::-1]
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
