# SPDX-License-Identifier: GPL-3.0-or-later
"""Sector thresholds of the deterministic color function (core.tiling.formula.SECTOR_BOUNDS).

Run: .venv/bin/python tools/sector_thresholds.py          (prints the table and the color frequencies)

The deterministic color is the angular sector of the filtered vector (x, y) = 2*(kernel * (a, b)) + tie
(core.tiling.formula.deterministic_from_field). This computes the *exact* joint distribution of (x, y):
the pair (a, b) at one lattice point is uniform on [-22, 22]^2 with the 14 hash values above 45^2
adding their mass to (0, 0); the kernel sums independent scaled copies of it, a 2-D convolution done
with an FFT (float64; the probabilities are exact to ~1e-15); the tie is +-1 with probability 1/2
for both components at once. Boundary k of C colors lies in quadrant q_k = floor(4k/C) at
pseudo-angle u = t_k/256 (u = y'/(x'+y') in the quadrant's own frame), t_k the integer whose
boundary puts the cumulative probability closest to k/C. The color frequencies are then computed
with formula.sector_color itself over the whole support.

For C = 2, 4, 8 the symmetry of the field under the 8 symmetries of the square makes the sectors
exactly equal (t_k = 0 or 128); the others are tuned here.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from core.tiling import formula


def field_distribution():
    """pmf of (X, Y) = kernel * (a, b) (before doubling and the tie): (array (L, L), offset M)."""
    half = formula.SPLIT // 2
    weights = [formula.DET_KERNEL[(0, 0)]] + [formula.DET_KERNEL[formula._offset_class(*d)]
                                             for d in formula.DET_NEIGHBOURS]
    m = half * sum(abs(w) for w in weights)
    size = 2 * m + 1
    vals = np.arange(-half, half + 1)
    p_pair = 1.0 / formula.P
    p_rest = (formula.P - formula.SPLIT ** 2) / formula.P
    spectrum = np.ones((size, size // 2 + 1), complex)
    counts: dict[int, int] = {}
    for w in weights:
        counts[w] = counts.get(w, 0) + 1
    for w, n in counts.items():
        f = np.zeros((size, size))
        idx = np.mod(w * vals, size)
        f[np.ix_(idx, idx)] += p_pair  # rows: Y, columns: X
        f[0, 0] += p_rest
        spectrum *= np.fft.rfft2(f) ** n
    pmf = np.fft.irfft2(spectrum, s=(size, size))
    pmf = np.roll(pmf, (m, m), axis=(0, 1))  # index m = value 0
    pmf[pmf < 0] = 0.0
    return pmf / pmf.sum(), m


def _support(pmf, m, cut=1e-14):
    yy, xx = np.nonzero(pmf > cut)
    p = pmf[yy, xx]
    return xx - m, yy - m, p


def pseudo_angle(x, y):
    """Quadrant + u, as formula.sector_color sees it (x, y odd)."""
    sx, sy = x > 0, y > 0
    xor = sx ^ sy
    q = 2 * (~sy) + xor
    ax, ay = np.abs(x), np.abs(y)
    xp = np.where(xor, ay, ax)
    yp = np.where(xor, ax, ay)
    return q, yp / (xp + yp)


def thresholds(colors: int, x, y, p):
    q, u = pseudo_angle(x, y)
    den = formula.SECTOR_DEN
    # mass per quadrant and per u-bin floor(u*den): u >= t/den (the integer test of sector_color)
    # counts as past a boundary at t, so P(A < q + t/den) = mass of earlier quadrants + bins < t
    bins = np.minimum(np.floor(u * den).astype(np.int64), den)
    hist = np.stack([np.bincount(bins[q == k], weights=p[q == k], minlength=den + 1) for k in range(4)])
    bounds = []
    for k in range(1, colors):
        qk = (4 * k) // colors
        cum = hist[:qk].sum() + np.concatenate([[0.0], np.cumsum(hist[qk])[:den - 1]])  # index t: bins < t
        bounds.append((qk, int(np.argmin(np.abs(cum - k / colors)))))
    return bounds


def frequencies(colors: int, x, y, p, bounds=None) -> np.ndarray:
    saved = formula.SECTOR_BOUNDS.get(colors)
    if bounds is not None:
        formula.SECTOR_BOUNDS[colors] = bounds
    try:
        c = formula.sector_color(formula.NP, x.astype(np.int64), y.astype(np.int64), colors)
    finally:
        if saved is not None:
            formula.SECTOR_BOUNDS[colors] = saved
    return np.bincount(np.asarray(c).ravel(), weights=p, minlength=colors)


def main() -> None:
    pmf, m = field_distribution()
    X, Y, P = _support(pmf, m)
    # the tie: x = 2X + t, y = 2Y + t, t = +-1 with probability 1/2
    x = np.concatenate([2 * X + 1, 2 * X - 1])
    y = np.concatenate([2 * Y + 1, 2 * Y - 1])
    p = np.concatenate([P, P]) / 2
    print(f"kernel {formula.DET_KERNEL}, support {len(X)} field values")
    table = {}
    for c in range(2, 9):
        b = thresholds(c, x, y, p)
        table[c] = b
        f = frequencies(c, x, y, p, b)
        print(f"    {c}: {b},  # frequencies x C: {np.round(f * c, 4).tolist()}")
    print("current core.tiling.formula.SECTOR_BOUNDS equal:", table == formula.SECTOR_BOUNDS)


if __name__ == "__main__":
    main()
