# SPDX-License-Identifier: GPL-3.0-or-later
"""CCVT: equal capacities, every sample owned once, spacing improves, fixed sites stay."""

import numpy as np
import pytest

from core.errors import CornerTilesError
from core.points.ccvt import ccvt
from core.points.measures import measure


def test_ccvt_keeps_capacities_and_raises_spacing():
    pts = np.random.default_rng(0).random((128, 2))
    out, info = ccvt(pts, points_per_site=64, max_iterations=60, seed=1)
    assert out.shape == (128, 2)
    assert np.all((out >= 0) & (out < 1))
    assert set(info["capacities"].tolist()) == {64}
    assert info["samples_assigned_once"]
    before, after = measure(pts), measure(out)
    assert after["delta_avg"] > 0.78 > before["delta_avg"]
    assert after["delta_min"] > 0.4
    assert after["psi6_psa"] < 0.6  # capacity constraint keeps it irregular
    again, _ = ccvt(pts, points_per_site=64, max_iterations=60, seed=1)
    np.testing.assert_array_equal(out, again)


def test_ccvt_fixed_sites_do_not_move():
    rng = np.random.default_rng(4)
    fixed = rng.random((40, 2))
    mov = rng.random((60, 2))
    seen = []
    out, info = ccvt(mov, fixed=fixed, points_per_site=32, max_iterations=30, progress=seen.append)
    assert out.shape == (60, 2)
    assert set(info["capacities"].tolist()) == {32}
    assert seen[-1] == 1.0
    # the returned sites are only the movable ones; the fixed ones were part of the tessellation
    assert measure(np.vstack([out, fixed]))["delta_avg"] > measure(np.vstack([mov, fixed]))["delta_avg"]


def test_ccvt_open_square():
    pts = np.random.default_rng(2).random((100, 2))
    out, info = ccvt(pts, torus=False, points_per_site=32, max_iterations=40)
    assert np.all((out >= 0) & (out <= 1))
    assert measure(out, torus=False, rect=(0, 0, 1, 1), margin=0.1)["delta_avg"] > 0.75


def test_ccvt_bad_arguments():
    with pytest.raises(CornerTilesError, match="at least 4 sites"):
        ccvt(np.zeros((3, 2)))
    with pytest.raises(CornerTilesError, match="points_per_site"):
        ccvt(np.random.default_rng(0).random((10, 2)), points_per_site=1)


def test_ccvt_kernel_argument(monkeypatch):
    pts = np.random.default_rng(0).random((16, 2))
    monkeypatch.delenv("CORNER_TILES_CCVT_KERNEL", raising=False)
    _, info = ccvt(pts, points_per_site=16, max_iterations=2, kernel="numpy")
    assert info["kernel"] == "numpy"
    with pytest.raises(CornerTilesError, match="unknown CCVT kernel"):
        ccvt(pts, kernel="fortran")
    monkeypatch.setenv("CORNER_TILES_CCVT_KERNEL", "gpu")
    with pytest.raises(CornerTilesError, match="CORNER_TILES_CCVT_KERNEL"):
        ccvt(pts, points_per_site=16)
