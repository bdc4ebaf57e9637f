# SPDX-License-Identifier: GPL-3.0-or-later
"""Farthest-point optimisation: quality, monotonicity, fixed points and allowed regions."""

import numpy as np
import pytest

from core.errors import CornerTilesError
from core.points.fpo import fpo
from core.points.measures import measure, nearest_distances


def test_fpo_reaches_high_mindist_on_torus():
    pts = np.random.default_rng(0).random((256, 2))
    out, info = fpo(pts, target=0.9, max_iterations=150, seed=1)
    m = measure(out)
    assert out.shape == (256, 2)
    assert np.all((out >= 0) & (out < 1))
    assert m["delta_min"] >= 0.9
    assert m["delta_avg"] >= 0.9
    assert info["stopped"] == "target"
    assert info["delta_min"] == pytest.approx(m["delta_min"])
    assert m["psi6_psa"] < 0.6  # blue noise, not a lattice


def test_fpo_mindist_never_decreases_and_is_deterministic():
    pts = np.random.default_rng(5).random((200, 2))
    seen = []
    out, info = fpo(pts, target=2.0, max_iterations=12, seed=3, progress=seen.append)
    hist = [h[0] for h in info["history"]]
    assert len(hist) == info["iterations"] > 1
    assert all(b >= a for a, b in zip(hist, hist[1:]))
    assert hist[0] >= measure(pts)["delta_min"]
    assert seen[-1] == 1.0 and all(0 <= f <= 1 for f in seen)
    again, _ = fpo(pts, target=2.0, max_iterations=12, seed=3)
    np.testing.assert_array_equal(out, again)


@pytest.mark.parametrize("torus", [True, False])
def test_fpo_fixed_points_and_allowed_region(torus):
    rng = np.random.default_rng(2)
    fixed, _ = fpo(rng.random((300, 2)), target=0.85, max_iterations=40)
    inside = np.all((fixed > 0.3) & (fixed < 0.7), axis=1)
    fixed = fixed[~inside]
    mov = rng.uniform(0.3, 0.7, (int(inside.sum()), 2))

    def allowed(c):
        return np.all((c > 0.3) & (c < 0.7), axis=1)

    before = np.vstack([mov, fixed])
    fixed_arg = fixed.copy()
    out, info = fpo(mov, fixed=fixed_arg, allowed=allowed, torus=torus, target=0.85,
                    max_iterations=30)
    np.testing.assert_array_equal(fixed_arg, fixed)  # never moved (nor written to)
    moved = np.any(out != mov, axis=1)
    assert moved.mean() > 0.5
    assert allowed(out[moved]).all()
    # the fixed points are not returned and did not move: distances to them grew for moved points
    both = np.vstack([out, fixed])
    nn_after = nearest_distances(both, torus=torus)[: len(out)]
    nn_before = nearest_distances(before, torus=torus)[: len(out)]
    assert nn_after.min() >= nn_before.min()
    assert info["delta_min"] > measure(before)["delta_min"] if torus else True
    assert info["delta_avg"] > 0.85


def test_fpo_bad_arguments():
    with pytest.raises(CornerTilesError, match="at least 4"):
        fpo(np.zeros((2, 2)))
    with pytest.raises(CornerTilesError, match="mode"):
        fpo(np.random.default_rng(0).random((10, 2)), mode="fast")
    with pytest.raises(CornerTilesError, match="shape"):
        fpo(np.zeros((10, 3)))


# ---- progressive ranks: tests/test_points_progressive.py ------------------------------------
from core.points.progressive import prefix_quality  # noqa: E402


# ---- CLI: optimize --------------------------------------------------------------------------
from core.cli import main  # noqa: E402
from core.points.cli import load_points  # noqa: E402


def test_cli_optimize_round_trip(tmp_path, capsys):
    out = tmp_path / "fpo.txt"
    assert main(["points", "optimize", "--method", "fpo", "--n", "128", "--seed", "4",
                 "--out", str(out)]) == 0
    pts = load_points(str(out))
    assert pts.shape == (128, 2)
    assert np.all((pts >= 0) & (pts < 1))
    m = measure(pts)
    assert m["delta_min"] >= 0.9
    # file is in rank order: its first quarter is well spaced
    assert prefix_quality(pts, np.arange(128), fractions=(0.25,))[0.25]["delta_min"] > 0.5
    assert "delta_X" in capsys.readouterr().out
    out2 = tmp_path / "ccvt.txt"
    assert main(["points", "optimize", "--method", "ccvt", "--n", "64", "--seed", "1",
                 "--points-per-site", "32", "--out", str(out2)]) == 0
    assert load_points(str(out2)).shape == (64, 2)


@pytest.mark.parametrize("argv,msg", [
    (["--method", "lloyd", "--n", "10"], "unknown method 'lloyd'"),
    (["--method", "fpo", "--n", "1"], "--n must be at least"),
    (["--method", "fpo", "--n", "10", "--seed", "-1"], "--seed"),
])
def test_cli_optimize_errors(tmp_path, capsys, argv, msg):
    assert main(["points", "optimize", *argv, "--out", str(tmp_path / "x.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and msg in err[0]
    assert not (tmp_path / "x.txt").exists()


def test_cli_optimize_missing_folder(tmp_path, capsys):
    assert main(["points", "optimize", "--method", "fpo", "--n", "16",
                 "--out", str(tmp_path / "no" / "x.txt")]) == 2
    assert "does not exist" in capsys.readouterr().err


# ---- degenerate input and bad callables -------------------------------------------------------
@pytest.mark.parametrize("kind", ["identical", "line"])
def test_fpo_degenerate_sets_on_torus_are_optimised(kind):
    # 200 identical or collinear points: the dynamic engine refuses them, the kNN fallback's global
    # circles come from a clipped set of periodic copies that is itself degenerate
    n = 200
    if kind == "identical":
        pts = np.full((n, 2), 0.3)
    else:
        pts = np.stack([np.random.default_rng(0).random(n), np.full(n, 0.5)], axis=1)
    out, info = fpo(pts, seed=1, max_iterations=20)
    hist = [h[0] for h in info["history"]]
    assert all(b >= a for a, b in zip(hist, hist[1:]))
    assert np.all((out >= 0) & (out < 1))
    assert info["delta_min"] > 0.5  # the duplicates were pulled apart


@pytest.mark.parametrize("kind", ["identical", "line"])
def test_fpo_degenerate_sets_in_the_plane_raise_a_clear_error(kind):
    n = 40
    pts = np.full((n, 2), 0.3) if kind == "identical" else np.stack([np.linspace(0.1, 0.9, n), np.full(n, 0.5)], 1)
    with pytest.raises(CornerTilesError, match="one line"):
        fpo(pts, torus=False, max_iterations=3)


@pytest.mark.parametrize("engine", ["dynamic", "knn"])
@pytest.mark.parametrize("mode", ["global", "local"])
def test_fpo_allowed_returning_the_wrong_shape_is_a_clear_error(engine, mode):
    pts = np.random.default_rng(2).random((64, 2))
    with pytest.raises(CornerTilesError, match="one boolean per position"):
        fpo(pts, allowed=lambda c: True, engine=engine, mode=mode, max_iterations=3)


@pytest.mark.parametrize("seed", [-1, 1.5, "x"])
def test_fpo_bad_seed_is_a_clear_error(seed):
    with pytest.raises(CornerTilesError, match="seed"):
        fpo(np.random.default_rng(0).random((32, 2)), seed=seed)


@pytest.mark.parametrize("it", ["3", float("nan"), -1, True])
def test_fpo_bad_max_iterations_is_a_clear_error(it):
    with pytest.raises(CornerTilesError, match="max_iterations"):
        fpo(np.random.default_rng(0).random((32, 2)), max_iterations=it)


def test_fpo_allowed_that_is_not_callable_is_a_clear_error():
    with pytest.raises(CornerTilesError, match="callable"):
        fpo(np.random.default_rng(0).random((64, 2)), allowed=np.ones(64, bool), max_iterations=2)


def test_fpo_dynamic_with_fixed_points_never_lowers_mindist_even_by_rounding():
    # a movable point held between fixed points goes back to "the same" empty circle every
    # iteration; moving it for a gain within rounding put it 1 ulp closer (δX 0.8999335579937106
    # -> ...104 at iteration 5)
    r = np.random.default_rng(9088)
    n = int(r.integers(20, 120))
    fixed = r.random((int(r.integers(20, 100)), 2))
    out, info = fpo(r.random((n, 2)), fixed=fixed, seed=88, max_iterations=40, target=2.0,
                    engine="dynamic", mode="global")
    hist = [h[0] for h in info["history"]]
    assert len(hist) > 5
    assert all(b >= a for a, b in zip(hist, hist[1:]))
