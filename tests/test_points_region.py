# SPDX-License-Identifier: GPL-3.0-or-later
"""Region queries: counts, exact sub-regions, half-open borders, density thinning, ids, errors, CLI."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.errors import CornerTilesError, FormatError
from core.points import region, tiled


@pytest.fixture(scope="module")
def pt():
    return tiled.load_bundled(2, "fpo")


def _mindist(p, x0, y0, x1, y1, spacing, margin=None):
    """(δX, δ̄X) relative to ``spacing`` for points at least ``margin`` inside the rectangle."""
    margin = 2 * spacing if margin is None else margin
    d, _ = cKDTree(p[:, :2]).query(p[:, :2], k=2)
    inner = ((p[:, 0] >= x0 + margin) & (p[:, 0] < x1 - margin)
             & (p[:, 1] >= y0 + margin) & (p[:, 1] < y1 - margin))
    nn = d[inner, 1] / spacing
    return nn.min(), nn.mean()


def test_count_and_spacing_match_the_request(pt):
    s = 0.1
    for mode in ("deterministic", "stochastic"):
        a = region.points_in_region(pt, -3.0, 2.0, 17.0, 22.0, s, seed=11, mode=mode)
        assert a.shape[1] == 4 and a.dtype == np.float64
        expect = region.expected_count(-3.0, 2.0, 17.0, 22.0, s)
        assert abs(len(a) / expect - 1) < 0.03, (mode, len(a), expect)
        dx, dxa = _mindist(a, -3, 2, 17, 22, s)
        assert dx >= 0.8 and dxa >= 0.9, (mode, dx, dxa)
        assert np.all((a[:, 0] >= -3) & (a[:, 0] < 17) & (a[:, 1] >= 2) & (a[:, 1] < 22))
        assert set(np.unique(a[:, 3]).astype(int)) <= set(range(16))
        assert np.all((a[:, 2] >= 0) & (a[:, 2] < 1))


def test_sub_region_is_exactly_part_of_larger_query(pt):
    big = region.points_in_region(pt, -5.0, -5.0, 15.0, 10.0, 0.07, seed=3)
    for (x0, y0, x1, y1) in ((0.0, 0.0, 5.0, 5.0), (-4.3, 1.17, 2.2, 9.99), (7.123, -5.0, 15.0, -1.0)):
        sub = region.points_in_region(pt, x0, y0, x1, y1, 0.07, seed=3)
        m = (big[:, 0] >= x0) & (big[:, 0] < x1) & (big[:, 1] >= y0) & (big[:, 1] < y1)
        # same rows in the same order (rows are in a global order: tile, cell, index)
        np.testing.assert_array_equal(sub, big[m])
        assert len(sub) > 0


def test_split_into_pieces_reassembles_the_whole(pt):
    whole = region.points_in_region(pt, 0.0, 0.0, 8.0, 8.0, 0.09, seed=5)
    pieces = [region.points_in_region(pt, x, y, x + 4.0, y + 4.0, 0.09, seed=5)
              for x in (0.0, 4.0) for y in (0.0, 4.0)]
    joined = np.vstack(pieces)
    assert len(joined) == len(whole)
    key = lambda a: a[np.lexsort((a[:, 1], a[:, 0]))]  # noqa: E731
    np.testing.assert_array_equal(key(joined), key(whole))


def test_half_open_border(pt):
    a = region.points_in_region(pt, 0.0, 0.0, 3.0, 3.0, 0.1, seed=1)
    x, y = a[len(a) // 2, :2]
    # the point lies on the west/south border -> inside; on the east/north border -> outside
    inc = region.points_in_region(pt, x, y, x + 0.5, y + 0.5, 0.1, seed=1)
    exc = region.points_in_region(pt, x - 0.5, y - 0.5, x, y + 0.5, 0.1, seed=1)
    assert np.any((inc[:, 0] == x) & (inc[:, 1] == y))
    assert not np.any((exc[:, 0] == x) & (exc[:, 1] == y))


def test_deterministic_and_seeded(pt):
    a = region.points_in_region(pt, 0.0, 0.0, 5.0, 5.0, 0.1, seed=9)
    b = region.points_in_region(pt, 0.0, 0.0, 5.0, 5.0, 0.1, seed=9)
    c = region.points_in_region(pt, 0.0, 0.0, 5.0, 5.0, 0.1, seed=10)
    np.testing.assert_array_equal(a, b)
    assert not (a.shape == c.shape and np.array_equal(a, c))


def test_density_thinning_keeps_fraction_and_spacing(pt):
    box = (0.0, 0.0, 20.0, 20.0)
    s = 0.1
    full = region.points_in_region(pt, *box, s, seed=2)
    for rho in (0.5, 0.25):
        kept = region.points_in_region(pt, *box, s, seed=2, density=lambda x, y, r=rho: np.full_like(x, r))
        # each shared region keeps round-ish(rho * m) points: within +-1 point per region
        assert abs(len(kept) / len(full) - rho) < 0.05 * rho
        # exactly the full points with rank below rho
        np.testing.assert_array_equal(kept, full[full[:, 2] < rho])
        dx, dxa = _mindist(kept, *box, s / math.sqrt(rho))
        assert dx >= 0.4 and dxa >= 0.65, (rho, dx, dxa)


def test_density_image_is_stretched_over_region(pt):
    img = np.zeros((4, 8), np.uint8)
    img[:, :4] = 255       # west half full density
    img[:2, 4:] = 128      # north-east quarter about half
    a = region.points_in_region(pt, 0.0, 0.0, 10.0, 10.0, 0.1, seed=4, density=img)
    full = region.points_in_region(pt, 0.0, 0.0, 10.0, 10.0, 0.1, seed=4)
    west = full[full[:, 0] < 5]
    assert np.sum(a[:, 0] < 5) == len(west)
    se = (a[:, 0] >= 5) & (a[:, 1] < 5)
    ne = (a[:, 0] >= 5) & (a[:, 1] >= 5)
    assert se.sum() == 0
    n_ne = np.sum((full[:, 0] >= 5) & (full[:, 1] >= 5))
    assert abs(ne.sum() / n_ne - 128 / 255) < 0.04
    # the same image over an explicit world rectangle keeps the sub-region property
    sub = region.points_in_region(pt, 6.0, 6.0, 9.0, 9.0, 0.1, seed=4, density=img,
                                  density_rect=(0.0, 0.0, 10.0, 10.0))
    m = (a[:, 0] >= 6) & (a[:, 0] < 9) & (a[:, 1] >= 6) & (a[:, 1] < 9)
    assert len(sub) == m.sum()


def test_ids_are_unique_and_stable(pt):
    a, ida = region.points_in_region(pt, -2.0, -2.0, 6.0, 6.0, 0.1, seed=1, return_ids=True)
    b, idb = region.points_in_region(pt, 1.0, 1.0, 3.0, 3.0, 0.1, seed=1, return_ids=True)
    assert ida.dtype == np.int64 and len(np.unique(ida)) == len(ida)
    lookup = dict(zip(ida.tolist(), map(tuple, a)))
    for k, row in zip(idb.tolist(), map(tuple, b)):
        assert lookup[k] == row


def test_clear_errors(pt):
    with pytest.raises(CornerTilesError, match="spacing must be positive"):
        region.points_in_region(pt, 0, 0, 1, 1, 0.0, seed=0)
    with pytest.raises(CornerTilesError, match="spacing must be positive"):
        region.points_in_region(pt, 0, 0, 1, 1, -1.0, seed=0)
    with pytest.raises(CornerTilesError, match="empty"):
        region.points_in_region(pt, 0, 0, 0, 1, 0.1, seed=0)
    with pytest.raises(CornerTilesError, match="empty"):
        region.points_in_region(pt, 2, 0, 1, 1, 0.1, seed=0)
    with pytest.raises(CornerTilesError, match="limit"):
        region.points_in_region(pt, 0, 0, 1000, 1000, 0.01, seed=0)
    with pytest.raises(CornerTilesError, match="colors"):
        region.points_in_region(pt, 0, 0, 1, 1, 0.1, seed=0, colors=3)
    with pytest.raises(CornerTilesError, match="finite"):
        region.points_in_region(pt, 0, 0, float("nan"), 1, 0.1, seed=0)


def _run_cli(argv):
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    region.add_region_parser(sub)
    args = ap.parse_args(["region", *argv])
    return args.func(args)


def test_cli_writes_csv_and_npy(tmp_path, pt):
    out = tmp_path / "p.npy"
    assert _run_cli(["--spacing", "0.2", "--region", "0", "0", "4", "3", "--seed", "7", "--out", str(out)]) == 0
    a = np.load(out)
    np.testing.assert_array_equal(a, region.points_in_region(pt, 0, 0, 4, 3, 0.2, seed=7))
    csv = tmp_path / "p.csv"
    _run_cli(["--spacing", "0.2", "--region", "0", "0", "4", "3", "--seed", "7", "--out", str(csv)])
    b = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(a, b)


def test_cli_density_image_and_errors(tmp_path, pt):
    from skimage import io as skio
    img = np.zeros((10, 10), np.uint8)
    img[:, :5] = 255
    png = tmp_path / "d.png"
    skio.imsave(png, img, check_contrast=False)
    out = tmp_path / "p.npy"
    _run_cli(["--spacing", "0.2", "--region", "0", "0", "4", "4", "--density", str(png), "--out", str(out)])
    a = np.load(out)
    assert len(a) > 0 and np.all(a[:, 0] < 2.0)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"this is not an image")
    with pytest.raises(FormatError, match="bad.png"):
        _run_cli(["--spacing", "0.2", "--region", "0", "0", "4", "4", "--density", str(bad), "--out", str(out)])
    with pytest.raises(FormatError, match="no such file"):
        _run_cli(["--spacing", "0.2", "--region", "0", "0", "4", "4", "--density", str(tmp_path / "x.png"),
                  "--out", str(out)])
    with pytest.raises(CornerTilesError, match="spacing"):
        _run_cli(["--spacing", "0", "--region", "0", "0", "4", "4", "--out", str(out)])
    with pytest.raises(CornerTilesError, match="empty"):
        _run_cli(["--spacing", "0.1", "--region", "0", "0", "0", "4", "--out", str(out)])
    with pytest.raises(CornerTilesError, match="limit"):
        _run_cli(["--spacing", "0.001", "--region", "0", "0", "100", "100", "--out", str(out)])
    with pytest.raises(CornerTilesError, match=".csv or .npy"):
        _run_cli(["--spacing", "0.1", "--region", "0", "0", "1", "1", "--out", str(tmp_path / "p.txt")])


def test_cli_through_python_m_core(tmp_path, pt, capsys):
    from core.cli import main
    out = tmp_path / "q.npy"
    assert main(["points", "region", "--spacing", "0.25", "--region", "-1", "-1", "3", "2",
                 "--seed", "4", "--mode", "stochastic", "--out", str(out)]) == 0
    np.testing.assert_array_equal(np.load(out), region.points_in_region(pt, -1, -1, 3, 2, 0.25, 4, "stochastic"))
    assert main(["points", "region", "--spacing", "-1", "--region", "0", "0", "1", "1", "--out", str(out)]) == 2
    assert "spacing must be positive" in capsys.readouterr().err
    assert main(["points", "region", "--spacing", "0.001", "--region", "0", "0", "100", "100",
                 "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
