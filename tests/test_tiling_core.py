# SPDX-License-Identifier: GPL-3.0-or-later
"""Color distribution functions, tile index convention, packings, measures and the tiling CLI."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.tiling import formula, lattice, packing, tiles
from core.errors import CornerTilesError
from core.tiling.measures import cluster_stats, repetition, tiling_report

ROOT = Path(__file__).resolve().parent.parent


def test_index_roundtrip_all_colors():
    for c in range(2, 9):
        t = np.arange(c ** 4)
        assert np.array_equal(tiles.tile_index(*tiles.tile_corners(t, c), c), t)


def test_thesis_packing_is_valid_and_matches_digest_decoding():
    rows = packing.get_packing(2)
    assert rows.tolist() == [[2, 12, 7, 6], [5, 14, 15, 11], [8, 9, 13, 3], [0, 4, 10, 1]]
    assert packing.explain_packing(rows, 2) == []
    nw, sw, se, ne = tiles.tile_corners(2, 2)  # digest: tile 2 = NW NE / SW SE = 00 / 10
    assert (nw, ne, sw, se) == (0, 0, 1, 0)


@pytest.mark.parametrize("c", [2, 3, 4])
def test_shipped_packings_valid(c):
    rows = packing.get_packing(c)
    assert rows.shape == (c * c, c * c)
    assert packing.explain_packing(rows, c) == []
    lut = packing.packing_lut(c)
    assert np.array_equal(rows[lut[:, 0], lut[:, 1]], np.arange(c ** 4))


@pytest.mark.parametrize("c", [3, 5, 7, 6])
def test_constructed_packings_valid(c):
    from core.tiling.packing_search import generate_packing

    rows, method = generate_packing(c)
    assert packing.explain_packing(rows, c) == [], method


def test_validator_explains_problems():
    rows = packing.get_packing(2).copy()
    rows[0, 0], rows[0, 1] = rows[0, 1], rows[0, 0]
    problems = packing.explain_packing(rows, 2)
    assert problems and any("east neighbour" in p for p in problems)
    rows[0, 0] = rows[0, 1]
    assert any("more than once" in p for p in packing.explain_packing(rows, 2))
    assert "has shape" in packing.explain_packing(np.zeros((3, 4)), 2)[0]


def test_shift_construction_refuses_even():
    with pytest.raises(CornerTilesError):
        packing.shift_torus(4)


@pytest.mark.parametrize("mode", ["stochastic", "deterministic"])
def test_colors_in_range_deterministic_and_translation_consistent(mode):
    for c in (2, 3, 5, 8):
        g = lattice.corner_grid(-40, -25, 60, 50, c, mode, seed=12345)
        assert g.min() >= 0 and g.max() == c - 1
        again = lattice.corner_grid(-40, -25, 60, 50, c, mode, seed=12345)
        assert np.array_equal(g, again)
        sub = lattice.corner_grid(-10, 0, 20, 10, c, mode, seed=12345)  # a window inside the first
        assert np.array_equal(sub, g[25:36, 30:51])
        other = lattice.corner_grid(-40, -25, 60, 50, c, mode, seed=12346)
        assert np.mean(other == g) < 0.5 + 1.0 / c


@pytest.mark.parametrize("mode", ["stochastic", "deterministic", "semi"])
def test_corner_grid_bands_join_exactly(mode):
    """corner_grid works in bands of BAND_POINTS lattice points; a window taller than a band equals
    the point-by-point corner colors across the band seams."""
    pm = lattice.ProbabilityMap(np.random.default_rng(2).random((3, 8, 8)), (-10, -5000, 10, 90000))
    width = 4
    band = lattice.BAND_POINTS // (width + 1)
    height = 2 * band + 10  # three bands, the last one short
    g = lattice.corner_grid(-3, -2000, width, height, 3, mode, 77, pm if mode == "semi" else None)
    j, i = np.mgrid[-2000:-2000 + height + 1, -3:-3 + width + 1]
    ref = lattice.corner_colors(i, j, 3, mode, 77, pm if mode == "semi" else None)
    assert g.shape == (height + 1, width + 1)
    assert np.array_equal(g, ref)


def test_tile_grid_matches_cell_tiles_and_corners():
    g = lattice.corner_grid(-7, 3, 30, 20, 3, "deterministic", 9)
    t = lattice.tile_grid(-7, 3, 30, 20, 3, "deterministic", 9)
    assert np.array_equal(t, tiles.tiles_from_corners(g, 3))
    j, i = np.mgrid[3:23, -7:23]
    assert np.array_equal(lattice.cell_tiles(i, j, 3, "deterministic", 9), t)


def test_formula_values_stay_exact_in_float32():
    """Every value the formula produces is an integer below 2**24: float32 node math is exact."""

    class Tracking(formula.NumpyOps):
        peak = 0

        def _t(self, v):
            Tracking.peak = max(Tracking.peak, int(np.max(np.abs(v))))
            return v

        def add(self, a, b): return self._t(super().add(a, b))
        def sub(self, a, b): return self._t(super().sub(a, b))
        def mul(self, a, b): return self._t(super().mul(a, b))

    ops = Tracking()
    j, i = np.mgrid[-3000:3000:37, -3000:3000:41]
    seed = np.int64(2 ** 24 - 1)
    for c in (2, 3, 4, 8):
        for mode in ("stochastic", "deterministic"):
            formula.corner_color(ops, i, j, c, mode, seed)
        w = [np.full(i.shape, 255)] * c
        formula.corner_color(ops, i, j, c, "semi", seed, w)
    assert 0 < Tracking.peak < 2 ** 24


def test_cube_is_a_permutation():
    x = np.arange(formula.P)
    assert len(np.unique(formula.cube_mod(formula.NP, x))) == formula.P


@pytest.mark.parametrize("c", [2, 3, 4, 5, 8])
def test_deterministic_color_frequencies_balanced(c):
    g = lattice.corner_grid(0, 0, 400, 400, c, "deterministic", 3)
    freq = np.bincount(g.ravel(), minlength=c) / g.size
    assert np.all(np.abs(freq - 1 / c) < 0.012), freq


def test_deterministic_beats_stochastic_on_clusters_without_repetition():
    """Issue #2 targets on a 513x513 window, C = 2 and 3 (C = 4 is reported by bench/tiling.py)."""
    for c in (2, 3):
        det = tiling_report(lattice.corner_grid(0, 0, 512, 512, c, "deterministic", 1), c, radius=8)
        sto = tiling_report(lattice.corner_grid(0, 0, 512, 512, c, "stochastic", 1), c, radius=8)
        assert det["cluster_mean"] < 0.95 * sto["cluster_mean"]
        assert det["cluster_max"] <= 0.65 * sto["cluster_max"]
        assert det["worst_vs_chance"] <= 1.5
        assert sto["worst_vs_chance"] <= 1.3
        assert det["equal_neighbour_fraction"] < 0.95 / c  # chance is 1/c


@pytest.mark.parametrize("c", [2, 3, 4])
def test_deterministic_is_isotropic_and_not_locally_periodic(c):
    """Issue #12: axis and diagonal neighbours equally rarely of one color (no diagonal runs), no
    offset within 2 cells equal more often than chance (the filtered field is anti-correlated out to
    distance 2), checkerboard blocks no more frequent than 1.2x chance (the old 4-neighbour kernel:
    1.9x at C = 2), and checkerboard domains and locally periodic regions not larger than with
    i.i.d. colors beyond noise (means of two seeds; these maxima are noisy, and they cannot be much
    smaller: docs/tiling.md)."""
    from core.tiling.measures import equal_fraction, iid_reference, local_report

    reps = [local_report(lattice.corner_grid(0, 0, 384, 384, c, "deterministic", s), c) for s in (1, 2)]
    ref = iid_reference((385, 385), c, seeds=(1, 2, 3))
    for r in reps:
        assert abs(r["axis_diagonal"] - 1) < 0.03 and r["symmetry_spread"] < 0.01
        assert r["axis_equal"] < 0.96 / c and r["diagonal_equal"] < 0.96 / c
        assert r["checker_fraction"] < 1.2 * (c - 1) / c ** 3
    g = lattice.corner_grid(0, 0, 384, 384, c, "deterministic", 3)
    for dx in range(0, 3):
        for dy in range(-2, 3):
            if (dx, dy) > (0, 0) or (dx == 0 and dy > 0):
                assert equal_fraction(g, (dx, dy)) < 1 / c + 0.005, (dx, dy)
    mean = lambda k: np.mean([r[k] for r in reps])  # noqa: E731
    assert mean("cluster_max") < 0.75 * ref["cluster_max"]
    assert mean("checker_max") <= 1.35 * ref["checker_max"] + 3  # domains of a few blocks at C >= 3
    assert mean("periodic_max") <= 1.35 * ref["periodic_max"]


def test_semi_stochastic_follows_probabilities_and_prunes():
    h, w = 8, 64
    x = np.linspace(0, 1, w)
    imgs = np.stack([np.tile(np.clip(1 - abs(x * 3 - c), 0, 1), (h, 1)) for c in range(4)])
    imgs[imgs < 0.35] = 0
    pm = lattice.ProbabilityMap(imgs, (0, 0, 64, 8))
    g = lattice.corner_grid(0, 0, 63, 7, 4, "semi", 11, pm)
    weights = pm(*np.meshgrid(np.arange(64), np.arange(8)))
    assert np.all(np.take_along_axis(weights, g[None], 0)[0] > 0)  # never a color of weight zero
    pr = lattice.pruned_set_for(pm, 4)
    assert pr["count"] < 256 and 0 < pr["memory_saved"] < 1
    t = lattice.tile_grid(0, 0, 63, 7, 4, "semi", 11, pm)
    assert np.isin(t, pr["tiles"]).all()  # every tile that occurs is in the pruned set
    uniform = lattice.ProbabilityMap(np.ones((3, 4, 4)), (0, 0, 100, 100))
    gu = lattice.corner_grid(0, 0, 99, 99, 3, "semi", 2, uniform)
    assert np.all(np.abs(np.bincount(gu.ravel()) / gu.size - 1 / 3) < 0.02)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(CornerTilesError, match="between 2 and 8"):
        lattice.corner_colors(0, 0, 9)
    with pytest.raises(CornerTilesError, match="seed"):
        lattice.corner_colors(0, 0, 2, seed=-1)
    with pytest.raises(CornerTilesError, match="mode"):
        lattice.corner_colors(0, 0, 2, mode="halton")
    with pytest.raises(CornerTilesError, match="probability"):
        lattice.corner_colors(0, 0, 2, mode="semi")


def test_measures_on_known_patterns():
    checker = np.indices((20, 20)).sum(0) % 2
    st = cluster_stats(checker, 2)
    assert st["cluster_max"] == 1 and st["equal_neighbour_fraction"] == 0
    t = tiles.tiles_from_corners(checker, 2)
    rep = repetition(t, 2, radius=4)
    assert rep["worst_fraction"] == 1.0  # a checkerboard repeats at every even offset


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "core", *args], cwd=ROOT, capture_output=True, text=True)


def test_cli_tiling_matches_api(tmp_path):
    out = tmp_path / "t.npy"
    r = _cli("tiling", "--colors", "3", "--mode", "stochastic", "--seed", "5", "--origin", "-4", "7",
             "--size", "10", "6", "--what", "corners", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert np.array_equal(np.load(out), lattice.corner_grid(-4, 7, 10, 6, 3, "stochastic", 5))


def test_cli_semi_with_images(tmp_path):
    from skimage import io

    a = np.zeros((4, 8), np.uint8)
    a[:, :4] = 255
    b = 255 - a
    io.imsave(tmp_path / "a.png", a, check_contrast=False)
    io.imsave(tmp_path / "b.png", b, check_contrast=False)
    out = tmp_path / "s.npy"
    r = _cli("tiling", "--colors", "2", "--mode", "semi", "--size", "15", "7", "--what", "corners",
             "--probability", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--out", str(out))
    assert r.returncode == 0, r.stderr
    g = np.load(out)
    assert (g[:, :6] == 0).all() and (g[:, 10:] == 1).all()  # west half color 0, east half color 1


@pytest.mark.parametrize("args,needle", [
    (["tiling", "--colors", "1", "--size", "4", "4", "--out", "x.npy"], "between 2 and 8"),
    (["tiling", "--colors", "9", "--size", "4", "4", "--out", "x.npy"], "between 2 and 8"),
    (["tiling", "--colors", "2", "--size", "-4", "4", "--out", "x.npy"], "positive"),
    (["tiling", "--colors", "2", "--size", "4", "4", "--origin", "99999999999999999999", "0", "--out", "x.npy"],
     "out of range"),
    (["tiling", "--colors", "2", "--size", "4", "4", "--out", "x.txt"], ".npy"),
    (["packing", "--colors", "3", "--check", str(ROOT / "core/data/packing_c4.json")], "not 3"),
    (["packing", "--colors", "3", "--out", "/nonexistent-dir/p.json"], "does not exist"),
    (["tiling", "--colors", "2", "--mode", "semi", "--size", "4", "4", "--probability", "nope1.png",
      "nope2.png", "--out", "x.npy"], "no such file"),
])
def test_cli_errors_are_one_line(args, needle, tmp_path):
    r = subprocess.run([sys.executable, "-m", "core", *args], cwd=tmp_path, capture_output=True, text=True,
                       env={"PYTHONPATH": str(ROOT)})
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_cli_semi_images_of_different_sizes(tmp_path):
    from skimage import io

    io.imsave(tmp_path / "a.png", np.zeros((4, 8), np.uint8), check_contrast=False)
    io.imsave(tmp_path / "b.png", np.zeros((5, 8), np.uint8), check_contrast=False)
    r = _cli("tiling", "--colors", "2", "--mode", "semi", "--size", "4", "4", "--probability",
             str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--out", str(tmp_path / "x.npy"))
    assert r.returncode == 2 and "different sizes" in r.stderr
    (tmp_path / "c.png").write_bytes(b"")  # empty file: one line, no decoder chatter
    r = _cli("tiling", "--colors", "2", "--mode", "semi", "--size", "4", "4", "--probability",
             str(tmp_path / "a.png"), str(tmp_path / "c.png"), "--out", str(tmp_path / "x.npy"))
    assert r.returncode == 2 and "not a readable image" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_cli_packing_print_write_check(tmp_path):
    out = tmp_path / "p3.json"
    r = _cli("packing", "--colors", "3", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert [list(map(int, line.split())) for line in r.stdout.strip().splitlines()] == packing.get_packing(3).tolist()
    doc = json.loads(out.read_text())
    assert doc["colors"] == 3 and doc["rows"] == packing.get_packing(3).tolist()
    assert _cli("packing", "--check", str(out)).returncode == 0
    doc["rows"][0][0], doc["rows"][0][1] = doc["rows"][0][1], doc["rows"][0][0]
    out.write_text(json.dumps(doc))
    bad = _cli("packing", "--check", str(out))
    assert bad.returncode == 1 and "neighbour" in bad.stderr
    broken = tmp_path / "b.json"
    broken.write_text("{not json")
    r = _cli("packing", "--check", str(broken))
    assert r.returncode == 2 and "JSON" in r.stderr


def test_probability_map_on_lattice_gives_every_lattice_point_the_same_weights():
    """``ProbabilityMap.on_lattice`` (what the shader packs): one pixel per lattice point, equal
    weights and colors everywhere, including outside the extent (clamped borders)."""
    rng = np.random.default_rng(5)
    i, j = np.mgrid[-60:80, -50:70]
    for shape, extent in (((3, 7, 13), (-3.5, 1.25, 20.7, 30.0)), ((2, 5, 3), (2, -5, 3, 9.5)),
                          ((4, 9, 9), (0, 0, 40, 17))):
        pm = lattice.ProbabilityMap(rng.uniform(0, 1, shape), extent)
        q = pm.on_lattice()
        assert q is not pm and q.covers_whole_cells() and not pm.covers_whole_cells()
        assert np.array_equal(pm(i, j), q(i, j))
        c = shape[0]
        assert np.array_equal(lattice.corner_colors(i, j, c, "semi", 7, pm),
                              lattice.corner_colors(i, j, c, "semi", 7, q))
    whole = lattice.ProbabilityMap(rng.uniform(0, 1, (2, 4, 8)), (0, 0, 16, 8))
    assert whole.on_lattice() is whole
    with pytest.raises(CornerTilesError, match="lattice points"):
        lattice.ProbabilityMap(np.ones((2, 3, 3)), (0.5, 0, 1e5, 1e5)).on_lattice()


@pytest.mark.parametrize("extent", [(0, 0, float("inf"), 4), (float("-inf"), 0, 4, 4), (0, float("nan"), 4, 4)])
def test_probability_map_refuses_an_extent_that_is_not_finite(extent):
    # an infinite extent used to pass and then fail in covers_whole_cells with an OverflowError
    with pytest.raises(CornerTilesError, match="finite"):
        lattice.ProbabilityMap(np.ones((2, 4, 4)), extent)
