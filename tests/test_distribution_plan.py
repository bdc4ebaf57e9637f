# SPDX-License-Identifier: GPL-3.0-or-later
"""core.distribution.parts (2-D parts), the part writer and its npy sidecar, Parquet, --column,
--min-distance and layers of equal spacing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.cli import main
from core.distribution import Distribution, Layer, parse_layer, plan, shard
from core.distribution.parts import Grid, Part, part_of
from core.distribution.writers import describe, open_writer, sidecar_path, write_cells
from core.errors import CornerTilesError

LAYERS = ["trees:6:1", "bushes:2:2", "grass:0.5:3"]
REGION = (-10.0, -5.0, 30.0, 45.0)


def run(tmp_path, *args, name="out.npy"):
    out = tmp_path / name
    assert main(["scatter", *args, "--out", str(out), "--quiet"]) == 0
    return out


def base(region=REGION):
    return ["--region", *map(str, region), *sum((["--layer", t] for t in LAYERS), [])]


def whole(d, g):
    return np.concatenate([d.query_rect(*c) for c in g.cells()])


@pytest.mark.parametrize("band, column, parts", [(4.0, None, 5), (8.0, 8.0, 7), (16.0, 4.0, 23), (4.0, 16.0, 40)])
def test_plan_parts_concatenate_to_the_single_process_output(band, column, parts):
    d = Distribution([parse_layer(t) for t in LAYERS])
    p = plan(REGION, d, parts, band=band, column=column)
    assert len(p) == parts and [q.index for q in p] == list(range(parts))
    ref = whole(d, p.grid)
    cat = np.concatenate([d.query_rect(*c) for q in p for c in q.cells()])
    assert cat.tobytes() == ref.tobytes()
    # the same rows as one band-only run, as a set (columns change the order only)
    flat = d.query(*REGION, band=band)
    key = lambda r: np.lexsort((r["id"], r["layer"]))  # noqa: E731
    assert np.array_equal(flat[key(flat)], ref[key(ref)])
    # parts survive a trip through JSON (what a Dask task receives)
    assert [Part.from_dict(json.loads(json.dumps(q.to_dict()))) for q in p] == list(p)


def test_columns_give_more_parts_than_bands():
    d = Distribution([parse_layer(t) for t in LAYERS])
    bands_only = plan(REGION, d, 16, band=16.0)
    assert bands_only.empty_parts == 16 - 4  # 4 bands of 16 cover y -5 .. 45
    p = plan(REGION, d, 16, band=16.0, column=8.0)  # 4 bands x 6 columns
    assert p.grid.slots == 24 and p.empty_parts == 0


def test_band_is_chosen_from_the_whole_region_and_layers_may_be_given_as_a_list():
    layers = [parse_layer(t) for t in LAYERS]
    d = Distribution(layers)
    p = plan(REGION, layers, 3)
    assert p.grid.band == d.band_height(REGION[0], REGION[2])
    assert all(q.grid == p.grid for q in p)


def test_single_column_plan_matches_shard_and_numpy_integers_are_accepted():
    g = Grid(REGION, 4.0)
    for k in range(5):
        q = part_of(g, np.int64(k), np.int32(5))
        assert q.bounds == shard(REGION, np.int64(k), np.int64(5), 4.0)
    assert shard(REGION, np.uint8(1), np.int16(3), 4.0) == shard(REGION, 1, 3, 4.0)
    assert len(plan(REGION, [Layer("a", 1.0)], np.int64(4))) == 4
    with pytest.raises(CornerTilesError, match="whole number"):
        shard(REGION, 0, 2.5, 4.0)
    with pytest.raises(CornerTilesError, match=r"0\.\.2"):
        shard(REGION, np.int64(3), 3, 4.0)


def test_column_and_tile_of_concatenate_byte_for_byte(tmp_path, capsys):
    args = base() + ["--band", "8", "--column", "8"]
    w = np.load(run(tmp_path, *args, name="w.npy"))
    parts = [np.load(run(tmp_path, *args, "--tile-of", str(k), "9", name=f"p{k}.npy")) for k in range(9)]
    assert np.concatenate(parts).tobytes() == w.tobytes() and all(len(p) for p in parts)
    # without --column the same set, other order
    flat = np.load(run(tmp_path, *base(), "--band", "8", name="f.npy"))
    assert len(flat) == len(w) and flat.tobytes() != w.tobytes()
    # more parts than cells: a note names a --column that gives every part rows
    capsys.readouterr()
    run(tmp_path, *base(), "--band", "64", "--column", "64", "--tile-of", "0", "8", name="e.npy")
    note = capsys.readouterr().err
    assert "note: --tile-of 0 8" in note and "--column" in note


def test_npy_sidecar_describes_the_file(tmp_path):
    out = run(tmp_path, *base(), "--band", "8", "--tile-of", "1", "3")
    side = json.loads(sidecar_path(out).read_text())
    a = np.load(out)
    assert side["format"] == "corner-tiles-scatter-sidecar" and side["version"] == 2
    assert side["count"] == len(a) and side["file"] == out.name
    assert [la["name"] for la in side["layers"]] == ["trees", "bushes", "grass"]
    assert [la["seed"] for la in side["layers"]] == [1, 2, 3]
    assert side["layers"][0]["min_distance"] == pytest.approx(0.8895 * 6)
    assert side["region"] == list(REGION) and side["band"] == 8 and side["column"] is None
    assert side["part"]["index"] == 1 and side["part"]["count"] == 3
    assert side["up_axis"] == "z" and "d_max" in side["spacing_convention"] and "units" in side
    assert side["fields"] == list(a.dtype.names) and np.dtype(np.lib.format.descr_to_dtype(side["dtype"])) == a.dtype
    # no sidecar when npy goes to stdout; a failed run leaves neither file
    assert main(["scatter", *base(), "--out", str(tmp_path / "x.npy"), "--quiet", "--scale-range", "2", "1"]) == 2
    assert not (tmp_path / "x.npy").exists() and not (tmp_path / "x.npy.json").exists()


def test_public_part_writer_streams_a_part(tmp_path):
    d = Distribution([parse_layer(t) for t in LAYERS])
    p = plan(REGION, d, 4, band=8.0, column=16.0)
    for q in p:
        with open_writer(tmp_path / f"part{q.index}.npy", describe(d, p.grid, q)) as w:
            write_cells(d, q.cells(), w)
    cat = np.concatenate([np.load(tmp_path / f"part{k}.npy") for k in range(4)])
    assert cat.tobytes() == whole(d, p.grid).tobytes()


def test_equal_spacings_share_one_set_of_sites():
    oak, pine = Layer("oak", 4.0, 1), Layer("pine", 4.0, 2)
    two = Distribution([oak, pine, Layer("grass", 1.0, 3)]).query(0, 0, 120, 120)
    one = Distribution([oak, Layer("grass", 1.0, 3)]).query(0, 0, 120, 120)
    n = np.bincount(two["layer"], minlength=3)
    m = np.bincount(one["layer"], minlength=2)
    assert n[0] + n[1] == m[0] and abs(int(n[0]) - int(n[1])) < 0.1 * m[0]  # split about evenly
    assert n[2] == m[1]  # the grass sees the same sites
    # the sites are the first layer's (its seed), ids unique across the two
    ids0 = set(two["id"][two["layer"] == 0]) | set(two["id"][two["layer"] == 1])
    assert ids0 == set(one["id"][one["layer"] == 0])
    # each keeps its own rotation and scale stream (its own seed)
    assert not np.array_equal(two["rotation"][two["layer"] == 1][:50],
                              Distribution([pine]).query(0, 0, 120, 120)["rotation"][:50])
    # and a sub-region is still exactly the crop
    sub = Distribution([oak, pine, Layer("grass", 1.0, 3)]).query(20, 20, 60, 60)
    inside = (two["x"] >= 20) & (two["x"] < 60) & (two["y"] >= 20) & (two["y"] < 60)
    key = lambda r: np.lexsort((r["id"], r["layer"]))  # noqa: E731
    c = two[inside]
    assert np.array_equal(c[key(c)], sub[key(sub)])


def test_min_distance_is_the_closest_pair(tmp_path):
    from scipy.spatial import cKDTree

    a = np.load(run(tmp_path, "--region", "0", "0", "80", "80", "--min-distance", "2", name="m.npy"))
    xy = np.c_[a["x"], a["y"]]
    d = cKDTree(xy).query(xy, k=2)[0][:, 1]
    assert d.min() >= 2 - 1e-9 and d.min() < 2 * 1.02
    side = json.loads((tmp_path / "m.npy.json").read_text())
    assert side["layers"][0]["spacing"] == pytest.approx(2 / 0.8895) and side["layers"][0]["min_distance"] == 2
    b = np.load(run(tmp_path, "--region", "0", "0", "80", "80", "--layer", "t:min=2", name="l.npy"))
    assert b.tobytes() == a.tobytes()
    assert main(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--min-distance", "1",
                 "--out", str(tmp_path / "z.npy")]) == 2


def test_parquet_row_groups_and_metadata(tmp_path):
    pa = pytest.importorskip("pyarrow", reason="pyarrow is an optional extra (requirements-extras.txt)")
    import pyarrow.parquet as pq

    ref = np.load(run(tmp_path, *base(), "--band", "8"))
    out = run(tmp_path, *base(), "--band", "8", name="o.parquet")
    f = pq.ParquetFile(out)
    bands = sum(1 for c in Grid(REGION, 8.0).cells() if len(Distribution([parse_layer(t) for t in LAYERS])
                                                             .query_rect(*c)))
    assert f.metadata.num_row_groups == bands
    t = f.read()
    for name in ref.dtype.names:
        assert np.array_equal(t.column(name).to_numpy(), ref[name]), name
    assert t.schema.field("layer").type == pa.int16() and t.schema.field("id").type == pa.int64()
    meta = json.loads(t.schema.metadata[b"corner_tiles"])
    assert [la["name"] for la in meta["layers"]] == ["trees", "bushes", "grass"] and meta["up_axis"] == "z"
    assert json.loads(t.schema.field("layer").metadata[b"layer_names"]) == ["trees", "bushes", "grass"]


def test_missing_pyarrow_is_one_line_naming_the_package(tmp_path, capsys, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pyarrow(name, *a, **k):
        if name.split(".")[0] == "pyarrow":
            raise ImportError("No module named 'pyarrow'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    rc = main(["scatter", *base(), "--out", str(tmp_path / "o.parquet"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and "pip install" in err and "pyarrow" in err
    assert list(tmp_path.iterdir()) == []
