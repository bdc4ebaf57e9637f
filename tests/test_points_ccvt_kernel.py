# SPDX-License-Identifier: GPL-3.0-or-later
"""The compiled CCVT kernels (core/points/_ccvt_kernel.py) give bit-identical results to the numpy
code: whole runs (points and every info field) and each kernel against its numpy counterpart,
including the rarely taken branches (direct toroidal gains, many exchanges per pair)."""

import numpy as np
import pytest

pytest.importorskip("numba")

from core.points import ccvt as C  # noqa: E402
from core.points import _ccvt_kernel as K  # noqa: E402


def _same_info(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if key in ("seconds", "kernel"):
            continue
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        else:
            assert a[key] == b[key], key


@pytest.mark.parametrize("ns, pps, seed, kw", [
    (64, 64, 1, {}),
    (64, 64, 2, {}),
    (128, 128, 3, {}),
    (256, 64, 4, {}),
    (200, 256, 5, {"max_iterations": 6}),
    (5, 32, 6, {}),  # sparse: the direct toroidal gains
    (100, 64, 7, {"torus": False}),
    (150, 16, 8, {"coarse_to_fine": False, "tolerance": 0.0}),
])
def test_whole_runs_are_bit_identical(ns, pps, seed, kw):
    pts = np.random.default_rng(seed).random((ns, 2))
    a, ia = C.ccvt(pts, seed=seed, points_per_site=pps, kernel="numpy", **kw)
    b, ib = C.ccvt(pts, seed=seed, points_per_site=pps, kernel="numba", **kw)
    assert (ia["kernel"], ib["kernel"]) == ("numpy", "numba")
    np.testing.assert_array_equal(a, b)
    _same_info(ia, ib)


def test_fixed_sites_bit_identical():
    rng = np.random.default_rng(11)
    fixed, mov = rng.random((40, 2)), rng.random((90, 2))
    a, ia = C.ccvt(mov, fixed=fixed, points_per_site=64, kernel="numpy")
    b, ib = C.ccvt(mov, fixed=fixed, points_per_site=64, kernel="numba")
    np.testing.assert_array_equal(a, b)
    _same_info(ia, ib)


@pytest.mark.parametrize("m", [4, 7, 8, 9, 64, 127, 128, 129, 136, 1000, 1024, 4099])
@pytest.mark.parametrize("torus", [True, False])
def test_centroids_match_numpy(m, torus):
    rng = np.random.default_rng(m)
    ns = 9
    sites = rng.random((ns, 2))
    # samples around their sites, some across the wrap (and some exactly on it)
    X = np.mod(sites[:, 0:1] + rng.normal(0, 0.2, (ns, m)), 1.0)
    Y = np.mod(sites[:, 1:2] + rng.normal(0, 0.2, (ns, m)), 1.0)
    X[0, :3] = 0.0
    rows = np.array([0, 3, 4, 8], dtype=np.intp)
    ref = C._centroids(X[rows], Y[rows], sites[rows], torus)
    np.testing.assert_array_equal(K.centroids(X, Y, sites, rows, torus), ref)


def _state(ns, m, seed, spread):
    """Sites, and samples dealt to them at random near them (``spread``): many exchanges."""
    rng = np.random.default_rng(seed)
    sites = rng.random((ns, 2))
    owner = rng.permutation(np.repeat(np.arange(ns), m))
    pts = np.mod(sites[owner] + rng.normal(0, spread, (ns * m, 2)), 1.0)
    members = np.argsort(owner, kind="stable").reshape(ns, m)
    return sites, members, pts[members, 0], pts[members, 1]


@pytest.mark.parametrize("ns, m, seed, spread, torus", [
    (300, 32, 1, 0.05, True),
    (300, 32, 2, 0.05, False),
    (40, 200, 3, 0.3, True),  # samples far from their sites: the direct formula, long exchanges
    (6, 64, 4, 0.4, True),
    (200, 128, 5, 0.02, True),
])
def test_split_pairs_match_numpy(ns, m, seed, spread, torus):
    sites, members, X, Y = _state(ns, m, seed, spread)
    edges = C._site_edges(sites, torus)
    rng = np.random.default_rng(seed)
    Xk, Yk, Mk = X.copy(), Y.copy(), members.copy()
    total = 0
    for idx in C._matchings_idx(edges, np.arange(len(edges)), ns, rng):
        i, j = edges[idx, 0], edges[idx, 1]
        act, ia, ja, swaps = C._split_pairs(X, Y, members, sites, i, j, m, torus)
        kact, kswaps = K.split_pairs(Xk, Yk, Mk, sites, i, j, torus)
        np.testing.assert_array_equal(act, kact)
        assert swaps == kswaps
        total += swaps
        np.testing.assert_array_equal(members, Mk)
        np.testing.assert_array_equal(X, Xk)
        np.testing.assert_array_equal(Y, Yk)
    assert total > 0


def test_kernel_choice(monkeypatch):
    pts = np.random.default_rng(0).random((32, 2))
    monkeypatch.delenv(C.KERNEL_ENV, raising=False)
    # few samples: "auto" keeps numpy (importing numba would cost more than it saves)
    assert C.ccvt(pts, points_per_site=16, max_iterations=2)[1]["kernel"] == "numpy"
    assert C.kernel_module("auto", C.AUTO_KERNEL_MIN_SAMPLES) is K
    monkeypatch.setenv(C.KERNEL_ENV, "numba")
    assert C.ccvt(pts, points_per_site=16, max_iterations=2)[1]["kernel"] == "numba"
    assert C.ccvt(pts, points_per_site=16, max_iterations=2, kernel="numpy")[1]["kernel"] == "numpy"
    monkeypatch.setenv(C.KERNEL_ENV, "numpy")
    assert C.kernel_module("auto", C.AUTO_KERNEL_MIN_SAMPLES) is None
