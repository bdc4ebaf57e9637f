# SPDX-License-Identifier: GPL-3.0-or-later
"""scatter --format usd: PointInstancers per tile read back with pxr (usd-core, optional).

Positions (double translate + float local) equal the npy rows to 1e-6 of the tile size, also far
from the origin; ids, proto indices, orientations and scales equal; prototypes; the parts of a
--dask run (the task path) and the stage that references them; the one-line message without
usd-core; pxr is not loaded by a request that does not ask for USD.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.cli import main

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["--layer", "trees:6:1", "--layer", "bushes:2:2", "--layer", "grass:0.7:3"]


def _run(tmp_path, *args, name):
    out = tmp_path / name
    assert main(["scatter", *args, "--out", str(out), "--quiet"]) == 0
    return out


def _read(path):
    """All instancers of a stage: rows (x, y, z in float64 from translate + local), quats, ..."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.PointInstancer):
            continue
        inst = UsdGeom.PointInstancer(prim)
        ops = inst.GetOrderedXformOps()
        assert [op.GetOpName() for op in ops] == ["xformOp:translate"]
        assert ops[0].GetPrecision() == UsdGeom.XformOp.PrecisionDouble
        origin = np.array(ops[0].Get(), np.float64)
        local = np.array(inst.GetPositionsAttr().Get(), np.float32)
        qf = np.array(inst.GetOrientationsfAttr().Get(), np.float64)  # (i, j, k, real)
        qh = np.array(inst.GetOrientationsAttr().Get(), np.float64)
        out.append({"name": prim.GetName(), "origin": origin, "local": local,
                    "world": origin + local.astype(np.float64),
                    "q": np.concatenate([qf[:, 3:], qf[:, :3]], 1), "qh": np.concatenate([qh[:, 3:], qh[:, :3]], 1),
                    "scale": np.array(inst.GetScalesAttr().Get(), np.float64),
                    "proto": np.array(inst.GetProtoIndicesAttr().Get(), np.int64),
                    "ids": np.array(inst.GetIdsAttr().Get(), np.int64),
                    "targets": [str(t) for t in inst.GetPrototypesRel().GetTargets()]})
    return stage, out


def _check_against_npy(tiles, rows, tile_size):
    world = np.concatenate([t["world"] for t in tiles])
    ids = np.concatenate([t["ids"] for t in tiles])
    proto = np.concatenate([t["proto"] for t in tiles])
    assert len(ids) == len(rows)
    a = np.lexsort((ids, proto))
    b = np.lexsort((rows["id"], rows["layer"]))
    assert np.array_equal(ids[a], rows["id"][b]) and np.array_equal(proto[a], rows["layer"][b])
    xyz = np.stack([rows["x"], rows["y"], rows["z"]], 1)[b]
    err = np.abs(world[a] - xyz).max()
    assert err <= 1e-6 * tile_size, err
    q = np.concatenate([t["q"] for t in tiles])[a]
    ref = np.stack([rows[k] for k in ("qw", "qx", "qy", "qz")], 1)[b]
    assert np.abs(q - ref).max() < 1e-7
    assert np.abs(np.concatenate([t["qh"] for t in tiles])[a] - ref).max() < 1e-3  # half precision
    s = np.concatenate([t["scale"] for t in tiles])[a]
    assert np.allclose(s, rows["scale"][b][:, None], rtol=1e-7)
    return err


def test_usd_stage_equals_the_npy_rows(tmp_path):
    pytest.importorskip("pxr")
    args = ["--region", "-30", "-20", "70", "60", *LAYERS, "--band", "16", "--column", "32"]
    rows = np.load(_run(tmp_path, *args, name="w.npy"))
    for name in ("w.usda", "w.usdc"):
        stage, tiles = _read(_run(tmp_path, *args, name=name))
        assert stage.GetDefaultPrim().GetPath() == "/World"
        meta = json.loads(stage.GetRootLayer().customLayerData["corner_tiles"])
        assert [la["name"] for la in meta["layers"]] == ["trees", "bushes", "grass"] and meta["count"] == len(rows)
        assert all(t["targets"][k].endswith("/Prototypes/" + n) for t in tiles
                   for k, n in enumerate(("trees", "bushes", "grass")))
        # one instancer per cell of the grid, its origin the cell's south-west corner
        for t in tiles:
            assert t["origin"][0] % 32 == 0 or t["origin"][0] == -30
            assert t["origin"][1] % 16 == 0 or t["origin"][1] == -20
            assert (t["local"][:, :2] >= 0).all() and (t["local"][:, 0] < 32).all() and (t["local"][:, 1] < 16).all()
        assert len(tiles) == 4 * 6  # columns from -32, 0, 32, 64 x bands from -32, -16, 0, 16, 32, 48
        _check_against_npy(tiles, rows, 32)
        assert (tmp_path / name).read_bytes()[:8] in (b"#usda 1.", b"PXR-USDC")


def test_a_far_world_keeps_sub_millimetre_positions(tmp_path):
    pytest.importorskip("pxr")
    # 100 km from the origin: float32 world positions would be off by up to 3.9 mm
    args = ["--region", "100000", "99000", "100300", "99100", "--layer", "trees:6:1", "--layer", "grass:1:3"]
    rows = np.load(_run(tmp_path, *args, name="far.npy"))
    _, tiles = _read(_run(tmp_path, *args, name="far.usdc"))
    assert {t["origin"][0] for t in tiles} == {100000.0}  # 100 000 .. 100 300 lies in one 1024-wide tile
    err = _check_against_npy(tiles, rows, 1024)  # tiles are at most 1024 wide without --column
    assert err < 1e-4  # 0.1 mm; float32 world positions:
    f32 = np.abs(rows["x"].astype(np.float32).astype(np.float64) - rows["x"]).max()
    assert f32 > 1e-3 and err < f32 / 10


def test_prototypes_from_files(tmp_path):
    pxr = pytest.importorskip("pxr")
    proto = tmp_path / "tree.usda"
    proto.write_text('#usda 1.0\n(\n    defaultPrim = "Tree"\n)\n\ndef Xform "Tree"\n{\n    def Sphere "crown"\n'
                     '    {\n        double radius = 2\n    }\n}\n\ndef Xform "Other"\n{\n}\n')
    out = _run(tmp_path, "--region", "0", "0", "40", "40", "--layer", "trees:6:1", "--layer", "grass:1:2",
               "--prototype", f"trees={proto}", "--prototype", f"grass={proto}:/Other", name="p.usda")
    stage = pxr.Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath("/World/Prototypes/trees/crown").IsValid()  # the reference resolves
    refs = stage.GetPrimAtPath("/World/Prototypes/grass").GetPrimStack()[0].referenceList.prependedItems
    assert refs[0].assetPath == "tree.usda" and str(refs[0].primPath) == "/Other"
    tile = next(p for p in stage.Traverse() if p.GetTypeName() == "PointInstancer")
    assert stage.GetPrimAtPath(str(tile.GetPath()) + "/Prototypes/trees/crown").IsValid()


@pytest.mark.parametrize("args,message", [
    (["--format", "usd", "--prototype", "oak=x.usd"], "no layer is called 'oak'"),
    (["--format", "usd", "--prototype", "trees=nothere.usd"], "nothere.usd: no such file"),
    (["--format", "usd", "--prototype", "trees"], "expected NAME=PATH.usd"),
    (["--format", "npy", "--prototype", "trees=x.usd"], "--prototype belongs to --format usd"),
])
def test_usd_errors(tmp_path, capsys, args, message):
    pytest.importorskip("pxr")
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--layer", "trees:6:1", *args,
               "--out", str(tmp_path / "x.usd"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and err.count("\n") == 1, err


def test_usd_to_stdout_is_refused(capsys):
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--format", "usd", "--out", "-"])
    assert rc == 2 and "needs a file name" in capsys.readouterr().err


def test_missing_usd_core_names_the_package(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "pxr", None)  # import pxr raises ImportError
    rc = main(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--out", str(tmp_path / "x.usda")])
    err = capsys.readouterr().err
    assert rc == 2 and "usd-core" in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.usda").exists()


def test_dask_task_parts_and_their_stage(tmp_path):
    pytest.importorskip("pxr")
    from core.distribution import Distribution, parse_layer
    from core.distribution.cluster import compute_part, job_of, part_name
    from core.distribution.parts import grid_for, part_of
    from core.distribution.usd import write_parts_stage

    d = Distribution([parse_layer(t) for t in ("trees:6:1", "grass:1:3")])
    rows = d.query(0, 0, 100, 64, band=16.0)
    job = job_of(d)
    grid = grid_for(d, (0, 0, 100, 64), 16.0, 50.0)
    parts = []
    for k in range(3):
        f = part_name(k, 3, "usd")
        r = compute_part(job, part_of(grid, k, 3).to_dict(), str(tmp_path / f), "usd")
        parts.append({"index": k, "file": f, "count": r["count"]})
    top = write_parts_stage(tmp_path, parts)
    _, tiles = _read(top)  # the top-level stage composes every part
    assert len(tiles) == 8  # 4 bands x 2 columns
    _check_against_npy(tiles, rows, 50)


def test_a_scatter_request_does_not_load_pxr(tmp_path):
    probe = ("import sys, json; from core.cli import main; main(json.loads(sys.argv[1])); "
             "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('pxr', 'pyarrow', 'dask', "
             "'distributed'))))")
    for argv in (["scatter", "--help"], ["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--quiet",
                                         "--out", str(tmp_path / "x.npy")]):
        r = subprocess.run([sys.executable, "-c", probe, json.dumps(argv)], cwd=ROOT, capture_output=True, text=True,
                           timeout=120)
        last = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else "[]"
        assert json.loads(last) == [], (argv, r.stderr[-500:])
