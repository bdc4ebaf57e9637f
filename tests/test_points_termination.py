# SPDX-License-Identifier: GPL-3.0-or-later
"""What ends an optimisation (issue #18): the target by default, a cap only when one is given (and
then the CLI says so and exits with EXIT_CAPPED); and `points region --density-extent`, under which a
sub-region query is exactly the matching part of a larger query."""

from __future__ import annotations

import numpy as np
import pytest

from core.cli import main
from core.points.ccvt import ccvt
from core.points.cli import EXIT_CAPPED, load_points
from core.points.fpo import fpo
from core.points.measures import measure


def test_fpo_without_a_cap_runs_to_its_target():
    init = np.random.default_rng(7).random((200, 2))
    out, info = fpo(init, seed=7)
    assert info["stopped"] == "target"
    assert info["iterations"] > 10  # more than a handful: 200 iterations used to be the default cap
    m = measure(out)
    assert m["delta_min"] >= 0.925 and m["delta_avg"] > 0.92


def test_fpo_cap_below_the_target_says_so():
    init = np.random.default_rng(7).random((200, 2))
    out, info = fpo(init, seed=7, max_iterations=4)
    assert info["stopped"] == "max_iterations" and info["iterations"] == 4
    assert measure(out)["delta_min"] < 0.925


def test_ccvt_without_a_cap_ends_at_its_tolerance():
    init = np.random.default_rng(3).random((96, 2))
    out, info = ccvt(init, seed=3, points_per_site=48)
    assert info["stopped"] in ("tolerance", "stable")
    assert info["swaps"][-1] <= 3e-4 * 96 * 48
    assert measure(out)["delta_avg"] > 0.8
    _, capped = ccvt(init, seed=3, points_per_site=48, max_iterations=2)
    assert capped["stopped"] == "max_iterations"


def test_cli_cap_that_stops_early_exits_capped(tmp_path, capsys):
    out = tmp_path / "fpo.txt"
    rc = main(["points", "optimize", "--method", "fpo", "--n", "128", "--iterations", "2",
               "--out", str(out)])
    err = capsys.readouterr()
    assert rc == EXIT_CAPPED == 3
    assert "--iterations 2" in err.err and "(max_iterations)" in err.out
    assert len(load_points(str(out))) == 128  # the points are still written


def test_cli_default_run_reaches_the_target(tmp_path, capsys):
    out = tmp_path / "fpo.npy"
    assert main(["points", "optimize", "--method", "fpo", "--n", "128", "--seed", "5", "--out", str(out)]) == 0
    assert "(target)" in capsys.readouterr().out
    assert measure(np.load(out))["delta_min"] >= 0.925


def _density_png(path):
    from PIL import Image

    h, w = 48, 64
    yy, xx = np.mgrid[0:h, 0:w]
    img = (255 * (0.15 + 0.85 * ((xx / (w - 1)) * 0.7 + (yy / (h - 1)) * 0.3))).astype(np.uint8)
    Image.fromarray(img, mode="L").save(path)


def _region(tmp_path, name, rect, extra):
    out = tmp_path / f"{name}.npy"
    assert main(["points", "region", "--spacing", "1", "--region", *map(str, rect), "--seed", "4",
                 *extra, "--out", str(out)]) == 0
    return np.load(out)


def test_region_density_extent_sub_query_is_the_subset_of_the_larger_query(tmp_path, capsys):
    img = tmp_path / "density.png"
    _density_png(img)
    world = ("0", "0", "48", "36")
    dens = ["--density", str(img), "--density-extent", *world]
    big = _region(tmp_path, "big", (0, 0, 48, 36), dens)
    x0, y0, x1, y1 = 10.0, 4.5, 29.0, 30.0
    sub = _region(tmp_path, "sub", (x0, y0, x1, y1), dens)
    inside = (big[:, 0] >= x0) & (big[:, 0] < x1) & (big[:, 1] >= y0) & (big[:, 1] < y1)
    assert 0.2 * len(big) < len(sub) < len(big)
    key = lambda a: a[np.lexsort((a[:, 1], a[:, 0]))]  # noqa: E731 (same rows, compared in one order)
    np.testing.assert_array_equal(key(sub), key(big[inside]))
    # the density really thins (the image is not all white) ...
    full = _region(tmp_path, "full", (x0, y0, x1, y1), [])
    assert len(sub) < 0.9 * len(full)
    # ... and without the extent the image is stretched over the sub-rectangle instead
    own = _region(tmp_path, "own", (x0, y0, x1, y1), ["--density", str(img)])
    assert len(own) != len(sub) or not np.array_equal(key(own), key(sub))
    capsys.readouterr()


def test_region_density_extent_needs_density(cli_error, tmp_path):
    err = cli_error(["points", "region", "--spacing", "1", "--region", "0", "0", "4", "4",
                     "--density-extent", "0", "0", "8", "8", "--out", str(tmp_path / "a.csv")])
    assert "--density-extent needs --density" in err


@pytest.mark.parametrize("extent", [("0", "0", "0", "8"), ("0", "0", "nan", "8")])
def test_region_bad_density_extent_is_one_line(cli_error, tmp_path, extent):
    img = tmp_path / "d.png"
    _density_png(img)
    err = cli_error(["points", "region", "--spacing", "1", "--region", "0", "0", "4", "4", "--density", str(img),
                     "--density-extent", *extent, "--out", str(tmp_path / "a.csv")])
    assert "--density-extent" in err
