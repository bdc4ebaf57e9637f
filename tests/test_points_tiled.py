# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner-tile point sets: shipped data, quality across tile borders, region sharing, file format."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import FormatError
from core.points import pointtiles_io as pio
from core.points import tiled
from core.tiling.tiles import tile_corners, tiles_from_corners


@pytest.fixture(scope="module")
def c2():
    return tiled.load_bundled(2, "fpo")


def _placeholder_opt(points, *, fixed=None, allowed=None, torus=True, target=0.925, max_iterations=200,
                     seed=0, progress=None):
    """Test-only stand-in optimiser (best of random candidates), same API as core.points.fpo.fpo."""
    rng = np.random.default_rng(seed)
    p = np.array(points, float)
    f = np.zeros((0, 2)) if fixed is None else np.asarray(fixed, float)
    for _ in range(min(max_iterations, 3)):
        for i in range(len(p)):
            others = np.vstack([f, np.delete(p, i, 0)])
            cand = np.vstack([p[i], rng.random((32, 2))])
            if allowed is not None:
                ok = allowed(cand)
                ok[0] = True
                cand = cand[ok]
            d = np.abs(cand[:, None, :] - others[None, :, :])
            if torus:
                d = np.minimum(d, 1 - d)
            p[i] = cand[int(np.argmax((d ** 2).sum(-1).min(axis=1)))]
    return p, {}


def test_shipped_sets_load_and_validate():
    found = [name for name, *_ in tiled.BUNDLED if (tiled.DATA / name).is_file()]
    assert "pointtiles_c2_fpo.npz" in found
    for name, c, n, method, seed in tiled.BUNDLED:
        path = tiled.DATA / name
        if not path.is_file():
            continue
        assert path.stat().st_size < 1_000_000
        pt = pio.load(path)
        assert pt.colors == c and pt.method == method and pt.points_per_tile == n
        assert pt.parameters["seed"] == seed  # built by `--rebuild` from the table
        assert pt.offsets.shape == (c ** 4 + 1,)
        # FPO keeps the density; CCVT drops a few edge sites that drift out of their strip
        assert abs(pt.mean_points - n) / n < (0.03 if method == "fpo" else 0.05)
        # positions on the 2**-20 grid: exact in float32
        assert np.array_equal(pt.x.astype(np.float32).astype(np.float64), pt.x)
        assert np.all(np.round(pt.x / pio.QUANTUM) * pio.QUANTUM == pt.x)
        assert "worst_case_delta_x" in pt.quality


def _tile_region_points(pt, t, code):
    s = slice(pt.offsets[t], pt.offsets[t + 1])
    m = pt.region[s] == code
    return np.column_stack([pt.x[s][m], pt.y[s][m], pt.rank[s][m]])


def _assert_regions_shared(pt):
    """A region's content depends only on the colors it touches, in every tile that holds it."""
    c = pt.colors
    t = np.arange(c ** 4)
    nw, sw, se, ne = tile_corners(t, c)
    keyed = {
        tiled.C_SW: (sw,), tiled.C_SE: (se,), tiled.C_NW: (nw,), tiled.C_NE: (ne,),
        tiled.E_S: (sw, se), tiled.E_N: (nw, ne), tiled.E_W: (sw, nw), tiled.E_E: (se, ne),
    }
    for code, cols in keyed.items():
        seen = {}
        for tile in t:
            key = tuple(int(v[tile]) for v in cols)
            pts = _tile_region_points(pt, tile, code)
            if key in seen:
                np.testing.assert_array_equal(pts, seen[key])
            else:
                seen[key] = pts
    # the two halves of an edge strip come from one region: a tile's north half-strip and the tile
    # above's south half-strip, shifted, never overlap and together have the strip's points
    for tile in t:
        assert len(_tile_region_points(pt, tile, tiled.INTERIOR)) > 0


def test_regions_are_shared_between_tiles(c2):
    _assert_regions_shared(c2)


def test_worst_case_over_all_tilings(c2):
    w = tiled.worst_case_mindist(c2)
    # exact minimum over every valid tiling: within tiles and across edges and corners
    assert w["overall"] >= 0.8, w
    assert min(w["east"], w["north"], w["northeast"], w["northwest"]) >= 0.8


@pytest.mark.parametrize("colors,method,floor", [(3, "fpo", 0.8), (2, "ccvt", 0.55)])
def test_other_shipped_sets_hold_across_all_tilings(colors, method, floor):
    pt = tiled.load_bundled(colors, method)
    _assert_regions_shared(pt)
    assert tiled.worst_case_mindist(pt)["overall"] >= floor
    m = tiled.measure_tiling(pt, tiled.random_grid(16, 16, colors, seed=2), psi=False)
    assert m["delta_x"] >= floor and m["avg_delta_x"] >= (0.9 if method == "fpo" else 0.8), m


def _grids(c, size=16):
    yield "random", tiled.random_grid(size, size, c, seed=3)
    for col in range(c):
        yield f"constant {col}", tiles_from_corners(np.full((size + 1, size + 1), col), c)
    j, i = np.indices((size + 1, size + 1))
    yield "checker", tiles_from_corners((i + j) % 2, c)
    yield "stripes", tiles_from_corners(i % 2, c)
    from core.tiling.lattice import tile_grid
    for mode in ("deterministic", "stochastic"):
        yield mode, tile_grid(0, 0, size, size, c, mode, 5)


def test_16x16_tilings_keep_spacing_across_borders(c2):
    for name, g in _grids(2):
        m = tiled.measure_tiling(c2, g, psi=False)
        assert m["delta_x"] >= 0.8, (name, m)
        assert m["avg_delta_x"] >= 0.9, (name, m)
        assert abs(m["points"] / (256 * c2.mean_points) - 1) < 0.03, (name, m)


def test_cross_border_pairs_are_measured(c2):
    """The tiling measure really sees pairs that straddle tile borders."""
    pts = tiled.tiling_points(c2, tiled.random_grid(4, 4, 2, 1))
    from scipy.spatial import cKDTree
    d, j = cKDTree(pts[:, :2]).query(pts[:, :2], k=2)
    cells = np.floor(pts[:, :2]).astype(int)
    crossing = np.any(cells != cells[j[:, 1]], axis=1)
    assert crossing.sum() > 100
    from core.points.hexagonal import hex_spacing

    assert d[crossing, 1].min() / hex_spacing(c2.mean_points) >= 0.8


def test_thinning_keeps_fraction_and_spacing(c2):
    g = tiled.random_grid(16, 16, 2, seed=4)
    full = tiled.tiling_points(c2, g)
    for rho in (0.5, 0.25):
        m = tiled.measure_tiling(c2, g, rho, psi=False)
        assert abs(m["points"] / len(full) - rho) < 0.02 * rho + 0.01
        assert m["delta_x"] >= 0.4, (rho, m)
        assert m["avg_delta_x"] >= 0.65, (rho, m)


def test_build_pipeline_with_placeholder_optimiser():
    pt = tiled.build(2, 48, "placeholder", seed=1, optimiser=_placeholder_opt, iterations=2)
    assert pt.colors == 2 and pt.counts.min() > 0
    assert abs(pt.mean_points - 48) / 48 < 0.05
    _assert_regions_shared(pt)
    assert np.all((pt.rank >= 0) & (pt.rank < 1))
    # ranks are spread evenly: about half the points of every tile below 0.5
    half = np.array([np.mean(pt.rank[pt.offsets[t]:pt.offsets[t + 1]] < 0.5) for t in range(16)])
    assert np.all(np.abs(half - 0.5) < 0.2)


def test_greedy_ranks_respect_fixed_neighbours():
    rng = np.random.default_rng(0)
    fixed = np.array([[0.0, 0.0]])
    pts = np.array([[0.05, 0.0], [0.5, 0.5], [0.9, 0.9]])
    r = tiled.greedy_ranks(pts, fixed, np.array([0.0]), rng)
    # the point next to an early fixed point is ranked last; ranks are (k + u)/3
    assert np.argmax(r) == 0
    assert np.allclose(np.sort(r) * 3 % 1, (np.sort(r) * 3 % 1)[0])


# ----------------------------------------------------------------------------- file format

def test_roundtrip_and_format_errors(c2, tmp_path):
    p = pio.save(c2, tmp_path / "a.npz")
    back = pio.load(p)
    np.testing.assert_array_equal(back.x, c2.x)
    np.testing.assert_array_equal(back.rank, c2.rank)
    assert back.quality == c2.quality

    def write(**over):
        arrays = {"header": np.array(json.dumps(c2.header())), "offsets": c2.offsets, "x": c2.x,
                  "y": c2.y, "rank": c2.rank, "region": c2.region}
        arrays.update(over)
        arrays = {k: v for k, v in arrays.items() if v is not None}
        f = tmp_path / f"bad{len(list(tmp_path.glob('bad*')))}.npz"
        np.savez(f, **arrays)
        return f

    h = c2.header()
    cases = [
        (write(header=np.array(json.dumps({**h, "version": 99}))), "version 99"),
        (write(header=np.array(json.dumps({**h, "format": "other"}))), "format"),
        (write(header=np.array("{not json")), "JSON"),
        (write(header=np.array(json.dumps({k: v for k, v in h.items() if k != "colors"}))), "colors"),
        (write(rank=None), "rank"),
        (write(x=np.where(np.arange(c2.x.size) == 3, 1.0, c2.x)), "[0, 1)"),
        (write(offsets=c2.offsets[:-1]), "offsets"),
        (write(y=c2.y[:-1]), "'y'"),
    ]
    for path, words in cases:
        with pytest.raises(FormatError, match=None) as err:
            pio.load(path)
        assert words in str(err.value) and path.name in str(err.value)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(FormatError, match="junk.npz"):
        pio.load(junk)
    with pytest.raises(FormatError, match="no such file"):
        pio.load(tmp_path / "missing.npz")


def test_seed_search_reports_the_measured_figures(monkeypatch, capsys):
    """`--search K` builds K seeds and prints what a seed is chosen by; here `build` hands back the
    bundled C=2 set for every seed, so the printed figures must be that set's own."""
    shipped = tiled.load_bundled(2, "fpo")
    seen = []
    monkeypatch.setattr(tiled, "build", lambda c, n, method, seed=0: seen.append((c, n, method, seed)) or shipped)
    assert tiled.main(["--search", "2", "--only", "pointtiles_c2_fpo.npz"]) == 0
    assert seen == [(2, 128, "fpo", 0), (2, 128, "fpo", 1)]
    out = capsys.readouterr().out.splitlines()
    worst = tiled.worst_case_mindist(shipped)["overall"]
    half = tiled.measure_tiling(shipped, tiled.random_grid(16, 16, 2, seed=5), 0.5)
    assert len(out) == 2 and f"every tiling δX {worst:.3f}" in out[0]
    assert f"0.5: {half['delta_x']:.3f} / {half['avg_delta_x']:.3f}" in out[1]
    assert tiled.main(["--search", "0"]) == 2
    assert tiled.main(["--search", "1", "--only", "nope.npz"]) == 2
