# SPDX-License-Identifier: GPL-3.0-or-later
"""Local measures of corner tilings (core.tiling.measures, issue #12) on controlled inputs."""

import numpy as np
import pytest

from core.tiling.measures import (checkerboard_domains, checkerboard_mask, direction_stats, equal_fraction,
                                  iid_reference, local_report, periodic_regions, runs, small_offsets,
                                  tile_frequency_range)


def _checkerboard(n):
    j, i = np.mgrid[0:n, 0:n]
    return (i + j) % 2


def test_perfect_checkerboard_is_one_domain():
    k = _checkerboard(40)
    d = checkerboard_domains(k)
    assert d["checker_max"] == 39 * 39 and d["checker_fraction"] == 1.0
    # it is periodic at (1, 1), (1, -1), (2, 0), (0, 2) everywhere, never at (1, 0)
    per = periodic_regions(k)["offsets"]
    for off in ((1, 1), (1, -1), (2, 0), (0, 2), (3, 1)):
        assert per[off][0] == 1.0
    assert per[(1, 0)] == (0.0, 0) and per[(0, 1)] == (0.0, 0)


def test_checkerboard_mask_needs_two_colors_alternating():
    k = np.zeros((5, 5), int)
    assert not checkerboard_mask(k).any()  # one color: a cluster, not a checkerboard
    k[2, 2] = 1  # a 3x3 block with one odd point: no 2x2 checkerboard
    assert not checkerboard_mask(k).any()
    k = np.array([[0, 1], [1, 0]])
    assert checkerboard_mask(k).all()
    k = np.array([[0, 1], [2, 0]])  # diagonal equal, anti-diagonal not
    assert not checkerboard_mask(k).any()


def test_iid_colors_have_small_domains():
    rng = np.random.default_rng(3)
    for c in (2, 3, 4):
        k = rng.integers(0, c, (257, 257))
        d = checkerboard_domains(k)
        assert abs(d["checker_fraction"] - (c - 1) / c ** 3) < 0.01
        assert d["checker_max"] < 60
        r = periodic_regions(k)
        for frac, _ in r["offsets"].values():
            assert abs(frac - 1 / c) < 0.01
        assert r["periodic_max"] < 257 * 257 / 10


@pytest.mark.parametrize("period", [(3, 0), (0, 2), (1, 2), (2, -3)])
def test_periodic_function_is_flagged_at_its_offset(period):
    """c(p) = h(p mod lattice spanned by d): equal to itself at +d everywhere, random otherwise."""
    rng = np.random.default_rng(1)
    j, i = np.mgrid[0:120, 0:120]
    dx, dy = period
    # index of p along the classes of Z^2 / (Z d): project on a vector orthogonal to d and the position along d
    if dx == 0:
        key = i * 1000 + (j % dy)
    elif dy == 0:
        key = j * 1000 + (i % dx)
    else:
        # write p = t*d + q with q in a fundamental strip: step along d until column in [0, |dx|)
        t = np.floor_divide(i, dx)
        key = (j - t * dy) * 1000 + (i - t * dx)
    _, inv = np.unique(key, return_inverse=True)
    k = rng.integers(0, 3, inv.max() + 1)[inv.reshape(key.shape)]
    r = periodic_regions(k)
    d = period if period in r["offsets"] else (-dx, -dy)
    frac, biggest = r["offsets"][d]
    assert frac == 1.0 and biggest == (120 - abs(dx)) * (120 - abs(dy))
    assert r["periodic_worst_offset"] in (period, (-dx, -dy))
    others = [v[0] for o, v in r["offsets"].items() if o != d and (o[0] * 2, o[1] * 2) != d
              and (o[0] * 3, o[1] * 3) != d]
    assert max(others) < 0.45  # 1/3 plus noise elsewhere


def test_small_offsets_one_of_each_pair():
    offs = small_offsets(3)
    assert len(offs) == (7 * 7 - 1) // 2
    assert all((-dx, -dy) not in offs for dx, dy in offs)


def test_direction_stats_see_anisotropy():
    rng = np.random.default_rng(2)
    iid = direction_stats(rng.integers(0, 2, (300, 300)))
    assert iid["symmetry_spread"] < 0.02 and abs(iid["axis_diagonal"] - 1) < 0.03
    # rows of one color: equal at (1, 0) always, at (0, 1) by chance
    rows = np.repeat(rng.integers(0, 2, (300, 1)), 300, axis=1)
    st = direction_stats(rows)
    assert st["equal"][(1, 0)] == 1.0 and st["symmetry_spread"] > 0.4
    cb = direction_stats(_checkerboard(50))
    assert cb["axis_equal"] == 0.0 and cb["diagonal_equal"] == 1.0


def test_runs_directions():
    k = np.random.default_rng(4).integers(3, 9, (20, 20))  # background: short runs
    k[5, :] = 1  # a row of color 1
    np.fill_diagonal(k[8:, 2:], 2)  # a NE diagonal of color 2 (rows grow north)
    r = runs(k)
    assert r[(1, 0)][1] == 20 and r[(1, 1)][1] == 12
    assert r[(0, 1)][1] < 8 and r[(1, -1)][1] < 8
    cb = runs(_checkerboard(30))
    assert cb[(1, 0)] == (1.0, 1) and cb[(1, 1)][1] == 30 and cb[(1, -1)][1] == 30
    iid = runs(np.random.default_rng(0).integers(0, 2, (200, 200)))
    for mean, _ in iid.values():
        assert abs(mean - 2.0) < 0.1  # C / (C - 1)


def test_local_report_and_iid_reference():
    ref = iid_reference((129, 129), 3, seeds=(0, 1))
    assert abs(ref["equal_neighbour_fraction"] - 1 / 3) < 0.02
    rep = local_report(_checkerboard(129), 2)
    assert rep["checker_max"] == 128 * 128 and rep["cluster_max"] == 1
    assert rep["tile_periodic_max"] >= 127 * 126
    assert equal_fraction(_checkerboard(9), (2, 0)) == 1.0


def test_tile_frequency_range():
    lo, hi = tile_frequency_range(np.random.default_rng(0).integers(0, 2, (300, 300)), 2)
    assert 0.9 < lo <= 1 <= hi < 1.1
    lo, hi = tile_frequency_range(_checkerboard(20), 2)  # only the two checkerboard tiles
    assert lo == 0 and abs(hi - 8) < 0.05  # each of the two tiles on half the cells: 8x uniform
