# SPDX-License-Identifier: GPL-3.0-or-later
"""``scatter --dask local:2``: one part per task on a LocalCluster of 2 worker processes; the parts
in manifest order are the single-process output (npy byte for byte, Parquet row for row)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from core.cli import main
from core.distribution.cluster import MANIFEST, check_address, concatenate_npy, read_manifest, tune_malloc
from core.errors import CornerTilesError

pytest.importorskip("distributed", reason="dask and distributed are optional extras (requirements-extras.txt)")

ARGS = ["--region", "-10", "-5", "30", "45", "--layer", "trees:6:1", "--layer", "bushes:2:2",
        "--layer", "grass:0.5:3", "--band", "8", "--column", "16", "--quiet"]


def test_dask_parts_are_the_single_process_output(tmp_path, monkeypatch):
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # what a Dask nanny would pass on: removed for workers
    single = tmp_path / "single.npy"
    assert main(["scatter", *ARGS, "--out", str(single)]) == 0
    out = tmp_path / "world"
    assert main(["scatter", *ARGS, "--dask", "local:2", "--parts", "7", "--out", f"{out}/"]) == 0
    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == "65536"  # the driver's own environment is left as it was
    doc = read_manifest(out)
    assert len(doc["parts"]) == 7 and [p["index"] for p in doc["parts"]] == list(range(7))
    assert concatenate_npy(out).tobytes() == np.load(single).tobytes()
    assert doc["count"] == len(np.load(single)) == sum(p["count"] for p in doc["parts"])
    assert [la["name"] for la in doc["layers"]] == ["trees", "bushes", "grass"] and doc["column"] == 16
    assert "--band 8.0 --column 16.0" in doc["single_process"]
    run = doc["run"]
    assert run["threads"] == 2 and len(run["workers"]) == 2  # both worker processes took parts
    assert all(w["maxrss_mb"] > 0 for w in run["workers"].values())
    assert all(w["malloc_trim_threshold"] is None for w in run["workers"].values())  # full-speed malloc
    # every part has its sidecar, naming its part
    side = json.loads((out / (doc["parts"][3]["file"] + ".json")).read_text())
    assert side["part"]["index"] == 3 and side["part"]["count"] == 7
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MANIFEST] + [p["file"] for p in doc["parts"]] + [p["file"] + ".json" for p in doc["parts"]])
    # an earlier --dask output is replaced as a whole (3 parts now: no stale part-00003..6 stays)
    assert main(["scatter", *ARGS, "--dask", "local:2", "--parts", "3", "--out", str(out)]) == 0
    assert len(read_manifest(out)["parts"]) == 3 and len(list(out.iterdir())) == 1 + 2 * 3
    assert concatenate_npy(out).tobytes() == np.load(single).tobytes()
    # Parquet parts, row for row; the worker environment had no MALLOC_TRIM_THRESHOLD_
    pytest.importorskip("pyarrow", reason="pyarrow is an optional extra (requirements-extras.txt)")
    import pyarrow.parquet as pq

    pout = tmp_path / "pq"
    assert main(["scatter", *ARGS, "--dask", "local:2", "--format", "parquet", "--out", str(pout)]) == 0
    pdoc = read_manifest(pout)
    ref = np.load(single)
    tables = [pq.read_table(pout / p["file"]) for p in pdoc["parts"]]
    for name in ref.dtype.names:
        assert np.array_equal(np.concatenate([t.column(name).to_numpy() for t in tables]), ref[name]), name


def test_worker_environment_and_tune_malloc(monkeypatch):
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    assert tune_malloc() is None
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    assert tune_malloc() == "65536"  # thresholds reset with mallopt (glibc), value reported


@pytest.mark.parametrize("address, words", [("local:0", "local:N"), ("local:x", "local:N"), ("remote", "tcp://"),
                                            ("http://h:1", "tcp://")])
def test_bad_addresses(address, words):
    with pytest.raises(CornerTilesError, match=words):
        check_address(address)


def test_dask_errors_are_one_line_and_leave_nothing(tmp_path, capsys):
    cases = [(["--dask", "local:2", "--tile-of", "0", "2"], "--tile-of and --dask"),
             (["--dask", "local:2", "--format", "json"], "not json"),
             (["--parts", "3"], "--parts belongs to --dask"),
             (["--dask", "nowhere"], "tcp://HOST:PORT")]
    for extra, words in cases:
        rc = main(["scatter", *ARGS, *extra, "--out", str(tmp_path / "d")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "\n" not in err and words in err, (extra, err)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "d").mkdir()
    assert main(["scatter", *ARGS, "--dask", "local:2", "--no-clobber", "--out", str(tmp_path / "d")]) == 2
    assert "already exists" in capsys.readouterr().err and list((tmp_path / "d").iterdir()) == []
    # a folder of other files is never replaced (the whole folder would go)
    (tmp_path / "d" / "notes.txt").write_text("mine")
    assert main(["scatter", *ARGS, "--dask", "local:2", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a scatter --dask output" in err and "\n" not in err
    assert (tmp_path / "d" / "notes.txt").read_text() == "mine"


def test_missing_dask_is_one_line_naming_the_packages(tmp_path, capsys, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_dask(name, *a, **k):
        if name.split(".")[0] in ("dask", "distributed"):
            raise ImportError(f"No module named {name!r}")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    rc = main(["scatter", *ARGS, "--dask", "local:2", "--out", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and "pip install dask" in err and "distributed" in err
    assert list(tmp_path.iterdir()) == []


def test_a_running_scheduler_with_dasks_default_worker_environment(tmp_path, capsys):
    """--dask tcp://HOST:PORT on a cluster started elsewhere with Dask's defaults (workers get
    MALLOC_TRIM_THRESHOLD_=65536): the tasks say so and reset malloc themselves; same rows."""
    import logging

    from distributed import LocalCluster

    single = tmp_path / "single.npy"
    assert main(["scatter", *ARGS, "--out", str(single)]) == 0
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        argv = [a for a in ARGS if a != "--quiet"]
        assert main(["scatter", *argv, "--dask", address, "--out", str(tmp_path / "w")]) == 0
    err = capsys.readouterr().err
    assert "MALLOC_TRIM_THRESHOLD_=65536" in err and "note:" in err
    doc = read_manifest(tmp_path / "w")
    assert [w["malloc_trim_threshold"] for w in doc["run"]["workers"].values()] == ["65536"]
    assert concatenate_npy(tmp_path / "w").tobytes() == np.load(single).tobytes()


def test_dask_with_a_terrain_and_usd_parts(tmp_path):
    """Terrain limits and alignment on the workers (the image travels in the job); usd parts and the
    stage.usda that references them."""
    from core.texture.imageio import write_png

    x, y = np.meshgrid(np.linspace(0, 1, 64), np.linspace(1, 0, 64))
    write_png(tmp_path / "t.png", np.round(65535 * (x * x + 0.5 * y)).astype(np.uint16))
    args = ["--region", "-10", "-5", "30", "45", "--layer", "trees:6:1:slope<=40:align=1",
            "--layer", "grass:0.7:3:alt=..20", "--terrain", str(tmp_path / "t.png"), "--terrain-extent", "-10", "-5",
            "30", "45", "--terrain-height", "0", "30", "--align", "0.5", "--band", "8", "--column", "16", "--quiet"]
    single = tmp_path / "single.npy"
    assert main(["scatter", *args, "--out", str(single)]) == 0
    ref = np.load(single)
    assert 0 < (ref["layer"] == 0).sum() and (ref["z"] > 0).all()
    out = tmp_path / "world"
    assert main(["scatter", *args, "--dask", "local:2", "--parts", "5", "--out", str(out)]) == 0
    assert concatenate_npy(out).tobytes() == ref.tobytes()
    doc = read_manifest(out)
    assert doc["version"] == 2 and "--terrain" in doc["single_process"] and "slope=0.0..40.0" in doc["single_process"]
    pxr = pytest.importorskip("pxr", reason="usd-core is an optional extra (requirements-extras.txt)")
    uout = tmp_path / "usd"
    assert main(["scatter", *args, "--dask", "local:2", "--parts", "5", "--format", "usd", "--out", str(uout)]) == 0
    udoc = read_manifest(uout)
    assert udoc["stage"] == "stage.usda" and all(p["file"].endswith(".usd") for p in udoc["parts"])
    stage = pxr.Usd.Stage.Open(str(uout / "stage.usda"))
    ids = []
    for prim in stage.Traverse():
        if prim.IsA(pxr.UsdGeom.PointInstancer):
            ids.append(np.array(pxr.UsdGeom.PointInstancer(prim).GetIdsAttr().Get(), np.int64))
    ids = np.concatenate(ids)
    assert len(ids) == len(ref) and np.array_equal(np.sort(ids), np.sort(ref["id"]))
