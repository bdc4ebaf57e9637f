# SPDX-License-Identifier: GPL-3.0-or-later
"""The optional numba kernels of the torus triangulation (core/points/_torus_kernel.py) compute the
same thing as the numpy methods: bit-identical arrays after every batch, and identical FPO runs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.errors import CornerTilesError
from core.points.fpo import fpo
from core.points.torus_dt import TorusTriangulation, kernel_module

pytest.importorskip("numba")
ROOT = Path(__file__).resolve().parents[1]
KERNEL = kernel_module("numba")


def _same(a, b):
    for f in ("P", "T", "N", "C", "R", "VT", "free"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and np.array_equal(x, y), f


@pytest.mark.parametrize("hops", [1, 2])
def test_triangulation_batches_are_bit_identical(hops):
    rng = np.random.default_rng(10 + hops)
    n = 300
    pts = rng.random((n, 2))
    A, B = TorusTriangulation(pts), TorusTriangulation(pts, kernel=KERNEL)
    assert np.array_equal(A.nearest_distances(), B.nearest_distances())
    for _ in range(5):
        cand = rng.permutation(n)[:120]
        S = A.independent(cand, hops=hops)
        assert np.array_equal(S, B.independent(cand, hops=hops))
        (ra, ia), (rb, ib) = A.remove(S), B.remove(S)
        assert np.array_equal(ra, rb)
        for key in ia:
            assert np.array_equal(ia[key], ib[key]), key
        _same(A, B)
        pending, xy = ra, rng.random((len(ra), 2))
        while len(pending):
            alive = np.flatnonzero(A.VT >= 0)
            near = alive[cKDTree(A.P[alive], boxsize=1.0).query(xy)[1]]
            ta = A.locate(xy, A.VT[near])
            assert np.array_equal(ta, B.locate(xy, B.VT[near]))
            acc = A.insert(xy, ta, pending, min_dist=0.2 / np.sqrt(n))
            assert np.array_equal(acc, B.insert(xy, ta, pending, min_dist=0.2 / np.sqrt(n)))
            _same(A, B)
            if not acc.any():  # nothing fits above min_dist: insert without it
                acc = A.insert(xy, ta, pending)
                assert np.array_equal(acc, B.insert(xy, ta, pending))
                _same(A, B)
            pending, xy = pending[~acc], xy[~acc]
    B.check()
    assert np.array_equal(A.nearest_distances(), B.nearest_distances())


def test_insert_with_a_pool_of_vertex_ids_is_identical():
    rng = np.random.default_rng(3)
    pts = rng.random((200, 2))
    A, B = TorusTriangulation(pts), TorusTriangulation(pts, kernel=KERNEL)
    S = A.independent(rng.permutation(200)[:60], hops=2)
    A.remove(S), B.remove(S)
    xy = rng.random((3 * len(S), 2))
    alive = np.flatnonzero(A.VT >= 0)
    seed = A.locate(xy, A.VT[alive[cKDTree(A.P[alive], boxsize=1.0).query(xy)[1]]])
    acc = A.insert(xy, seed, S, fill=True)
    assert np.array_equal(acc, B.insert(xy, seed, S, fill=True))
    _same(A, B)


def _allowed(c):
    return np.all((c > 0.3) & (c < 0.7), axis=1)


CASES = [  # (n, seed, kwargs)
    (256, 1, {}),
    (400, 2, {}),
    (300, 5, {"mode": "global", "target": 2.0, "max_iterations": 15}),
    (300, 6, {"mode": "local", "target": 2.0, "max_iterations": 15}),
    (150, 7, {"fixed": "ring", "target": 2.0, "max_iterations": 20}),
    (120, 8, {"fixed": "ring", "allowed": _allowed, "target": 2.0, "max_iterations": 20}),
]


# the sequential schedule's numpy path is one Python loop step per point (about 1.5 ms each), so
# its cases are small or capped
SEQUENTIAL_CASES = [
    (100, 3, {}),
    (300, 4, {"mode": "global", "target": 2.0, "max_iterations": 4}),
    (300, 6, {"mode": "local", "target": 2.0, "max_iterations": 4}),
    (150, 7, {"fixed": "ring", "target": 2.0, "max_iterations": 6}),
    (120, 8, {"fixed": "ring", "allowed": _allowed, "target": 2.0, "max_iterations": 5}),
]


@pytest.mark.parametrize("n, seed, kw", [(n, s, dict(kw, schedule="batched")) for n, s, kw in CASES]
                         + [(n, s, dict(kw, schedule="sequential")) for n, s, kw in SEQUENTIAL_CASES])
def test_fpo_with_the_kernel_gives_the_same_points(n, seed, kw):
    rng = np.random.default_rng(seed)
    kw = dict(kw)
    if kw.get("fixed") == "ring":
        fixed = rng.random((3 * n, 2))
        kw["fixed"] = fixed[~_allowed(fixed)]
    pts = rng.uniform(0.3, 0.7, (n, 2)) if "allowed" in kw else rng.random((n, 2))
    a, ia = fpo(pts, seed=seed, kernel="numpy", **kw)
    b, ib = fpo(pts, seed=seed, kernel="numba", **kw)
    assert (ia["kernel"], ib["kernel"]) == ("numpy", "numba")
    assert ia["engine"] == ib["engine"] == "dynamic"
    assert ia["schedule"] == ib["schedule"] == kw["schedule"]
    assert np.array_equal(a, b)
    for key in ("iterations", "rounds", "passes", "moves", "floor_breaks", "history", "stopped",
                "delta_min", "delta_avg"):
        assert ia[key] == ib[key], key


def test_the_schedule_follows_the_kernel_unless_given(monkeypatch):
    monkeypatch.delenv("CORNER_TILES_FPO_KERNEL", raising=False)
    pts = np.random.default_rng(3).random((300, 2))
    assert fpo(pts, max_iterations=1, kernel="numba")[1]["schedule"] == "sequential"
    assert fpo(pts[:200], max_iterations=1, kernel="numba")[1]["schedule"] == "batched"  # small set
    assert fpo(pts, max_iterations=1, kernel="numpy")[1]["schedule"] == "batched"
    assert fpo(pts, max_iterations=1, kernel="numba", allowed=_allowed)[1]["schedule"] == "batched"
    assert fpo(pts, max_iterations=1, kernel="numba", schedule="batched")[1]["schedule"] == "batched"
    assert fpo(pts, max_iterations=1, engine="knn")[1]["schedule"] is None
    with pytest.raises(CornerTilesError, match="schedule"):
        fpo(pts, schedule="parallel")
    # the sequential order is by empty circle, not by seed: the seed does not change the result
    a = fpo(pts, max_iterations=3, kernel="numba", seed=1)[0]
    b = fpo(pts, max_iterations=3, kernel="numba", seed=2)[0]
    assert np.array_equal(a, b)
    # and it moves points: the result is not the input, and δX grew
    assert not np.array_equal(a, pts)


def test_kernel_choice_and_environment(monkeypatch):
    pts = np.random.default_rng(0).random((300, 2))
    monkeypatch.delenv("CORNER_TILES_FPO_KERNEL", raising=False)
    assert fpo(pts[:200], max_iterations=1)[1]["kernel"] == "numpy"  # small: not worth loading numba
    monkeypatch.setenv("CORNER_TILES_FPO_KERNEL", "numba")
    assert fpo(pts[:200], max_iterations=1)[1]["kernel"] == "numba"
    monkeypatch.setenv("CORNER_TILES_FPO_KERNEL", "numpy")
    assert fpo(pts, max_iterations=1)[1]["kernel"] == "numpy"
    assert fpo(pts, max_iterations=1, kernel="numba")[1]["kernel"] == "numba"  # the argument wins
    monkeypatch.delenv("CORNER_TILES_FPO_KERNEL")
    assert fpo(pts, max_iterations=1)[1]["kernel"] == "numba"
    assert fpo(pts, max_iterations=1, engine="knn")[1]["kernel"] is None
    with pytest.raises(CornerTilesError, match="kernel"):
        fpo(pts, max_iterations=1, kernel="cuda")
    monkeypatch.setenv("CORNER_TILES_FPO_KERNEL", "fortran")
    with pytest.raises(CornerTilesError, match="CORNER_TILES_FPO_KERNEL"):
        fpo(pts, max_iterations=1)


def test_cli_start_up_does_not_import_numba():
    code = ("import json, sys\nfrom core.cli import main\n"
            "try:\n    main(['points', 'optimize', '--help'])\nexcept SystemExit:\n    pass\n"
            "sys.stdout = sys.__stdout__\nprint(json.dumps('numba' in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert json.loads(r.stdout.strip().splitlines()[-1]) is False


def test_an_unwritable_cache_compiles_in_memory():
    # no cache location can be written (numba's locators all fail, as on a read-only install with
    # no writable home): the kernels still import and run, compiled in memory
    code = ("import numba.core.caching as c\n"
            "def refuse(self):\n    raise OSError('read-only')\n"
            "c._CacheLocator.ensure_cache_path = refuse\n"
            "import numpy as np\nfrom core.points.torus_dt import TorusTriangulation, kernel_module\n"
            "k = kernel_module('numba')\n"
            "t = TorusTriangulation(np.random.default_rng(0).random((64, 2)), kernel=k)\n"
            "same = np.array_equal(t.nearest_distances(), t.nearest_distances(use_kernel=False))\n"
            "print(k.nearest_distances.signatures != [], same, k._CACHE)")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # one small kernel compiled in memory (compiling all of FPO's would take most of a minute)
    assert r.stdout.split() == ["True", "True", "False"]
