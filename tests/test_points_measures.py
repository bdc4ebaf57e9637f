# SPDX-License-Identifier: GPL-3.0-or-later
"""Point-set measures: known values on hexagonal lattices and uniform random sets."""

import math

import numpy as np
import pytest

from core.errors import CornerTilesError
from core.points.measures import (
    average_mindist, d_max, global_mindist, measure, open_measures, power_spectrum, psi6_bond,
    psi6_psa, radial_power, torus_delaunay,
)


def hex_lattice(cols, rows):
    """Hexagonal lattice on the unit torus (rows even so the row offsets close up)."""
    j, i = np.mgrid[:rows, :cols]
    return np.c_[((i + 0.5 * (j % 2)) / cols).ravel(), (j / rows).ravel()]


def test_d_max_is_hexagonal_spacing():
    # cols x rows lattice with rows/cols = 2/sqrt(3) exactly would have spacing 1/cols
    n = 45 * 52
    assert d_max(n) == pytest.approx(math.sqrt(2 / (math.sqrt(3) * n)))
    assert d_max(n) == pytest.approx(1 / 45, rel=2e-3)


@pytest.mark.parametrize("cols,rows", [(26, 30), (45, 52)])
def test_hex_lattice_is_perfect(cols, rows):
    pts = hex_lattice(cols, rows)
    m = measure(pts)
    assert m["n"] == cols * rows
    assert m["delta_min"] == pytest.approx(1.0, abs=2e-3)
    assert m["delta_avg"] == pytest.approx(1.0, abs=2e-3)
    assert m["psi6_bond"] == pytest.approx(1.0, abs=1e-4)
    assert m["psi6_psa"] == pytest.approx(1.0, abs=1e-4)


def test_toroidal_delaunay_has_euler_counts():
    pts = np.random.default_rng(3).random((500, 2))
    tri = torus_delaunay(pts)
    # torus: E = 3n, so every point has 6 neighbours on average, and edges are symmetric
    assert len(tri.nbr) == 6 * 500
    pairs = set(zip(tri.edge_src.tolist(), tri.nbr.tolist()))
    assert all((b, a) in pairs for a, b in pairs)
    # every Delaunay edge vector is the shortest toroidal vector
    assert np.all(np.abs(tri.vec) <= 0.5 + 1e-12)


def test_uniform_random_values():
    vals = []
    for seed in range(4):
        pts = np.random.default_rng(seed).random((1024, 2))
        m = measure(pts)
        vals.append(m["delta_avg"])
        assert m["delta_min"] < 0.2
        assert 0.3 < m["psi6_psa"] < 0.45
        assert 0.3 < m["psi6_bond"] < 0.45
        assert m["psi6_bond"] != m["psi6_psa"]
        assert m["delta_avg"] == pytest.approx(average_mindist(pts))
        assert m["delta_min"] == pytest.approx(global_mindist(pts))
    assert np.mean(vals) == pytest.approx(0.46, abs=0.02)


def test_toroidal_distance_wraps():
    pts = np.array([[0.001, 0.5], [0.999, 0.5], [0.5, 0.25], [0.5, 0.75]])
    assert global_mindist(pts) * d_max(4) == pytest.approx(0.002)


def test_psi6_of_square_lattice_is_low():
    j, i = np.mgrid[:20, :20]
    sq = np.c_[i.ravel() / 20, j.ravel() / 20] + 1e-3 * np.random.default_rng(0).random((400, 2))
    assert psi6_bond(sq) < 0.6
    assert psi6_psa(sq) < 0.6


def test_power_spectrum_of_random_set_is_flat_and_lattice_has_peak():
    rnd = np.random.default_rng(1).random((1024, 2))
    spec = power_spectrum(rnd)
    radius, power, aniso = radial_power(spec)
    assert np.mean(power[10:]) == pytest.approx(1.0, abs=0.1)
    assert np.nanmean(aniso[10:]) == pytest.approx(0.0, abs=1.0)
    lat = hex_lattice(26, 30)
    spec = power_spectrum(lat, size=128)
    radius, power, _ = radial_power(spec)
    peak = radius[np.argmax(power)]
    assert 28 <= peak <= 31  # first ring of the reciprocal hexagonal lattice: 2/(sqrt(3) spacing)


def test_open_measures_ignore_border():
    lat = hex_lattice(26, 30)
    # cut a rectangle out of the plane lattice (no wrap): border points lack neighbours outside
    sel = np.all((lat > 0.1) & (lat < 0.9), axis=1)
    pts = lat[sel]
    m = open_measures(pts, rect=(0.1, 0.1, 0.9, 0.9))
    assert m["n_inner"] < m["n"]
    # d_max comes from the density n / area, which the crop's ragged edge makes slightly uncertain
    assert m["delta_min"] == pytest.approx(1.0, abs=0.04)
    assert m["delta_avg"] == pytest.approx(m["delta_min"], abs=1e-9)
    assert measure(pts, torus=False, rect=(0.1, 0.1, 0.9, 0.9))["delta_avg"] == m["delta_avg"]


def test_bad_input_raises_clear_errors():
    with pytest.raises(CornerTilesError, match="shape"):
        measure(np.zeros((5, 3)))
    with pytest.raises(CornerTilesError, match="at least"):
        measure(np.zeros((2, 2)))
    with pytest.raises(CornerTilesError, match="NaN"):
        measure(np.array([[0.1, np.nan], [0.2, 0.3], [0.5, 0.5]]))


# ---- CLI: measure -----------------------------------------------------------------------------
from core.cli import main  # noqa: E402


def test_cli_measure_text_and_npy(tmp_path, capsys):
    lat = hex_lattice(26, 30)
    txt = tmp_path / "hex.txt"
    np.savetxt(txt, lat, fmt="%.17g")
    assert main(["points", "measure", str(txt)]) == 0
    out = capsys.readouterr().out
    assert "points: 780" in out
    line = [ln for ln in out.splitlines() if ln.startswith("global mindist")][0]
    assert float(line.split(":")[1]) == pytest.approx(1.0, abs=2e-3)
    assert "psi6 ring edges (PSA): 1.0000" in out
    npy = tmp_path / "rnd.npy"
    np.save(npy, np.random.default_rng(0).random((300, 2)))
    assert main(["points", "measure", str(npy), "--spectrum"]) == 0
    assert "radial power peak" in capsys.readouterr().out
    assert main(["points", "measure", str(npy), "--open"]) == 0
    assert "away from the border" in capsys.readouterr().out


@pytest.mark.parametrize("content,msg", [
    (None, "not found"),
    ("0.1 0.2\n0.3\n", "two numbers"),
    ("0.1 0.2\nabc def\n0.5 0.5\n", "cannot read"),
    ("0.1 0.2\n1.5 0.2\n0.5 0.5\n", "[0,1)"),
])
def test_cli_measure_errors(tmp_path, capsys, content, msg):
    f = tmp_path / "p.txt"
    if content is not None:
        f.write_text(content)
    assert main(["points", "measure", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and msg in err[0]
