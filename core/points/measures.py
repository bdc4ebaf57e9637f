# SPDX-License-Identifier: GPL-3.0-or-later
"""Quality measures of 2-D point sets (thesis §4.1, digest §4.1).

All toroidal measures work on the unit torus [0,1)² with the toroidal norm (thesis eq. 4.1): per axis
``d = min(|Δ|, 1 − |Δ|)``. Distances are reported relative to ``d_max = sqrt(2 / (sqrt(3) n))``, the
nearest-neighbour distance of n points in a perfect hexagonal packing of the unit torus:

- ``delta_min`` (δX): global mindist, ``min_{i≠j} |x_i − x_j| / d_max``;
- ``delta_avg`` (δ̄X): average mindist, ``mean_i min_{j≠i} |x_i − x_j| / d_max``;
- ``psi6_bond`` (ψ6, thesis eq. 4.3): bond-orientational order with the *bond angles* θ_xy of the
  Delaunay edges x→y, ``ψ = 1/(2E) Σ_x |Σ_{y∈N(x)} e^{6iθ_xy}|`` (2E = Σ_x |N(x)|, every edge counted
  from both ends);
- ``psi6_psa`` (ψ6 of the point-set analysis tool PSA): the same sums, but θ is the angle of the *ring
  edge* y_k → y_{k+1} between consecutive Delaunay neighbours of x (circular order),
  ``ψ = Σ_x |Σ_k e^{6iθ_k}| / Σ_x |N(x)|``. This is the convention of docs/reference-figures.md.

Both ψ variants are 1 for a perfect hexagonal lattice and near 0.35-0.45 for blue/white noise.

The toroidal Delaunay triangulation is built by :func:`torus_delaunay` (scipy Delaunay of the points
plus periodic copies; the stars of the original points are the toroidal stars).

For sets that are not periodic (a scatter in a rectangle) :func:`open_measures` computes the same
distance measures with a KD-tree, leaving out points near the border of the rectangle (their nearest
neighbour may lie outside it).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from ..errors import CornerTilesError
from .hexagonal import hex_spacing


__all__ = [
    "d_max",
    "as_points",
    "torus_delaunay",
    "TorusDelaunay",
    "nearest_distances",
    "global_mindist",
    "average_mindist",
    "psi6_bond",
    "psi6_psa",
    "power_spectrum",
    "radial_power",
    "open_measures",
    "measure",
]


def d_max(n: int, area: float = 1.0) -> float:
    """Nearest-neighbour distance of ``n`` points in a hexagonal packing of a domain of ``area``."""
    if n < 1:
        raise CornerTilesError(f"d_max needs at least one point, got n={n}.")
    return hex_spacing(n, area)


def as_points(points, *, name: str = "points", min_points: int = 2, torus: bool = True) -> np.ndarray:
    """Validate ``points`` as an (n, 2) float array; on the torus wrap it into [0,1)²."""
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CornerTilesError(f"{name} must be an (n, 2) array of numbers ({exc}).") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise CornerTilesError(f"{name} must be an (n, 2) array of numbers, got shape {pts.shape}.")
    if len(pts) < min_points:
        raise CornerTilesError(f"{name} needs at least {min_points} points, got {len(pts)}.")
    if not np.all(np.isfinite(pts)):
        raise CornerTilesError(f"{name} contains NaN or infinite coordinates.")
    if torus:
        pts = np.mod(pts, 1.0)
        pts[pts >= 1.0] = 0.0  # np.mod(-1e-18, 1) == 1.0
    return pts


def _wrap(d: np.ndarray) -> np.ndarray:
    """Per-axis toroidal difference in [-0.5, 0.5)."""
    return d - np.round(d)


# --------------------------------------------------------------------------------------------------
# toroidal Delaunay
# --------------------------------------------------------------------------------------------------
_OFFSETS = np.array([(0, 0)] + [(u, v) for u in (-1, 0, 1) for v in (-1, 0, 1) if (u, v) != (0, 0)],
                    dtype=np.float64)


def periodic_copies(pts: np.ndarray, margin: float | None = None):
    """``pts`` and their copies shifted by the eight neighbouring unit offsets, all of them, or with
    ``margin`` < 1 only those within ``margin`` of the unit square (the originals always, first):
    ``(points, owner)``, owner = the index of the original."""
    n = len(pts)
    allp = (pts[None, :, :] + _OFFSETS[:, None, :]).reshape(-1, 2)
    owner = np.tile(np.arange(n), len(_OFFSETS))
    if margin is not None and margin < 1.0:
        keep = np.all((allp > -margin) & (allp < 1.0 + margin), axis=1)
        keep[:n] = True
        allp, owner = allp[keep], owner[keep]
    return allp, owner


def delaunay(allp: np.ndarray):
    """scipy's (qhull's) Delaunay triangulation of ``allp``, a :class:`CornerTilesError` for too
    few or degenerate points."""
    if len(allp) < 3:
        raise CornerTilesError(f"a Delaunay triangulation needs at least 3 points, got {len(allp)}.")
    try:
        return Delaunay(allp)
    except Exception as exc:  # qhull: degenerate input (all points on a line, duplicates)
        raise CornerTilesError(f"cannot triangulate the point set ({exc}).".split("\n")[0]) from None


class TorusDelaunay:
    """Delaunay triangulation of points on the unit torus (or in the plane when ``torus=False``).

    Attributes: ``points`` (n,2); ``src`` (n,) neighbour-list row starts (CSR); ``nbr`` neighbour
    indices into ``points``; ``vec`` (E2, 2) vectors from each point to that neighbour (unwrapped,
    i.e. the shortest toroidal vector of the Delaunay edge); rows are sorted counter-clockwise.
    """

    def __init__(self, points: np.ndarray, torus: bool = True, margin: float | None = None):
        pts = np.asarray(points, dtype=np.float64)
        n = len(pts)
        self.points = pts
        self.torus = torus
        allp, owner = periodic_copies(pts, margin) if torus else (pts, np.arange(n))
        tri = delaunay(allp)
        self.all_points = allp
        self.owner = owner
        self.simplices = tri.simplices
        s = tri.simplices
        # directed edges a->b for every simplex edge, both directions
        a = np.concatenate([s[:, 0], s[:, 1], s[:, 2], s[:, 1], s[:, 2], s[:, 0]])
        b = np.concatenate([s[:, 1], s[:, 2], s[:, 0], s[:, 0], s[:, 1], s[:, 2]])
        keep = a < n  # stars of the original copies
        a, b = a[keep], b[keep]
        key = np.unique(a.astype(np.int64) * len(allp) + b)
        a = (key // len(allp)).astype(np.intp)
        b = (key % len(allp)).astype(np.intp)
        vec = allp[b] - pts[a]
        ang = np.arctan2(vec[:, 1], vec[:, 0])
        order = np.lexsort((ang, a))
        a, b, vec, ang = a[order], b[order], vec[order], ang[order]
        self.edge_src = a
        self.nbr = owner[b]
        self.vec = vec
        self.angle = ang
        self.degree = np.bincount(a, minlength=n)
        self.src = np.concatenate([[0], np.cumsum(self.degree)])
        self.length = np.hypot(vec[:, 0], vec[:, 1])


def torus_delaunay(points, torus: bool = True) -> TorusDelaunay:
    """Toroidal Delaunay triangulation of ``points`` (see :class:`TorusDelaunay`)."""
    pts = as_points(points, min_points=3, torus=torus)
    return TorusDelaunay(pts, torus=torus)


# --------------------------------------------------------------------------------------------------
# distances
# --------------------------------------------------------------------------------------------------
def nearest_distances(points, torus: bool = True) -> np.ndarray:
    """Distance from each point to its nearest other point (toroidal on the torus)."""
    pts = as_points(points, torus=torus)
    tree = cKDTree(pts, boxsize=1.0 if torus else None)
    d, _ = tree.query(pts, k=2)
    return d[:, 1]


def global_mindist(points, torus: bool = True) -> float:
    """δX: global mindist relative to d_max (toroidal)."""
    pts = as_points(points, torus=torus)
    return float(nearest_distances(pts, torus).min() / d_max(len(pts)))


def average_mindist(points, torus: bool = True) -> float:
    """δ̄X: average mindist relative to d_max (toroidal)."""
    pts = as_points(points, torus=torus)
    return float(nearest_distances(pts, torus).mean() / d_max(len(pts)))


# --------------------------------------------------------------------------------------------------
# bond-orientational order
# --------------------------------------------------------------------------------------------------
def _psi_from_angles(angles: np.ndarray, rows: np.ndarray, n: int, k: int) -> float:
    z = np.exp(1j * k * angles)
    per_point = np.zeros(n, dtype=np.complex128)
    np.add.at(per_point, rows, z)
    return float(np.abs(per_point).sum() / len(angles))


def psi6_bond(points=None, *, tri: TorusDelaunay | None = None, k: int = 6, torus: bool = True) -> float:
    """ψ6 of the thesis (eq. 4.3): bond angles of the Delaunay edges, normalised by 1/(2E)."""
    tri = tri or torus_delaunay(points, torus=torus)
    return _psi_from_angles(tri.angle, tri.edge_src, len(tri.points), k)


def psi6_psa(points=None, *, tri: TorusDelaunay | None = None, k: int = 6, torus: bool = True) -> float:
    """ψ6 as computed by PSA: angles of the ring edges between consecutive Delaunay neighbours."""
    tri = tri or torus_delaunay(points, torus=torus)
    n = len(tri.points)
    idx = np.arange(len(tri.vec))
    # next neighbour in counter-clockwise order within each row (wrapping to the row start)
    nxt = idx + 1
    row_end = tri.src[1:][tri.edge_src]
    nxt[nxt == row_end] = tri.src[:-1][tri.edge_src][nxt == row_end]
    ring = tri.vec[nxt] - tri.vec[idx]
    ang = np.arctan2(ring[:, 1], ring[:, 0])
    return _psi_from_angles(ang, tri.edge_src, n, k)


# --------------------------------------------------------------------------------------------------
# spectra
# --------------------------------------------------------------------------------------------------
def _next_pow2(x: int) -> int:
    return 1 << max(1, int(math.ceil(math.log2(max(2, x)))))


def power_spectrum(points, size: int | None = None) -> np.ndarray:
    """Periodogram ``P(f) = |Σ_j exp(-2πi f·x_j)|² / n`` on integer frequencies of the unit torus.

    Returns a (size, size) array with the zero frequency at ``[size//2, size//2]``; the default size
    follows PSA, ``nextpow2(2·⌊4/d_max⌋)``. The DC term is set to 0.
    """
    pts = as_points(points)
    n = len(pts)
    if size is None:
        size = _next_pow2(2 * int(4.0 / d_max(n)))
    size = int(size)
    if size < 4 or size > 4096:
        raise CornerTilesError(f"spectrum size must be between 4 and 4096, got {size}.")
    f = np.arange(size) - size // 2
    out = np.zeros((size, size))
    # separable DFT, chunked over points to bound memory: S[fy, fx] = Σ_j Ey[fy, j] Ex[fx, j]
    chunk = max(1, int(4e6 // size))
    acc = np.zeros((size, size), dtype=np.complex128)
    for s in range(0, n, chunk):
        p = pts[s:s + chunk]
        ex = np.exp(-2j * np.pi * np.outer(f, p[:, 0]))
        ey = np.exp(-2j * np.pi * np.outer(f, p[:, 1]))
        acc += ey @ ex.T
    out = (acc.real ** 2 + acc.imag ** 2) / n
    out[size // 2, size // 2] = 0.0
    return out


def radial_power(spectrum: np.ndarray):
    """Radially averaged power and anisotropy (dB) of a centred periodogram.

    Returns ``(radius, power, anisotropy_db)``: annuli of width 1 around the centre (integer
    frequency radius), mean power per annulus, and ``10·log10(var / mean²)`` per annulus
    (Ulichney's anisotropy). The periodogram of a single set is exponentially distributed, so one
    isotropic set reads about 0 dB; averaging m sets' periodograms lowers that by 10·log10(m).
    """
    size = spectrum.shape[0]
    c = size // 2
    yy, xx = np.mgrid[:size, :size]
    r = np.hypot(xx - c, yy - c)
    rb = np.rint(r).astype(np.intp)
    rmax = c
    sel = (rb >= 1) & (rb < rmax)
    cnt = np.bincount(rb[sel], minlength=rmax)
    s1 = np.bincount(rb[sel], weights=spectrum[sel], minlength=rmax)
    s2 = np.bincount(rb[sel], weights=spectrum[sel] ** 2, minlength=rmax)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s1 / cnt
        var = s2 / cnt - mean ** 2
        if np.any(cnt > 1):
            var = var * cnt / np.maximum(cnt - 1, 1)
        aniso = 10.0 * np.log10(var / mean ** 2)
    radius = np.arange(rmax)
    return radius[1:], mean[1:], aniso[1:]


# --------------------------------------------------------------------------------------------------
# open (non-periodic) sets
# --------------------------------------------------------------------------------------------------
def open_measures(points, rect=None, margin: float | None = None) -> dict:
    """Distance measures of a non-periodic set in a rectangle, ignoring border effects.

    ``rect = (x0, y0, x1, y1)`` (default: the bounding box). d_max is computed from the density
    ``n / area``. Points closer than ``margin`` (default 2·d_max) to the rectangle's border are left
    out of both δX and δ̄X (their nearest neighbours may lie outside the rectangle); their
    neighbours inside still count.
    """
    pts = as_points(points, torus=False)
    if rect is None:
        x0, y0 = pts.min(axis=0)
        x1, y1 = pts.max(axis=0)
    else:
        x0, y0, x1, y1 = (float(v) for v in rect)
    area = (x1 - x0) * (y1 - y0)
    if not area > 0:
        raise CornerTilesError(f"the rectangle ({x0}, {y0}, {x1}, {y1}) has no area.")
    n = len(pts)
    dm = d_max(n, area)
    if margin is None:
        margin = 2.0 * dm
    tree = cKDTree(pts)
    d, _ = tree.query(pts, k=2)
    nn = d[:, 1]
    inner = ((pts[:, 0] >= x0 + margin) & (pts[:, 0] <= x1 - margin)
             & (pts[:, 1] >= y0 + margin) & (pts[:, 1] <= y1 - margin))
    if not inner.any():
        raise CornerTilesError(
            f"no points lie farther than the margin {margin:g} from the border of the rectangle.")
    return {
        "n": n,
        "n_inner": int(inner.sum()),
        "d_max": dm,
        "delta_min": float(nn[inner].min() / dm),
        "delta_avg": float(nn[inner].mean() / dm),
    }


# --------------------------------------------------------------------------------------------------
# everything at once
# --------------------------------------------------------------------------------------------------
def measure(points, torus: bool = True, *, spectrum: bool = False, rect=None, margin=None) -> dict:
    """All measures of a point set as a dict.

    Torus: ``n, d_max, delta_min, delta_avg, psi6_bond, psi6_psa`` (+ ``radial_power``,
    ``anisotropy_db`` (arrays) and ``peak_frequency`` when ``spectrum=True``).
    Open sets (``torus=False``): see :func:`open_measures` (border points excluded).
    """
    if not torus:
        return open_measures(points, rect=rect, margin=margin)
    pts = as_points(points, min_points=3)
    n = len(pts)
    nn = nearest_distances(pts)
    dm = d_max(n)
    tri = TorusDelaunay(pts)
    out = {
        "n": n,
        "d_max": dm,
        "delta_min": float(nn.min() / dm),
        "delta_avg": float(nn.mean() / dm),
        "psi6_bond": psi6_bond(tri=tri),
        "psi6_psa": psi6_psa(tri=tri),
    }
    if spectrum:
        spec = power_spectrum(pts)
        radius, power, aniso = radial_power(spec)
        out["radius"] = radius
        out["radial_power"] = power
        out["anisotropy_db"] = aniso
        out["peak_frequency"] = int(radius[int(np.nanargmax(power))])
    return out
