# SPDX-License-Identifier: GPL-3.0-or-later
"""The locally updated toroidal Delaunay triangulation (core/points/torus_dt.py) and the FPO engine on it."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.errors import CornerTilesError
from core.points.fpo import fpo
from core.points.measures import d_max, measure
from core.points.torus_dt import TorusTriangulation, wrap


def _fresh(tri):
    """The triangles of a from-scratch (scipy) triangulation of the current vertices, as id triples."""
    ids = np.flatnonzero(tri.VT >= 0)
    ref = TorusTriangulation(tri.P[ids])
    return {tuple(sorted(ids[list(t)])) for t in ref.T.tolist()}


def _live_sets(tri):
    return {tuple(sorted(t)) for t in tri.T[tri.T[:, 0] >= 0].tolist()}


def _adjacency(tri):
    a, b, _ = tri.edges()
    nb = [set() for _ in range(tri.n)]
    for u, v in zip(a.tolist(), b.tolist()):
        nb[u].add(v)
        nb[v].add(u)
    return nb


@pytest.mark.parametrize("hops", [1, 2])
def test_batched_updates_equal_a_fresh_triangulation(hops):
    rng = np.random.default_rng(hops)
    n = 600
    tri = TorusTriangulation(rng.random((n, 2)))
    assert _live_sets(tri) == _fresh(tri)
    for r in range(12):
        S = tri.independent(rng.permutation(n)[:150], hops=hops)
        nb = _adjacency(tri)
        for p in S.tolist():  # no two chosen vertices within `hops` edges
            ring = set(nb[p]) | (set().union(*(nb[q] for q in nb[p])) if hops == 2 else set())
            assert not (ring - {p}) & set(S.tolist())
        removed, info = tri.remove(S)
        assert len(removed) == len(S)  # random points: no doubtful hole
        assert len(tri.free) == 2 * len(removed)
        # after the removal: a valid Delaunay triangulation of the remaining points
        tri.check()
        assert _live_sets(tri) == _fresh(tri)
        np.testing.assert_allclose(info["own"], [
            np.sqrt((wrap(tri.P[np.array(sorted(nb[p]))] - info["old"][i]) ** 2).sum(1)).min()
            for i, p in enumerate(removed.tolist())])
        # re-insert at new random places, in passes (conflicting cavities wait)
        pending, xy = removed, rng.random((len(removed), 2))
        while len(pending):
            alive = np.flatnonzero(tri.VT >= 0)
            near = alive[cKDTree(tri.P[alive], boxsize=1.0).query(xy)[1]]
            acc = tri.insert(xy, tri.locate(xy, tri.VT[near]), pending)
            assert acc.any()
            pending, xy = pending[~acc], xy[~acc]
        assert len(tri.free) == 0
        tri.check()
        assert _live_sets(tri) == _fresh(tri), r


def test_insert_refuses_points_closer_than_min_dist():
    rng = np.random.default_rng(5)
    tri = TorusTriangulation(rng.random((300, 2)))
    removed, info = tri.remove(tri.independent(np.arange(5)))
    nn = tri.nearest_distances()
    target = tri.P[np.flatnonzero(tri.VT >= 0)[0]] + 1e-4  # right next to a vertex
    seed = tri.locate(target[None], np.array([0]))
    acc = tri.insert(target[None], seed, removed[:1], min_dist=1e-3)
    assert not acc.any()
    acc = tri.insert(target[None], seed, removed[:1], min_dist=0.0)
    assert acc.all()
    assert tri.nearest_distances()[removed[0]] == pytest.approx(np.sqrt(2) * 1e-4, rel=1e-6)
    assert nn.min() > 0


def test_cocircular_points_stay_a_valid_delaunay_triangulation():
    # a slightly jittered square grid: every quad is (almost) cocircular, the worst case for ears
    g = (np.stack(np.meshgrid(np.arange(24), np.arange(24)), -1).reshape(-1, 2) + 0.5) / 24
    rng = np.random.default_rng(0)
    tri = TorusTriangulation(g + rng.normal(0, 1e-9, g.shape))
    for _ in range(5):
        removed, info = tri.remove(tri.independent(rng.permutation(len(g))[:200]))
        assert len(removed)
        tri.check()
        acc = tri.insert(info["old"], tri.locate(info["old"], tri.VT[info["near"]]), removed)
        while not acc.all():
            removed, old, near = removed[~acc], info["old"][~acc], info["near"][~acc]
            info = {"old": old, "near": near}
            acc = tri.insert(old, tri.locate(old, tri.VT[near]), removed)
        tri.check()
    # empty circles: no vertex inside any circumcircle (beyond rounding)
    d = wrap(tri.P[None, :, :] - tri.C[:, None, :])
    inside = np.sqrt((d ** 2).sum(-1)) < tri.R[:, None] * (1 - 1e-7)
    assert not inside.any()


def test_too_sparse_or_degenerate_sets_are_refused():
    with pytest.raises(CornerTilesError, match="at least 16"):
        TorusTriangulation(np.random.default_rng(0).random((10, 2)))
    with pytest.raises(CornerTilesError, match="radius >= 1/4|degenerate"):
        TorusTriangulation(np.vstack([np.random.default_rng(0).random((20, 2)) * 0.1]))
    # FPO falls back to the kNN engine for such sets, and says so
    _, info = fpo(np.random.default_rng(1).random((12, 2)), max_iterations=2)
    assert info["engine"] == "knn"
    # an exact grid (four points on every circle): the message names the cause, auto falls back
    g = (np.stack(np.meshgrid(np.arange(12), np.arange(12)), -1).reshape(-1, 2) + 0.5) / 12
    with pytest.raises(CornerTilesError, match="one circle"):
        fpo(g, engine="dynamic", max_iterations=2)
    assert fpo(g, max_iterations=2)[1]["engine"] == "knn"
    with pytest.raises(CornerTilesError, match="torus only"):
        fpo(np.random.default_rng(1).random((100, 2)), torus=False, engine="dynamic")


def test_dynamic_fpo_reaches_the_reference_quality():
    n = 1024
    pts, info = fpo(np.random.default_rng(1000 * n).random((n, 2)), seed=0, max_iterations=300)
    assert info["engine"] == "dynamic"
    assert info["stopped"] == "target"
    m = measure(pts)  # measured independently (KD-tree), not from the triangulation
    assert m["delta_min"] >= 0.925
    assert m["delta_avg"] >= 0.93
    assert m["delta_min"] == pytest.approx(info["delta_min"])
    hist = np.array(info["history"])
    assert np.all(np.diff(hist[:, 0]) >= -1e-12)  # δX never decreases
    assert info["floor_breaks"] == 0
    # a uniform random set is far from it
    assert measure(np.random.default_rng(0).random((n, 2)))["delta_avg"] < 0.5
    assert np.all((pts >= 0) & (pts < 1))
    assert d_max(n) == pytest.approx(info["d_max"])


@pytest.mark.parametrize("n, margin", [(300, None), (2000, None), (300, 0.002)])
def test_the_band_of_copies_gives_the_triangles_of_all_copies(n, margin):
    # the triangulation is built from the copies in a band around the square (widened until every
    # kept circumcircle lies inside it); it must be exactly the one of all eight copies
    from core.points.torus_dt import _periodic_triangles

    pts = np.random.default_rng(n).random((n, 2))
    band, _ = _periodic_triangles(pts, margin=margin)
    full, _ = _periodic_triangles(pts, margin=1.0)
    assert len(band) == 2 * n
    assert np.array_equal(band, full)
    assert (band[:, 0] < band[:, 1]).all() and (band[:, 0] < band[:, 2]).all()  # lowest id first
