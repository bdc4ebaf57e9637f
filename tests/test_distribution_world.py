# SPDX-License-Identifier: GPL-3.0-or-later
"""A bounded world (``Distribution(world=...)``, ``scatter --world``): points outside the world
rectangle do not exist (they neither appear nor block); any sub-rectangle is still the crop of the
whole; --tile-of, plan() parts and --dask concatenate byte for byte; unbounded stays as it was."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.cli import main
from core.distribution import Distribution, Layer, parse_layer, plan
from core.distribution.engine import near_any
from core.errors import CornerTilesError
from core.points.region import points_in_region, resolve_pointtiles

LAYERS = ["trees:6:1", "bushes:2:2", "grass:0.5:3", "ferns:0.5:4:0.1"]
WORLD = (-10.0, -5.0, 30.0, 45.0)


def dist(world=WORLD, **kw):
    return Distribution([parse_layer(t) for t in LAYERS], world=world, **kw)


def key(r):
    return r[np.lexsort((r["id"], r["layer"]))]


def reference(layers, world):
    """core.distribution's rules applied to the world rectangle alone (nothing outside it)."""
    from core import instances as ins

    pt = resolve_pointtiles(None, None)
    order = sorted(range(len(layers)), key=lambda k: (-layers[k].spacing, k))
    kept = {}
    for li in order:
        la = layers[li]
        group = [k for k in range(len(layers)) if layers[k].spacing == la.spacing]
        head = layers[group[0]]
        pts, ids = points_in_region(pt, *world, la.spacing, head.seed, "deterministic", return_ids=True,
                                    max_points=None)
        xy = pts[:, :2]
        if len(group) > 1:
            mine = ins.picks(ids, head.seed, len(group)) == group.index(li)
            xy, ids = xy[mine], ids[mine]
        keep = np.ones(len(xy), bool)
        for lj, (oxy, _) in kept.items():
            if lj in group:
                continue
            keep &= ~near_any(xy, oxy, la.r + layers[lj].r)
        kept[li] = (xy[keep], ids[keep])
    return kept


def test_the_whole_world_is_the_rules_on_the_world_alone():
    d = dist()
    got = d.query_rect(*WORLD)
    ref = reference(d.layers, WORLD)
    for li in range(len(LAYERS)):
        rows = got[got["layer"] == li]
        xy, ids = ref[li]
        o = np.argsort(ids)
        r = rows[np.argsort(rows["id"])]
        assert np.array_equal(r["id"], ids[o]) and np.array_equal(np.c_[r["x"], r["y"]], xy[o]), li
    # the unbounded world differs near the edge (points outside block) and agrees far inside
    free = Distribution([parse_layer(t) for t in LAYERS]).query_rect(*WORLD)
    assert len(free) != len(got)
    inner = lambda r: r[(r["x"] >= 0) & (r["x"] < 20) & (r["y"] >= 5) & (r["y"] < 35)]  # noqa: E731
    assert key(inner(free)).tobytes() == key(inner(got)).tobytes()


@pytest.mark.parametrize("rect", [(-10.0, -5.0, 3.0, 7.5), (29.0, 40.0, 30.0, 45.0), (-12.0, -8.0, -9.5, -4.0),
                                  (5.0, 10.0, 5.25, 30.0), (-50.0, -50.0, 50.0, 50.0), (28.0, 44.0, 60.0, 70.0)])
def test_any_sub_rectangle_is_the_crop_of_the_whole(rect):
    d = dist()
    whole = d.query_rect(*WORLD)
    x0, y0, x1, y1 = rect
    crop = whole[(whole["x"] >= x0) & (whole["x"] < x1) & (whole["y"] >= y0) & (whole["y"] < y1)]
    assert key(d.query_rect(*rect)).tobytes() == key(crop).tobytes()


def test_outside_the_world_nothing_exists_and_half_open_edges():
    d = dist()
    assert len(d.query_rect(30.0, -5.0, 40.0, 45.0)) == 0  # east of x1: [x0, x1) excludes x1
    assert len(d.query_rect(-10.0, 45.0, 30.0, 50.0)) == 0
    assert len(d.query_rect(100.0, 100.0, 110.0, 110.0)) == 0
    rows = d.query_rect(-100.0, -100.0, 100.0, 100.0)
    assert rows["x"].min() >= -10 and rows["x"].max() < 30 and rows["y"].min() >= -5 and rows["y"].max() < 45


@pytest.mark.parametrize("band, column, parts", [(4.0, None, 5), (8.0, 8.0, 7), (16.0, 4.0, 23)])
def test_plan_parts_of_a_bounded_world_concatenate(band, column, parts):
    d = dist()
    region = (-20.0, -12.0, 36.0, 50.0)  # beyond the world on every side
    p = plan(region, d, parts, band=band, column=column)
    ref = np.concatenate([d.query_rect(*c) for c in p.grid.cells()])
    cat = np.concatenate([d.query_rect(*c) for q in p for c in q.cells()])
    assert cat.tobytes() == ref.tobytes()
    assert key(d.query(*region, band=band)).tobytes() == key(ref).tobytes() == key(d.query_rect(*WORLD)).tobytes()


def _run(tmp_path, name, *args):
    out = tmp_path / name
    assert main(["scatter", *args, "--out", str(out), "--quiet"]) == 0
    return out


def _base(region):
    return ["--region", *map(str, region), *sum((["--layer", t] for t in LAYERS), []), "--band", "8"]


def test_cli_world_equals_the_engine_and_tile_of_concatenates(tmp_path):
    region = (-20.0, -12.0, 36.0, 50.0)
    w = ["--world", *map(str, WORLD)]
    whole = np.load(_run(tmp_path, "w.npy", *_base(region), *w))
    assert key(whole).tobytes() == key(dist().query_rect(*WORLD)).tobytes()
    side = json.loads((tmp_path / "w.npy.json").read_text())
    assert side["world"] == list(WORLD)
    parts = [np.load(_run(tmp_path, f"p{k}.npy", *_base(region), *w, "--tile-of", str(k), "3")) for k in range(3)]
    assert np.concatenate(parts).tobytes() == whole.tobytes()
    csv = [_run(tmp_path, f"c{k}.csv", *_base(region), *w, "--tile-of", str(k), "3").read_bytes() for k in range(3)]
    full = _run(tmp_path, "c.csv", *_base(region), *w).read_bytes()
    head, *_ = full.split(b"\n", 1)
    assert csv[0] + b"".join(c.split(b"\n", 1)[1] for c in csv[1:]) == full and head.startswith(b"x,")
    # unbounded: no "world" in the sidecar; a world larger than the margins reach equals unbounded inside
    free = _run(tmp_path, "f.npy", *_base(WORLD))
    assert "world" not in json.loads((tmp_path / "f.npy.json").read_text())
    big = np.load(_run(tmp_path, "b.npy", *_base(WORLD), "--world", "-1000", "-1000", "1000", "1000"))
    assert big.tobytes() == np.load(free).tobytes()


@pytest.mark.parametrize("world, words", [(("0", "0", "0", "5"), "--world .* is empty"),
                                          (("0", "0", "nan", "5"), "--world"),
                                          (("0", "5", "5", "0"), "is empty")])
def test_bad_world_is_one_clear_line(tmp_path, capsys, world, words):
    out = tmp_path / "x.npy"
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--world", *world, "--out", str(out),
               "--quiet"])
    assert rc != 0 and not out.exists()
    import re
    assert re.search(words, capsys.readouterr().err)
    with pytest.raises(CornerTilesError):
        Distribution([Layer("a", 1.0)], world=(0, 0, 1))


def test_dask_parts_of_a_bounded_world(tmp_path):
    pytest.importorskip("distributed", reason="dask and distributed are optional extras")
    from core.distribution.cluster import concatenate_npy, read_manifest

    region = (-20.0, -12.0, 36.0, 50.0)
    args = [*_base(region), "--world", *map(str, WORLD), "--column", "16"]
    single = np.load(_run(tmp_path, "s.npy", *args))
    out = tmp_path / "d"
    assert main(["scatter", *args, "--dask", "local:2", "--parts", "5", "--out", f"{out}/", "--quiet"]) == 0
    assert concatenate_npy(out).tobytes() == single.tobytes()
    doc = read_manifest(out)
    assert doc["world"] == list(WORLD) and "--world -10.0 -5.0 30.0 45.0" in doc["single_process"]
