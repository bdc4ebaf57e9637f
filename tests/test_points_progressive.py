# SPDX-License-Identifier: GPL-3.0-or-later
"""Progressive ranks: nested level sets and their spacing, on FPO sets and on the thinned point tiles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.points import progressive as pg
from core.points import region, tiled
from core.points.fpo import fpo
from core.points.measures import d_max, nearest_distances
from core.points.progressive import (LEVELS, nested_levels, prefix_quality, progressive_order,
                                     progressive_rank)


@pytest.fixture(scope="module")
def fpo_set():
    pts, info = fpo(np.random.default_rng(1).random((1024, 2)), seed=0)
    assert info["delta_min"] >= 0.9
    return pts


def test_nested_ranks_are_a_permutation_in_level_blocks(fpo_set):
    ranks = progressive_rank(fpo_set)
    assert sorted(ranks.tolist()) == list(range(1024))
    lv = nested_levels(fpo_set)
    assert np.bincount(lv).tolist() == [128, 128, 256, 512]
    # the rank order runs through the levels in turn: rank < round(f n) is exactly level <= f's
    assert np.all(np.diff(lv[np.argsort(ranks)]) >= 0)
    np.testing.assert_array_equal(progressive_rank(fpo_set), ranks)  # deterministic


def test_nested_prefixes_are_well_spaced(fpo_set):
    q = prefix_quality(fpo_set, progressive_rank(fpo_set), (0.125, 0.25, 0.5))
    g = prefix_quality(fpo_set, progressive_rank(fpo_set, method="greedy"), (0.125, 0.25, 0.5))
    # measured on three 1024-point FPO sets: 1/4 prefix δX 0.731-0.743, δ̄X 0.837-0.842, against
    # 0.595-0.631 / 0.80-0.81 for the farthest-point order
    assert q[0.25]["delta_min"] >= 0.69 and q[0.25]["delta_avg"] >= 0.81, q
    assert q[0.25]["delta_min"] >= g[0.25]["delta_min"] + 0.05, (q, g)
    # 1/2: 0.659 / 0.727-0.730 (a half subset keeps original nearest-neighbour pairs)
    assert q[0.5]["delta_min"] >= 0.64 and q[0.5]["delta_avg"] >= 0.71, q
    # 1/8 (nested inside the well spaced 1/4): 0.653-0.655 / 0.737-0.756
    assert q[0.125]["delta_min"] >= 0.62 and q[0.125]["delta_avg"] >= 0.72, q
    # the swap passes raise the spacing on average (measured 1/4 δ̄X 0.79 without them)
    nr = prefix_quality(fpo_set, progressive_rank(fpo_set, refine=False), (0.25,))[0.25]
    assert q[0.25]["delta_avg"] >= nr["delta_avg"] + 0.02, (q, nr)
    # every prefix in between (steps of n/32) stays spaced; measured minimum 0.555 (just above 1/4)
    r = progressive_rank(fpo_set)
    for k in range(128, 1024, 32):
        assert nearest_distances(fpo_set[r < k]).min() / d_max(k) >= 0.5, k


def test_farthest_point_order_and_small_sets():
    pts = np.random.default_rng(3).random((60, 2))
    order = progressive_order(pts, torus=False)
    taken = [order[0]]
    for nxt in order[1:6]:
        d = np.linalg.norm(pts[:, None] - pts[taken][None], axis=-1).min(axis=1)
        d[taken] = -1
        assert nxt == int(np.argmax(d))
        taken.append(nxt)
    np.testing.assert_array_equal(np.argsort(progressive_rank(pts, method="greedy")), progressive_order(pts))
    for n in (4, 9, 15, 16, 40):
        r = progressive_rank(np.random.default_rng(n).random((n, 2)))
        assert sorted(r.tolist()) == list(range(n))


def test_swap_refine_keeps_min_and_raises_average(fpo_set):
    n, k = len(fpo_set), 256
    start = np.zeros(n, bool)
    start[progressive_order(fpo_set)[:k]] = True
    out = pg._swap_refine(fpo_set, start, np.zeros(n, bool), np.ones(n, bool), d_max(k), True,
                          np.zeros(n, np.intp), np.full(n, np.inf))
    assert out.sum() == k
    before, after = nearest_distances(fpo_set[start]), nearest_distances(fpo_set[out])
    assert after.min() >= before.min() - 1e-12
    assert after.mean() > before.mean() + 0.01 * d_max(k)


def test_independent_set_is_independent_and_maximal():
    p = np.random.default_rng(4).random((400, 2))
    pr = cKDTree(p).query_pairs(0.06, output_type="ndarray")
    ch = pg._independent_set(400, pr[:, 0], pr[:, 1], np.random.default_rng(0).random(400))
    a, b = pr[:, 0], pr[:, 1]
    assert not np.any(ch[a] & ch[b])
    covered = ch.copy()
    covered[b[ch[a]]] = True
    covered[a[ch[b]]] = True
    assert covered.all()


def test_fixed_neighbours_and_groups():
    rng = np.random.default_rng(5)
    own = rng.random((200, 2))
    # fixed points right next to own points 0 and 1: rank 0 (present at every level) and 0.4
    # (present from 0.4 on; judged at that denser scale, so point 1 cannot take a rank below 1/4)
    fixed = own[:2] + [0.004, 0.0]
    group = (own[:, 0] < 0.3).astype(np.intp)
    lv = nested_levels(own, torus=False, seed=1, fixed=fixed, fixed_rank=np.array([0.0, 0.4]), group=group)
    assert lv[0] == 3 and lv[1] >= 2
    for g in (0, 1):
        m = int((group == g).sum())
        for k, f in enumerate(LEVELS[:3]):
            assert int(np.sum((lv <= k) & (group == g))) == round(f * m)


def _open_mindist(p, box, spacing):
    d, _ = cKDTree(p[:, :2]).query(p[:, :2], k=2)
    m = 2 * spacing
    inner = ((p[:, 0] >= box[0] + m) & (p[:, 0] < box[2] - m) & (p[:, 1] >= box[1] + m) & (p[:, 1] < box[3] - m))
    nn = d[inner, 1] / spacing
    return nn.min(), nn.mean()


@pytest.mark.parametrize("rho,floor,floor_avg", [(0.5, 0.59, 0.70), (0.25, 0.60, 0.76), (0.125, 0.55, 0.69)])
def test_thinned_region_query_is_well_spaced(rho, floor, floor_avg):
    """Region query of the bundled C = 2 FPO set at a constant density (what the scatter does).

    Measured (20x20 world units, spacing 0.1, seeds 2, 3, 7): ρ = 0.5 0.629 / 0.717, ρ = 0.25
    0.647 / 0.790, ρ = 0.125 0.598 / 0.720; the previous (farthest-point) ranks on the same
    positions: 0.629 / 0.705, 0.455 / 0.752, 0.505 / 0.737 (16x16 tiling, bench/pointtiles.py).
    """
    pt = tiled.load_bundled(2, "fpo")
    box = (0.0, 0.0, 20.0, 20.0)
    kept = region.points_in_region(pt, *box, 0.1, seed=2, density=lambda x, y: np.full_like(x, rho))
    dx, dxa = _open_mindist(kept, box, 0.1 / math.sqrt(rho))
    assert dx >= floor and dxa >= floor_avg, (rho, dx, dxa)
