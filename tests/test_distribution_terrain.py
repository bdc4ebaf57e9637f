# SPDX-License-Identifier: GPL-3.0-or-later
"""scatter with a terrain: z, per-layer slope and altitude limits, alignment to the normal.

Analytic terrains written as 16-bit PNGs (a plane, a paraboloid): z within the quantisation, slope
limits exact per instance, alignment turns +Z to the normal, sub-regions, --tile-of and the Dask
task path (compute_part, no cluster) equal to the single process byte for byte.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from core import instances
from core.cli import main
from core.distribution import Distribution, Layer, parse_layer
from core.distribution.cluster import compute_part, job_of
from core.distribution.engine import layer_spec
from core.distribution.parts import grid_for, part_of
from core.errors import CornerTilesError
from core.terrain import Terrain
from core.texture.imageio import write_png

EXTENT = (-20.0, -10.0, 80.0, 90.0)
N = 257


def _grid():
    x0, y0, x1, y1 = EXTENT
    cx = x0 + (np.arange(N) + 0.5) * (x1 - x0) / N  # "area" registration: values at pixel centres
    cy = y1 - (np.arange(N) + 0.5) * (y1 - y0) / N  # row 0 = north
    return np.meshgrid(cx, cy)


def _png(path, h, lo, hi):
    img = np.round((h - lo) / (hi - lo) * 65535).astype(np.uint16)
    write_png(path, img)
    return path


@pytest.fixture(scope="module")
def paraboloid(tmp_path_factory):
    X, Y = _grid()
    h = 0.02 * ((X - 30) ** 2 + (Y - 40) ** 2)
    lo, hi = 0.0, float(h.max())
    path = _png(tmp_path_factory.mktemp("terrain") / "para.png", h, lo, hi)
    return path, (lo, hi)


@pytest.fixture(scope="module")
def plane(tmp_path_factory):
    X, Y = _grid()
    a, b, c = 0.3, -0.2, 50.0
    h = a * X + b * Y + c
    lo, hi = float(h.min()), float(h.max())
    path = _png(tmp_path_factory.mktemp("terrain") / "plane.png", h, lo, hi)
    return path, (lo, hi), (a, b, c)


def _scatter(tmp_path, *args, name="out.npy"):
    out = tmp_path / name
    assert main(["scatter", *args, "--out", str(out), "--quiet"]) == 0
    return out


def _terrain_args(path, rng):
    return ["--terrain", str(path), "--terrain-extent", *map(repr, EXTENT), "--terrain-height", *map(repr, rng)]


def test_z_on_a_plane_within_the_quantisation(tmp_path, plane):
    path, rng, (a, b, c) = plane
    x0, y0, x1, y1 = EXTENT
    # inside the hull of the pixel centres (half a pixel in from the edges the surface is flat)
    pad = (x1 - x0) / N
    region = (x0 + pad, y0 + pad, x1 - pad, y1 - pad)
    rows = np.load(_scatter(tmp_path, "--region", *map(repr, region), "--spacing", "1.5",
                            *_terrain_args(path, rng)))
    assert len(rows) > 3000
    q = (rng[1] - rng[0]) / 65535
    assert np.abs(rows["z"] - (a * rows["x"] + b * rows["y"] + c)).max() <= 0.5 * q + 1e-9
    # not aligned: the orientation is the rotation about +Z of the instance model
    ref = instances.orientation(instances.rotations(rows["id"], 0))
    assert np.allclose(np.stack([rows[k] for k in ("qw", "qx", "qy", "qz")], 1), ref, atol=1e-15)
    # a slope limit above the plane's slope keeps all, below it none
    slope = math.degrees(math.atan(math.hypot(a, b)))
    for lim, kept in ((slope + 0.5, len(rows)), (slope - 0.5, 0)):
        r = np.load(_scatter(tmp_path, "--region", *map(repr, region), "--layer", f"default:1.5:0:slope<={lim}",
                             *_terrain_args(path, rng), name="lim.npy"))
        assert len(r) == kept


def test_slope_and_altitude_limits_are_exact_per_instance(paraboloid):
    path, rng = paraboloid
    t = Terrain.from_file(path, EXTENT, rng)
    free = Distribution([Layer("g", 1.0, 4)], terrain=t).query(-20, -10, 80, 90)
    lim = Distribution([parse_layer("g:1:4:slope<=50:alt=2..60")], terrain=t).query(-20, -10, 80, 90)
    s, z = t.slope(free["x"], free["y"]), t.height(free["x"], free["y"])
    want = (s <= 50) & (z >= 2) & (z <= 60)
    assert 0.1 * len(free) < want.sum() < 0.8 * len(free)
    assert np.array_equal(lim["id"], free["id"][want])  # exactly the instances within the limits
    assert np.array_equal(lim["z"], z[want])
    band = Distribution([parse_layer("g:1:4:slope=20..40")], terrain=t).query(-20, -10, 80, 90)
    assert np.array_equal(band["id"], free["id"][(s >= 20) & (s <= 40)])


def test_alignment_turns_plus_z_to_the_normal(paraboloid):
    path, rng = paraboloid
    t = Terrain.from_file(path, EXTENT, rng)
    for f in (1.0, 0.5):
        rows = Distribution([Layer("g", 2.0, 7, align=f)], terrain=t).query(0, 0, 60, 60)
        q = np.stack([rows[k] for k in ("qw", "qx", "qy", "qz")], 1)
        assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-14) and (q[:, 0] >= 0).all()
        up = instances.quaternion_to_matrix(q)[:, :, 2]  # where local +Z goes
        n = t.normal(rows["x"], rows["y"])
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", up, n), -1, 1))
        tilt = np.arccos(np.clip(n[:, 2], -1, 1))
        assert np.abs(np.arccos(np.clip(up[:, 2], -1, 1)) - f * tilt).max() < 1e-9
        if f == 1.0:
            assert angle.max() < 1e-7
        assert tilt.max() > 0.5  # the test terrain is steep somewhere
        # the instance model: the same quaternions from core.instances directly
        ref = instances.orientation(instances.rotations(rows["id"], 7), n, f)
        assert np.allclose(q, ref, atol=1e-15)


def test_a_removed_point_does_not_block_smaller_layers(paraboloid):
    path, rng = paraboloid
    t = Terrain.from_file(path, EXTENT, rng)
    grass = Distribution([Layer("grass", 1.0, 3)], terrain=t).query(0, 0, 40, 40)
    gone = Distribution([parse_layer("trees:6:1:alt=..-1"), Layer("grass", 1.0, 3)], terrain=t).query(0, 0, 40, 40)
    assert not (gone["layer"] == 0).any()
    assert np.array_equal(gone["id"], grass["id"]) and np.array_equal(gone["z"], grass["z"])
    some = Distribution([parse_layer("trees:6:1:slope<=25"), Layer("grass", 1.0, 3)], terrain=t).query(0, 0, 40, 40)
    allt = Distribution([Layer("trees", 6, 1), Layer("grass", 1.0, 3)], terrain=t).query(0, 0, 40, 40)
    assert 0 < (some["layer"] == 0).sum() < (allt["layer"] == 0).sum()
    assert (some["layer"] == 1).sum() > (allt["layer"] == 1).sum()  # the ground of removed trees is free


def test_sub_regions_tile_of_and_dask_task_equal_the_whole(tmp_path, paraboloid):
    path, rng = paraboloid
    layers = ["trees:6:1:slope<=30:align=1", "bushes:2:2:alt=..50", "grass:0.8:3:slope=5..45"]
    args = ["--region", "-5", "0", "55", "50", *sum((["--layer", la] for la in layers), []), "--band", "8",
            *_terrain_args(path, rng), "--align", "0.5"]
    whole = _scatter(tmp_path, *args, name="whole.npy").read_bytes()
    rows = np.load(tmp_path / "whole.npy")
    assert set(np.unique(rows["layer"])) == {0, 1, 2}
    side = json.loads((tmp_path / "whole.npy.json").read_text())
    assert side["version"] == 2 and side["terrain"]["image"] == str(path)
    assert [la["align"] for la in side["layers"]] == [1.0, 0.5, 0.5]
    assert side["layers"][1]["altitude"] == [None, 50.0]
    parts = [np.load(_scatter(tmp_path, *args, "--tile-of", str(k), "3", name=f"p{k}.npy")) for k in range(3)]
    assert np.concatenate(parts).tobytes() == rows.tobytes()
    # a sub-region is exactly the matching rows of the whole
    t = Terrain.from_file(path, EXTENT, rng)
    d = Distribution([parse_layer(la) for la in layers], terrain=t, align=0.5)
    sub = d.query(10, 12.5, 31, 33)
    inside = (rows["x"] >= 10) & (rows["x"] < 31) & (rows["y"] >= 12.5) & (rows["y"] < 33)
    key = lambda a: np.lexsort((a["id"], a["layer"]))  # noqa: E731
    assert sub[key(sub)].tobytes() == rows[inside][key(rows[inside])].tobytes()
    # the Dask task (what a worker runs): the job rebuilds the terrain, the parts equal the whole
    job = job_of(d)
    job = json.loads(json.dumps({k: v for k, v in job.items() if k != "terrain"})) | {"terrain": job["terrain"]}
    grid = grid_for(d, (-5, 0, 55, 50), 8.0)
    out = []
    for k in range(2):
        p = tmp_path / f"dask{k}.npy"
        compute_part(job, part_of(grid, k, 2).to_dict(), str(p), "npy")
        out.append(np.load(p))
    assert np.concatenate(out).tobytes() == rows.tobytes()
    assert whole  # the file itself was written


def test_layer_spec_round_trips():
    for t in ("a:2:1", "a:2:1:0.7:slope<=30:alt=0..800:align=0.25", "b:3::slope=10..20:alt=..5", "c:1:2:alt=-3.5.."):
        la = parse_layer(t)
        assert parse_layer(layer_spec(la)) == dataclasses.replace(la, radius=la.r)


@pytest.mark.parametrize("layer,extra,message", [
    ("g:1:0:slope<=x", (), "slope<='x' is not a number"),
    ("g:1:0:slope<=91", (), "0..90 degrees"),
    ("g:1:0:alt=9..3", (), "LO <= HI"),
    ("g:1:0:alt=3", (), "alt= needs LO..HI"),
    ("g:1:0:align=2", (), "align must lie in 0..1"),
    ("g:1:0:wind=3", (), "unknown option 'wind=3'"),
    ("g:1:0:slope<=3:slope<=4", (), "given twice"),
    ("g:1:0:slope<=30", ("--no-terrain",), "need a terrain (--terrain IMG)"),
    ("g:1:0", ("--no-terrain", "--align", "1"), "--align is given"),
    ("g:1:0", ("--align", "1.5"), "--align must lie in 0..1"),
    ("g:1:0", ("--no-terrain", "--terrain-height", "0", "1"), "--terrain-height needs --terrain IMG"),
])
def test_terrain_errors_are_one_line(tmp_path, capsys, paraboloid, layer, extra, message):
    path, rng = paraboloid
    terrain = [] if "--no-terrain" in extra else _terrain_args(path, rng)
    extra = [e for e in extra if e != "--no-terrain"]
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--layer", layer, *terrain, *extra,
               "--out", str(tmp_path / "x.npy"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.npy").exists()


def test_missing_terrain_file(tmp_path, capsys):
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--terrain", str(tmp_path / "no.png"),
               "--out", str(tmp_path / "x.npy"), "--quiet"])
    assert rc == 2 and "no.png" in capsys.readouterr().err


def test_layer_options_need_a_terrain_in_the_library():
    with pytest.raises(CornerTilesError, match="need a terrain"):
        Distribution([parse_layer("g:1:0:alt=0..1")])
