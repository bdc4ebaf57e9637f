# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene distribution (core.distribution) and ``python -m core scatter``: formats, layers, locality."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.cli import main
from core.distribution import DTYPE, FIELDS, Distribution, Layer, parse_layer, shard
from core.errors import CornerTilesError
from core.points.region import points_in_region

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ["trees:6:1", "bushes:2:2", "grass:0.5:3"]


def run(tmp_path, *args, name="out.npy"):
    out = tmp_path / name
    rc = main(["scatter", *args, "--out", str(out), "--quiet"])
    assert rc == 0
    return out


def layered(tmp_path, region, *extra, name="out.npy"):
    args = ["--region", *map(str, region)]
    for la in LAYERS:
        args += ["--layer", la]
    return np.load(run(tmp_path, *args, *extra, name=name))


def test_npy_structured_fields_and_single_layer_matches_region_query(tmp_path):
    a = np.load(run(tmp_path, "--region", "-3", "-2", "17", "9", "--spacing", "0.7", "--seed", "5"))
    assert a.dtype.names == FIELDS and a.dtype.names[:2] == ("x", "y")
    pts, ids = points_in_region(None, -3, -2, 17, 9, 0.7, 5, return_ids=True)
    # one layer: exactly the region query's points (same set, ids stable)
    order = np.argsort(a["id"])
    ref = np.argsort(ids)
    assert np.array_equal(a["id"][order], ids[ref])
    assert np.array_equal(a["x"][order], pts[ref, 0]) and np.array_equal(a["y"][order], pts[ref, 1])
    assert (a["x"] >= -3).all() and (a["x"] < 17).all() and (a["y"] >= -2).all() and (a["y"] < 9).all()
    assert (a["rotation"] >= 0).all() and (a["rotation"] < 2 * np.pi).all()
    assert (a["scale"] >= 0.8).all() and (a["scale"] <= 1.2).all()
    # rotations are spread over the circle, not constant
    assert np.histogram(a["rotation"], bins=4, range=(0, 2 * np.pi))[0].min() > len(a) / 8


def test_csv_json_npy_hold_the_same_rows(tmp_path):
    region = (0, 0, 24, 18)
    a = layered(tmp_path, region)
    names = [parse_layer(t).name for t in LAYERS]
    with open(run(tmp_path, "--region", *map(str, region), *sum((["--layer", t] for t in LAYERS), []),
                  name="out.csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == FIELDS
    rows = rows[1:]
    assert len(rows) == len(a)
    col = {f: i for i, f in enumerate(FIELDS)}
    for f in FIELDS:  # every column, floats an exact round trip
        if f not in ("layer", "id"):
            assert [float(r[col[f]]) for r in rows] == a[f].tolist(), f
    assert [r[col["layer"]] for r in rows] == [names[k] for k in a["layer"]]
    assert [int(r[col["id"]]) for r in rows] == a["id"].tolist()
    doc = json.loads(run(tmp_path, "--region", *map(str, region), *sum((["--layer", t] for t in LAYERS), []),
                         "--format", "json", name="out.txt").read_text())
    assert doc["format"] == "corner-tiles-scatter" and doc["fields"] == list(FIELDS)
    assert doc["count"] == len(a) == len(doc["instances"])
    assert [la["name"] for la in doc["layers"]] == names
    for f in FIELDS:
        if f != "layer":
            assert [r[col[f]] for r in doc["instances"]] == a[f].tolist(), f
    assert [r[col["layer"]] for r in doc["instances"]] == [names[k] for k in a["layer"]]


def test_layers_keep_their_distance_and_own_spacing(tmp_path):
    a = layered(tmp_path, (0, 0, 60, 60))
    layers = [parse_layer(t) for t in LAYERS]
    xy = np.c_[a["x"], a["y"]]
    counts = np.bincount(a["layer"], minlength=3)
    assert (counts > 0).all()
    for big in range(3):
        for small in range(big + 1, 3):
            A, B = xy[a["layer"] == big], xy[a["layer"] == small]
            d, _ = cKDTree(A).query(B)
            assert d.min() >= layers[big].r + layers[small].r
    # within a layer the blue-noise spacing stays (nearest neighbour well above half the spacing)
    for k, la in enumerate(layers):
        P = xy[a["layer"] == k]
        d, _ = cKDTree(P).query(P, k=2)
        assert d[:, 1].min() > 0.5 * la.spacing
    # smaller layers are thinned (by avoidance), the largest is the full region query
    full = points_in_region(None, 0, 0, 60, 60, layers[2].spacing, layers[2].seed)
    assert counts[2] < 0.95 * len(full)
    assert counts[0] == len(points_in_region(None, 0, 0, 60, 60, layers[0].spacing, layers[0].seed))


def test_avoidance_is_local_points_outside_the_region_count():
    """A bush just inside the region is removed by a tree just outside it: compare with a larger query."""
    d = Distribution([parse_layer(t) for t in LAYERS])
    big = d.query(-20, -20, 40, 40)
    small = d.query(0, 0, 20, 20)
    inside = (big["x"] >= 0) & (big["x"] < 20) & (big["y"] >= 0) & (big["y"] < 20)
    key = lambda r: np.lexsort((r["id"], r["layer"]))  # noqa: E731
    b, s = big[inside], small
    assert np.array_equal(b[key(b)], s[key(s)])


def test_arbitrary_split_gives_exactly_the_whole_set():
    d = Distribution([parse_layer(t) for t in LAYERS])
    whole = d.query(-7.3, 2.1, 31.9, 27.4)
    parts = [d.query(-7.3, 2.1, 5.55, 27.4), d.query(5.55, 2.1, 31.9, 13.0), d.query(5.55, 13.0, 31.9, 27.4)]
    cat = np.concatenate(parts)
    assert len(cat) == len(whole)
    key = lambda r: np.lexsort((r["id"], r["layer"]))  # noqa: E731
    assert np.array_equal(cat[key(cat)], whole[key(whole)])  # every field, bit for bit


@pytest.mark.parametrize("fmt", ["npy", "csv"])
def test_tile_of_shards_concatenate_to_the_whole_file(tmp_path, fmt):
    region = ["-10", "-5", "30", "45"]
    base = ["--region", *region, *sum((["--layer", t] for t in LAYERS), []), "--band", "4"]
    whole = run(tmp_path, *base, name=f"whole.{fmt}")
    parts = [run(tmp_path, *base, "--tile-of", str(k), "5", name=f"part{k}.{fmt}") for k in range(5)]
    if fmt == "npy":
        w = np.load(whole)
        cat = np.concatenate([np.load(p) for p in parts])
        assert w.tobytes() == cat.tobytes()
        # shards are real parts: none empty, ordered south to north
        assert all(len(np.load(p)) for p in parts)
    else:
        lines = whole.read_text().splitlines()
        cat = [ln for p in parts for ln in p.read_text().splitlines()[1:]]
        assert lines[1:] == cat


def test_default_band_shards_and_more_parts_than_bands(tmp_path, capsys):
    base = ["--region", "0", "0", "12", "12", "--spacing", "1"]
    whole = np.load(run(tmp_path, *base, name="w.npy"))
    capsys.readouterr()
    parts = [np.load(run(tmp_path, *base, "--tile-of", str(k), "3", name=f"p{k}.npy")) for k in range(3)]
    cat = np.concatenate(parts)
    assert cat.tobytes() == whole.tobytes()  # a single band: one shard holds everything
    assert sorted(len(p) for p in parts)[-1] == len(whole)
    # each part says so on stderr (even with --quiet), and names a band that gives every part rows
    notes = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("note: --tile-of")]
    assert len(notes) == 3 and sum("(this one is)" in ln for ln in notes) == 2
    finer = notes[0].split("--band ")[1].split()[0]
    parts = [np.load(run(tmp_path, *base, "--band", finer, "--tile-of", str(k), "3", name=f"q{k}.npy"))
             for k in range(3)]
    assert all(len(p) for p in parts)
    whole_finer = np.load(run(tmp_path, *base, "--band", finer, name="wf.npy"))
    assert np.concatenate(parts).tobytes() == whole_finer.tobytes()
    assert not [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("note:")]


def test_density_image_thins_all_layers_and_keeps_sharding(tmp_path):
    img = np.zeros((8, 8), np.uint8)
    img[:, 4:] = 255  # east half full, west half empty
    from core.texture.imageio import write_png
    write_png(tmp_path / "mask.png", img[:, :, None])
    region = ["0", "0", "40", "40"]
    base = ["--region", *region, "--layer", "a:3:1", "--layer", "b:1:2", "--density", str(tmp_path / "mask.png"),
            "--band", "8"]
    a = np.load(run(tmp_path, *base, name="d.npy"))
    assert len(a) > 0 and (a["x"] >= 20 - 1e-9).all()
    parts = [np.load(run(tmp_path, *base, "--density-extent", *region, "--tile-of", str(k), "2",
                         name=f"d{k}.npy")) for k in range(2)]
    assert np.concatenate(parts).tobytes() == a.tobytes()


def test_rotation_and_scale_depend_on_id_and_seed_only():
    from core import instances

    ids = point_ids_sample = np.arange(1000, dtype=np.int64) * 7919 + (((2 ** 22) << 39) | ((2 ** 22) << 16))
    u = instances.rotations(ids, 3)
    assert np.array_equal(u, instances.rotations(ids.copy(), 3))
    assert np.array_equal(u[::-1], instances.rotations(point_ids_sample[::-1], 3))  # per element
    assert not np.array_equal(u, instances.rotations(ids, 4))
    s = instances.scales(ids, 3, (0.5, 1.5))
    assert not np.array_equal((u / (2 * np.pi)), s - 0.5)  # the scale is its own stream
    assert (u >= 0).all() and (u < 2 * np.pi).all() and abs(u.mean() / (2 * np.pi) - 0.5) < 0.05
    # and the distribution uses exactly these values, wherever the query rectangle is
    d = Distribution([Layer("a", 1.0, seed=3)], scale_range=(0.5, 1.5))
    rows = d.query(0, 0, 20, 20)
    assert np.array_equal(rows["rotation"], instances.rotations(rows["id"], 3))
    assert np.array_equal(rows["scale"], instances.scales(rows["id"], 3, (0.5, 1.5)))


def test_cli_entry_point_and_progress_on_stderr(tmp_path):
    out = tmp_path / "p.npy"
    r = subprocess.run([sys.executable, "-m", "core", "scatter", "--region", "0", "0", "30", "30",
                        "--spacing", "0.5", "--band", "2", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "100.0%" in r.stderr and "instances" in r.stderr
    assert np.load(out).dtype == DTYPE


@pytest.mark.parametrize("args, words", [
    (["--region", "0", "0", "0", "5", "--spacing", "1"], "empty"),
    (["--region", "0", "0", "5", "5", "--spacing", "0"], "spacing"),
    (["--region", "0", "0", "5", "5"], "--spacing"),
    (["--region", "0", "0", "5", "5", "--spacing", "1", "--layer", "a:1"], "either"),
    (["--region", "0", "0", "5", "5", "--layer", "a"], "name:spacing"),
    (["--region", "0", "0", "5", "5", "--layer", "a:1", "--seed", "3"], "NAME:SPACING:SEED"),
    (["--region", "0", "0", "5", "5", "--spacing", "1", "--seed", "-2"], "seed"),
    (["--region", "0", "0", "5", "5", "--layer", "a:x"], "not a number"),
    (["--region", "0", "0", "5", "5", "--layer", "a:1", "--layer", "a:2"], "more than once"),
    (["--region", "0", "0", "5", "5", "--layer", "a:1:-1"], "seed"),
    (["--region", "0", "0", "5", "5", "--spacing", "1", "--tile-of", "3", "3"], "0..2"),
    (["--region", "0", "0", "5", "5", "--spacing", "1", "--density", "/nonexistent/m.png"], "no such file"),
    (["--region", "0", "0", "5", "5", "--spacing", "1", "--density-extent", "0", "0", "1", "1"], "--density"),
    (["--region", "0", "0", "1e6", "1e6", "--spacing", "0.01"], "--max-points"),
    (["--region", "0", "0", "5", "5", "--spacing", "1", "--scale-range", "2", "1"], "scale range"),
])
def test_errors_are_one_clear_line_and_write_nothing(tmp_path, capsys, args, words):
    out = tmp_path / "x.npy"
    rc = main(["scatter", *args, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("error:") and "\n" not in err and words in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_unknown_format_from_file_name(tmp_path, capsys):
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--out", str(tmp_path / "x.bin")])
    assert rc == 2 and "--format" in capsys.readouterr().err


def test_layer_parsing():
    la = parse_layer("grass:0.3:7:0.05")
    assert la == Layer("grass", 0.3, 7, 0.05) and la.r == 0.05
    assert parse_layer("trees:6").r == 1.5
    with pytest.raises(CornerTilesError):
        shard((0, 0, 1, 1), 0, 0, 1.0)
