# SPDX-License-Identifier: GPL-3.0-or-later
"""Fuzzing the CLI and the core API as a user would (issue #14): bad, huge, tiny and negative numbers,
outputs that are folders, FIFOs, devices, symlinks, stdout, long names, unwritable places, full
disks, file size limits, existing outputs with and without --no-clobber, signals and stale parts.

The contract, checked for every case: a good input gives exit status 0; anything else gives exit
status 2 (128 + N for signal N) and exactly one ``error:`` line on stderr naming the user's value
or path and the problem -- no traceback -- and leaves the output folder as it was (no partial file
under the final name, no hidden temporary file, an earlier output unchanged). The table of what
was tried and what the user gets is docs/reliability.md.
"""

from __future__ import annotations

import argparse
import errno
import os
import resource
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from core import atomic, validate
from core.cli import build_parser, main
from core.errors import CornerTilesError, OutputError

ROOT = Path(__file__).resolve().parent.parent
POSIX = os.name == "posix"
HUGE = "1" * 300  # 300 digits: a finite float (1.1e299), far beyond any world
SMALL = ["--region", "0", "0", "6", "6"]


# ----------------------------------------------------------------------------- helpers

def snapshot(folder: Path) -> dict:
    """Every entry under ``folder`` (hidden ones too) with its kind and content."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = ("link", os.readlink(p))
        elif p.is_file():
            out[rel] = ("file", p.read_bytes())
        else:
            out[rel] = ("dir" if p.is_dir() else oct(p.lstat().st_mode), None)
    return out


@pytest.fixture
def run(capsys):
    """``run(argv) -> (rc, stdout, stderr)`` of ``python -m core`` in this process."""
    def go(argv):
        rc = main([str(a) for a in argv])
        cap = capsys.readouterr()
        return rc, cap.out, cap.err
    return go


@pytest.fixture
def refused(run):
    """``refused(folder, argv, *words)``: exit 2, one error line holding every word, folder unchanged."""
    def go(folder, argv, *words):
        before = snapshot(folder)
        rc, out, err = run(argv)
        line = err.strip()
        assert rc == 2, (argv, out, err)
        assert line.startswith("error: ") and "\n" not in line, err
        assert "Traceback" not in err and "internal error" not in err, err
        for w in words:
            assert w in line, (w, line)
        assert snapshot(folder) == before, "the output folder changed"
        return line
    return go


def scatter(out, *extra):
    return ["scatter", *SMALL, "--spacing", "1", "--quiet", *extra, "--out", str(out)]


# every command that writes a file: (argv builder taking the output path, default file name)
def _writers(tset):
    return {
        "scatter": (lambda o: scatter(o), "s.npy"),
        "points region": (lambda o: ["points", "region", "--spacing", "1", *SMALL, "--out", o], "r.csv"),
        "points optimize": (lambda o: ["points", "optimize", "--method", "fpo", "--n", "8",
                                       "--out", o], "p.txt"),
        "tiling": (lambda o: ["tiling", "--colors", "2", "--size", "4", "3", "--out", o], "t.npy"),
        "packing": (lambda o: ["packing", "--colors", "2", "--out", o], "p.json"),
        "texture preview": (lambda o: ["texture", "preview", str(tset), "--cells", "2", "2", "--scale", "8",
                                       "--out", o], "v.png"),
    }


WRITERS = ["scatter", "points region", "points optimize", "tiling", "packing", "texture preview"]


@pytest.fixture(scope="module")
def tset(tmp_path_factory):
    from core.texture.build import build_tileset, load_example

    y, x = np.mgrid[0:64, 0:64]
    img = ((np.sin(x * 0.4) + np.cos(y * 0.3)) * 60 + 128).astype(np.uint8)[:, :, None]
    out = tmp_path_factory.mktemp("tset") / "set"
    build_tileset([load_example(img, name="ex")], 2, 16, out=out)
    return out


@pytest.fixture
def writer(request, tset):
    build, name = _writers(tset)[request.param]
    return build, name


# ----------------------------------------------------------------------------- numbers

@pytest.mark.parametrize("args, words", [
    (["--region", "0", "0", "10", "10", "--spacing", "1e-200"], ["--spacing", "1e-200", "range"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1e200"], ["--spacing", "1e+200", "range"]),
    (["--region", "0", "0", "10", "10", "--spacing", "nan"], ["--spacing", "finite"]),
    (["--region", "0", "0", "10", "10", "--spacing", "inf"], ["--spacing", "finite"]),
    (["--region", "0", "0", "10", "10", "--spacing", "-1"], ["--spacing", "positive"]),
    (["--region", "0", "0", "10", "10", "--spacing", "abc"], ["--spacing", "abc"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1e400"], ["--spacing", "finite"]),
    (["--region", "0", "0", HUGE, "10", "--spacing", "1"], ["--region X1", "too large"]),
    (["--region", "-" + HUGE, "0", "10", "10", "--spacing", "1"], ["--region X0", "too large"]),
    (["--region", "0", "nan", "10", "10", "--spacing", "1"], ["--region Y0", "finite"]),
    (["--region", "0", "0", "-inf", "10", "--spacing", "1"], ["--region X1", "finite"]),
    (["--region", "5", "0", "-5e0", "10", "--spacing", "1"], ["empty"]),
    (["--region", "0", "0", "50", "50", "--spacing", "1", "--band", "1e-9"], ["--band", "bands", "50,000,000,000"]),
    (["--region", "0", "0", "50", "50", "--spacing", "1", "--band", "0"], ["--band", "positive"]),
    (["--region", "0", "0", "50", "50", "--spacing", "1", "--band", "-2"], ["--band", "positive"]),
    (["--region", "0", "0", "50", "50", "--spacing", "1", "--band", "nan"], ["--band", "finite"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1e-5"], ["1,154,700,538,379", "--max-points"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1e-9", "--force"], ["1.15e+20", "any run can write"]),
    (["--region", "-5e4", "-5e4", "5e4", "5e4", "--spacing", "1"], ["11,547,005,384", "--max-points"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--tile-of", "0", HUGE],
     ["--tile-of N", "from 1 to 1,000,000"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--tile-of", "0", "0"], ["--tile-of N", "from 1"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--tile-of", "-1", "2"], ["--tile-of", "0..1"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--seed", str(2 ** 32)], ["seed"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--seed", "1.5"], ["--seed", "1.5"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--scale-range", "-1", "2"], ["scale range"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--scale-range", "1", "inf"], ["scale range"]),
    (["--region", "0", "0", "10", "10", "--layer", "a:1e-200"], ["layer 'a'", "range"]),
    (["--region", "0", "0", "10", "10", "--layer", "a:nan"], ["layer 'a'", "positive"]),
    (["--region", "0", "0", "10", "10", "--layer", "a:2", "--layer", "b:1:0:3e4"], ["layer 'a'", "radii"]),
    (["--region", "0", "0", "10", "10", "--layer", "a:2", "--layer", "b:1:0:-1"], ["radius"]),
    (["--region", "0", "0", "10", "10", "--spacing", "1", "--density-extent", "-5e4", "-5e4", "5e4", "5e4"],
     ["--density"]),
])
def test_scatter_bad_numbers(tmp_path, refused, args, words):
    refused(tmp_path, ["scatter", *args, "--out", tmp_path / "o.npy", "--quiet"], *words)


@pytest.mark.parametrize("argv, words", [
    (["points", "region", "--region", "0", "0", "10", "10", "--spacing", "1e-200"], ["spacing", "range"]),
    (["points", "region", "--region", "0", "0", "10", "10", "--spacing", "1e200"], ["spacing", "range"]),
    (["points", "region", "--region", "0", "0", HUGE, HUGE, "--spacing", HUGE], ["too large"]),
    (["points", "region", "--region", "0", "0", "10", "10", "--spacing", "1e-6", "--force"], ["points", "any run"]),
    (["points", "region", "--region", "0", "0", "10", "10", "--spacing", "1", "--seed", "-1"], ["--seed"]),
    (["points", "optimize", "--method", "fpo", "--n", "-5", "--out", "{o}"], ["--n"]),
    (["points", "optimize", "--method", "fpo", "--n", HUGE, "--out", "{o}"], ["--n", "too large"]),
    (["points", "optimize", "--method", "fpo", "--n", "16", "--iterations", "-5", "--out", "{o}"], ["iterations"]),
    (["points", "optimize", "--method", "ccvt", "--n", "16", "--points-per-site", "1000000000", "--out", "{o}"],
     ["samples"]),
    (["tiling", "--colors", "9", "--size", "3", "3"], ["colors", "2 and 8"]),
    (["tiling", "--colors", "3", "--size", "-3", "3"], ["--size"]),
    (["tiling", "--colors", "3", "--size", "100000", "100000"], ["too large"]),
    (["tiling", "--colors", "3", "--origin", HUGE, "0", "--size", "3", "3"], ["out of range"]),
    (["tiling", "--colors", "3", "--seed", "-1", "--size", "3", "3"], ["seed"]),
    (["packing", "--colors", "1", "--out", "{o}"], ["colors"]),
    (["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "15", "--out", "{d}"],
     ["tile size"]),
    (["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", HUGE, "--out", "{d}"],
     ["tile size"]),
    (["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "1" + "0" * 12,
      "--out", "{d}"], ["too small"]),
    (["texture", "build", "--example", "skimage:gravel", "--colors", "9", "--out", "{d}"], ["colors"]),
    (["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "16", "--gutter", "-1",
      "--out", "{d}"], ["gutter"]),
    (["texture", "preview", "{t}", "--cells", "100000", "100000", "--out", "{p}"], ["too large"]),
    (["points", "measure", "{r}", "--open", "--rect", "-inf", "0", "1", "1"], ["--rect X0", "finite"]),
    (["points", "measure", "{r}", "--open", "--rect", "0", "0", HUGE, "1"], ["--rect X1", "too large"]),
    (["points", "measure", "{r}", "--open", "--margin", "nan"], ["--margin", "finite"]),
    (["texture", "preview", "{t}", "--cells", "4", "4", "--scale", "1000000", "--out", "{p}"],
     ["4000000x4000000 px", "too large"]),
])
def test_other_commands_bad_numbers(tmp_path, refused, tset, argv, words):
    pts = tmp_path / "pts.txt"
    if "{r}" in argv:
        np.savetxt(pts, np.random.default_rng(1).random((20, 2)))
    argv = [a.format(o=tmp_path / "o.txt", d=tmp_path / "set", t=tset, p=tmp_path / "p.png", r=pts) for a in argv]
    if "--out" not in argv and argv[:2] != ["points", "measure"]:
        argv += ["--out", str(tmp_path / ("o.npy" if argv[0] != "packing" else "o.json"))]
    refused(tmp_path, argv, *words)


def _numeric_nargs_options():
    """(sub-command path, option, nargs, type) of every option taking several numbers."""
    found = []

    def walk(parser, path):
        for act in parser._actions:
            if act.choices and isinstance(act.choices, dict):  # sub-parsers
                for name, sub in act.choices.items():
                    walk(sub, path + [name])
            elif act.option_strings and act.type in (int, float) and (act.nargs == "+" or
                                                                        isinstance(act.nargs, int)):
                found.append((tuple(path), act.option_strings[0], act.nargs, act.type))
    walk(build_parser(), [])
    return found


NUMERIC_NARGS = _numeric_nargs_options()


def test_the_numeric_nargs_options_are_the_expected_ones():
    names = {(" ".join(p), o) for p, o, _, _ in NUMERIC_NARGS}
    assert {("scatter", "--region"), ("scatter", "--density-extent"), ("scatter", "--scale-range"),
            ("scatter", "--tile-of"), ("points region", "--region"), ("points measure", "--rect"),
            ("tiling", "--origin"), ("tiling", "--size"), ("texture preview", "--cells"),
            ("texture preview", "--origin")} <= names


@pytest.mark.parametrize("path, option, nargs, kind", NUMERIC_NARGS,
                         ids=[f"{' '.join(p)} {o}" for p, o, _, _ in NUMERIC_NARGS])
@pytest.mark.parametrize("text", ["-5e4", "-5", "-0.5", "-.5", "-1E+2", "-inf"])
def test_negative_numbers_after_options_parse(path, option, nargs, kind, text):
    parser = build_parser()
    sub = parser
    for name in path:  # the sub-command's own parser
        sub = next(a for a in sub._actions if isinstance(a.choices, dict)).choices[name]
    for act in sub._actions:  # parse this option alone
        act.required = False
    if kind is int and not text.lstrip("-").isdigit():
        text = "-5"
    n = 2 if nargs == "+" else nargs
    ns, rest = sub.parse_known_args([option, *([text] * n)])
    assert rest == [] and list(getattr(ns, option.lstrip("-").replace("-", "_"))) == [kind(text)] * n


def test_negative_region_runs_end_to_end(tmp_path, run):
    out = tmp_path / "neg.csv"
    rc, _, err = run(["scatter", "--region", "-5e4", "-5e4", "-4.999e4", "-4.999e4", "--spacing", "1", "--quiet",
                      "--out", out])
    assert rc == 0, err
    rows = out.read_text().splitlines()[1:]
    assert rows and all(-5e4 <= float(r.split(",")[0]) < -4.999e4 for r in rows)
    rc, _, err = run(["tiling", "--colors", "3", "--origin", "-7", "-3", "--size", "4", "4",
                      "--out", tmp_path / "t.npy"])
    assert rc == 0, err


@pytest.mark.parametrize("call, words", [
    (lambda: __import__("core.points.region", fromlist=["x"]).points_in_region(None, 0, 0, 10, 10, 1e-200), "range"),
    (lambda: __import__("core.points.region", fromlist=["x"]).points_in_region(None, 0, 0, 10, 10, 1e200), "range"),
    (lambda: __import__("core.points.region", fromlist=["x"]).points_in_region(None, 0, 0, 10, 10, float("nan")),
     "finite"),
    (lambda: __import__("core.points.region", fromlist=["x"]).points_in_region(None, 0, 0, 1e300, 1, 1), "too large"),
    (lambda: __import__("core.points.region", fromlist=["x"]).points_in_region(None, 0, 0, 10, 10, 1e-7,
                                                                               max_points=None), "any run"),
    (lambda: __import__("core.distribution", fromlist=["x"]).Distribution(
        [__import__("core.distribution", fromlist=["x"]).Layer("a", 1e-300)]), "range"),
    (lambda: __import__("core.distribution", fromlist=["x"]).Distribution(
        [__import__("core.distribution", fromlist=["x"]).Layer("a", 1.0)]).query(0, 0, 10, 10, band=1e-9), "bands"),
    (lambda: validate.spacing("1e-200"), "range"),
    (lambda: validate.number(10 ** 400, "x"), "too large"),
    (lambda: validate.whole(1.5, "n"), "whole"),
    (lambda: validate.whole(True, "n"), "whole"),
    (lambda: validate.seed(-1), "seed"),
    (lambda: validate.scale(float("inf")), "finite"),
    (lambda: validate.scale(0), "positive"),
    (lambda: validate.region(0, 0, 0, 1), "empty"),
    (lambda: validate.instances(float("inf")), "more than 1e308"),
])
def test_core_api_refuses_what_the_cli_refuses(call, words):
    with pytest.raises(CornerTilesError, match=words):
        call()


def test_validators_keep_accepted_values_unchanged():
    assert validate.spacing(0.7) == 0.7 and validate.spacing("1e-100") == 1e-100
    assert validate.region("-5e4", -5e4, 5e4, "5e4") == (-5e4, -5e4, 5e4, 5e4)
    assert validate.whole("12", "n") == 12 and validate.whole(np.int64(3), "n", 0, 3) == 3
    assert validate.bands(0.5, 0, 10) == 0.5 and validate.seed(2 ** 32 - 1) == 2 ** 32 - 1


# ----------------------------------------------------------------------------- outputs

@pytest.mark.parametrize("writer", WRITERS, indirect=True)
def test_existing_output_is_replaced_and_no_clobber_keeps_it(tmp_path, run, refused, writer):
    build, name = writer
    out = tmp_path / name
    out.write_bytes(b"earlier output")
    rc, _, err = run(build(out))
    assert rc == 0, err
    assert out.read_bytes() != b"earlier output"
    side = [name + ".json"] if name.endswith(".npy") and build(out)[0] == "scatter" else []  # the npy sidecar
    assert sorted(p.name for p in tmp_path.iterdir()) == [name, *side]
    out.write_bytes(b"earlier output")
    refused(tmp_path, build(out) + ["--no-clobber"], str(out), "already exists", "--no-clobber")
    assert out.read_bytes() == b"earlier output"
    fresh = tmp_path / ("new_" + name)
    rc, _, err = run(build(fresh) + ["--no-clobber"])
    assert rc == 0 and fresh.exists(), err


@pytest.mark.parametrize("writer", WRITERS, indirect=True)
def test_non_regular_outputs_are_refused(tmp_path, refused, writer):
    build, name = writer
    folder = tmp_path / "folder"
    folder.mkdir()
    refused(tmp_path, build(folder), "folder")
    refused(tmp_path, build(str(tmp_path / name) + "/"), "ends in '/'")
    if POSIX:
        fifo = tmp_path / ("fifo_" + name)
        os.mkfifo(fifo)
        refused(tmp_path, build(fifo), str(fifo), "named pipe (FIFO)")


@pytest.mark.skipif(not os.path.exists("/dev/null"), reason="needs /dev/null")
def test_a_device_is_never_replaced(tmp_path, refused):
    before = os.stat("/dev/null")
    refused(tmp_path, scatter("/dev/null", "--format", "csv"), "/dev/null", "a device")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino


@pytest.mark.parametrize("writer", WRITERS, indirect=True)
def test_symlinks_are_written_through(tmp_path, run, writer):
    build, name = writer
    real_dir = tmp_path / "real"
    real_dir.mkdir()
    target = real_dir / name
    target.write_bytes(b"old")
    link = tmp_path / ("link_" + name)
    link.symlink_to(target)
    rc, _, err = run(build(link))
    assert rc == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes() != b"old"
    assert sorted(p.name for p in real_dir.iterdir()) == [name]


def test_dangling_symlink_creates_its_target(tmp_path, run):
    link = tmp_path / "l.csv"
    link.symlink_to(tmp_path / "made.csv")
    rc, _, err = run(scatter(link))
    assert rc == 0, err
    assert link.is_symlink() and (tmp_path / "made.csv").read_text().startswith("x,y,")


def test_stdout(tmp_path, run, refused):
    rc, out, err = run(scatter("-"))
    assert rc == 0 and out.startswith("x,y,z,qw,qx,qy,qz,rotation,scale,layer,id\n") and err == ""
    ref = tmp_path / "ref.csv"
    assert run(scatter(ref))[0] == 0
    assert out == ref.read_text()
    rc, out, _ = run(scatter("-", "--format", "json"))
    assert rc == 0 and '"format": "corner-tiles-scatter"' in out
    rc, out, err = run(["points", "region", "--spacing", "1", *SMALL, "--out", "-"])
    assert rc == 0 and out.startswith("x,y,rank,tile\n") and "wrote" in err
    rc, out, err = run(["points", "optimize", "--method", "fpo", "--n", "8", "--out", "-"])
    assert rc == 0 and len(out.splitlines()) == 8 and "wrote stdout" in err
    rc, out, err = run(["packing", "--colors", "2", "--out", "-"])
    assert rc == 0 and out.startswith('{"format": "corner-tiles-packing"') and out.count("\n") == 1
    refused(tmp_path, ["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "16",
                       "--out", "-"], "--out -", "folder")
    assert list(tmp_path.iterdir()) == [ref]
    # binary npy to a pipe: tested through a real pipe (capsys has no binary stdout)
    r = subprocess.run([sys.executable, "-m", "core", "tiling", "--colors", "2", "--size", "3", "2", "--out", "-"],
                       cwd=ROOT, capture_output=True)
    assert r.returncode == 0 and r.stdout.startswith(b"\x93NUMPY")
    from io import BytesIO
    assert np.load(BytesIO(r.stdout)).shape == (2, 3)
    r = subprocess.run([sys.executable, "-m", "core", *scatter("-", "--format", "npy")], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("error: --out - --format npy") and r.stdout == ""


def test_long_file_names(tmp_path, run, refused):
    name_max = os.pathconf(tmp_path, "PC_NAME_MAX") if hasattr(os, "pathconf") else 255
    ok = tmp_path / ("a" * (name_max - 4) + ".csv")
    rc, _, err = run(scatter(ok))
    assert rc == 0, err
    assert [p.name for p in tmp_path.iterdir()] == [ok.name]
    too_long = tmp_path / ("b" * (name_max + 1 - 4) + ".csv")
    refused(tmp_path, scatter(too_long), str(too_long), f"{name_max + 1} bytes long", f"at most {name_max}")
    # the temporary name stays short whatever the target's name
    part = atomic._part_name("c" * 250, limit=name_max)
    assert len(part.encode()) <= 64 and atomic._PART_RE.match(part)


def test_unwritable_places(tmp_path, refused):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    refused(tmp_path, scatter(a_file / "o.csv"), str(a_file / "o.csv"), "is a file, not a folder")
    refused(tmp_path, scatter(tmp_path / "missing" / "o.csv"), "output folder", "does not exist")
    if Path("/proc/self").exists():  # a folder that refuses new files, even for root
        refused(tmp_path, scatter("/proc/o.csv"), "/proc/o.csv", "cannot write")
        refused(tmp_path, ["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "16",
                           "--out", "/proc/corner_set"], "/proc/corner_set", "cannot write")


def _failing_fdopen(code):
    real = os.fdopen

    class Failing:
        def __init__(self, fh):
            self.fh, self.n = fh, 0

        def write(self, data):
            self.n += len(data)
            if self.n > 300:
                raise OSError(code, os.strerror(code))
            return self.fh.write(data)

        def __getattr__(self, name):
            return getattr(self.fh, name)

    return lambda fd, *a, **k: Failing(real(fd, *a, **k))


@pytest.mark.parametrize("code, words", [(errno.ENOSPC, "the disk is full"),
                                         (errno.EFBIG, "file size limit"),
                                         (errno.EROFS, "read-only"),
                                         (errno.EIO, "input/output error")])
def test_write_errors_keep_the_earlier_output(tmp_path, refused, monkeypatch, code, words):
    out = tmp_path / "o.csv"
    out.write_text("earlier good output")
    monkeypatch.setattr(atomic.os, "fdopen", _failing_fdopen(code))
    refused(tmp_path, scatter(out), f"cannot write --out {out}", words)
    assert out.read_text() == "earlier good output"


@pytest.mark.skipif(not POSIX, reason="RLIMIT_FSIZE is POSIX")
def test_file_size_limit_in_a_real_process(tmp_path):
    out = tmp_path / "big.npy"
    out.write_bytes(b"earlier")

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    r = subprocess.run([sys.executable, "-m", "core", *scatter(out)[:-2], "--region", "0", "0", "60", "60",
                        "--out", str(out)], cwd=ROOT, capture_output=True, text=True, preexec_fn=limit)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0, r.stderr
    assert f"cannot write --out {out}" in r.stderr and "file size limit" in r.stderr
    assert out.read_bytes() == b"earlier" and sorted(p.name for p in tmp_path.iterdir()) == ["big.npy"]


def test_unexpected_errors_are_one_line_too(tmp_path, run, monkeypatch):
    import core.distribution as dist

    def boom(*a, **k):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(dist.Distribution, "query_rect", boom)
    rc, _, err = run(scatter(tmp_path / "o.npy"))
    line = err.strip()
    assert rc == 2 and line.startswith("error: internal error (ZeroDivisionError") and "\n" not in line
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- API outputs

def test_api_writers_raise_output_errors(tmp_path, tset):
    from core.tiling.packing import get_packing, write_packing_file
    from core.points import pointtiles_io
    from core.points.tiled import load_bundled
    from core.texture.tileset_io import read_tileset, write_tileset

    a_file = tmp_path / "f"
    a_file.write_text("x")
    ts = read_tileset(tset)
    for call in (lambda: write_tileset(ts, a_file / "set"),
                 lambda: write_tileset(ts, "/proc/corner_set") if Path("/proc/self").exists() else
                 write_tileset(ts, a_file / "x"),
                 lambda: pointtiles_io.save(load_bundled(2), a_file / "p.npz"),
                 lambda: write_packing_file(a_file / "p.json", get_packing(2), 2)):
        with pytest.raises(OutputError) as err:
            call()
        assert isinstance(err.value, OSError) and isinstance(err.value, CornerTilesError)
        assert "\n" not in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]
    out = tmp_path / "set"
    write_tileset(ts, out)
    with pytest.raises(OutputError, match="already exists"):
        write_tileset(ts, out, no_clobber=True)
    link = tmp_path / "set_link"
    link.symlink_to(out)
    write_tileset(ts, link)
    assert link.is_symlink() and (out / "tileset.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "set", "set_link"]


def test_a_failed_tile_set_write_keeps_the_earlier_set(tmp_path, tset, monkeypatch):
    from core.texture import tileset_io

    ts = tileset_io.read_tileset(tset)
    out = tmp_path / "set"
    tileset_io.write_tileset(ts, out)
    before = snapshot(tmp_path)

    def full(path, img):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tileset_io, "write_png", full)
    with pytest.raises(OutputError, match=f"cannot write {out}: the disk is full"):
        tileset_io.write_tileset(ts, out)
    assert snapshot(tmp_path) == before


# ----------------------------------------------------------------------------- signals and stale parts

def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_parts_of_dead_processes_are_cleaned_on_the_next_run(tmp_path, run):
    dead = _dead_pid()
    ours = f".o.csv~ct{dead}.{atomic._HOST}abcd.part"
    legacy = f".o.npy.part-{dead}"
    stale_dir = f".set~ct{dead}.{atomic._HOST}0123.ctdir"
    other_host = f".o.csv~ct{dead}.{'ffff' if atomic._HOST != 'ffff' else 'eeee'}abcd.part"
    alive = f".o.csv~ct1.{atomic._HOST}abcd.part"  # pid 1 exists
    user = ".o.csv.partial-notes"
    for name in (ours, legacy, other_host, alive, user):
        (tmp_path / name).write_text("x")
    (tmp_path / stale_dir).mkdir()
    (tmp_path / stale_dir / "color.png").write_text("x")
    rc, _, err = run(scatter(tmp_path / "o.csv"))
    assert rc == 0, err
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["o.csv", other_host, alive, user])


@pytest.mark.skipif(not POSIX, reason="signals are POSIX")
def test_sigkill_leaves_a_part_that_the_next_run_removes(tmp_path):
    out = tmp_path / "big.csv"
    out.write_text("earlier")
    proc = subprocess.Popen([sys.executable, "-m", "core", "scatter", "--region", "0", "0", "600", "600",
                             "--spacing", "0.5", "--force", "--quiet", "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not any(p.name.endswith(".part") and p.stat().st_size > 0 for p in tmp_path.iterdir()):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        proc.kill()
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.read_text() == "earlier" and len(list(tmp_path.iterdir())) == 2
    assert main(scatter(tmp_path / "small.csv")) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.csv", "small.csv"]


@pytest.mark.skipif(not POSIX, reason="signals are POSIX")
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_signal_while_streaming_to_a_pipe(sig):
    sig = getattr(signal, sig)
    proc = subprocess.Popen([sys.executable, "-m", "core", "scatter", "--region", "0", "0", "1000", "1000",
                             "--spacing", "0.5", "--force", "--quiet", "--out", "-"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout.read(1000)  # it is writing
        proc.send_signal(sig)
        proc.stdout.close()
        err = proc.stderr.read().decode()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    line = err.strip()
    # either the signal or the closed pipe ends it, with one line and no traceback
    assert proc.returncode in (128 + sig, 2) and line.startswith("error: ") and "\n" not in line, err


def test_main_restores_every_signal_handler(tmp_path):
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, getattr(signal, "SIGHUP", signal.SIGTERM))}
    assert main(scatter(tmp_path / "o.csv")) == 0
    assert main(scatter(tmp_path / "o.csv", "--spacing", "0")) == 2
    assert {s: signal.getsignal(s) for s in before} == before


# ----------------------------------------------------------------------------- a sweep: no tracebacks

SWEEP_VALUES = ["nan", "inf", "-inf", "1e-200", "1e200", HUGE, "-" + HUGE, "0", "-1", "1e-9", "abc", "1e400", "-0"]
SWEEP = [
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--spacing", v],
    lambda v: ["scatter", "--region", v, "0", "8", "8", "--spacing", "1"],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--spacing", "1", "--band", v],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--layer", "a:2", "--layer", f"b:1:0:{v}"],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--spacing", "1", "--scale-range", "1", v],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--spacing", "1", "--tile-of", "0", v],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--spacing", "1", "--max-points", v],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--spacing", "1", "--column", v],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--min-distance", v],
    lambda v: ["scatter", "--region", "0", "0", "8", "8", "--layer", f"a:min={v}"],
    lambda v: ["points", "region", "--region", "0", "0", "8", "8", "--spacing", v],
    lambda v: ["points", "region", "--region", "0", "0", v, "8", "--spacing", "1"],
    lambda v: ["tiling", "--colors", "3", "--size", v, "3"],
    lambda v: ["tiling", "--colors", "3", "--origin", v, "0", "--size", "3", "3"],
]


@pytest.mark.parametrize("make", SWEEP, ids=[f"sweep{i}" for i in range(len(SWEEP))])
def test_sweep_gives_success_or_one_clear_line(tmp_path, run, make):
    for v in SWEEP_VALUES:
        out = tmp_path / "o.npy"
        before = snapshot(tmp_path)
        rc, _, err = run([*make(v), "--out", out] + (["--quiet"] if make(v)[0] == "scatter" else []))
        assert rc in (0, 2), (v, err)
        assert "Traceback" not in err and "internal error" not in err, (v, err)
        if rc == 2:
            assert err.strip().startswith("error: ") and "\n" not in err.strip(), (v, err)
            assert snapshot(tmp_path) == before, v
        else:  # scatter's npy has its JSON sidecar beside it (docs/distribution.md)
            side = ["o.npy.json"] if make(v)[0] == "scatter" else []
            assert sorted(p.name for p in tmp_path.iterdir()) == ["o.npy", *side], v
            for p in tmp_path.iterdir():
                p.unlink()


@pytest.mark.skipif(not POSIX, reason="needs a pseudo-terminal")
def test_stdout_on_a_terminal_takes_text_but_not_binary():
    import pty

    def on_tty(argv):
        master, slave = pty.openpty()
        try:
            r = subprocess.run([sys.executable, "-m", "core", *argv], cwd=ROOT, stdout=slave,
                               stderr=subprocess.PIPE, text=True, timeout=60)
            os.close(slave)
            slave = None
            try:
                shown = os.read(master, 65536).decode(errors="replace")
            except OSError:
                shown = ""
            return r.returncode, shown, r.stderr
        finally:
            if slave is not None:
                os.close(slave)
            os.close(master)

    rc, shown, _ = on_tty(["scatter", "--region", "0", "0", "2", "2", "--spacing", "1", "--quiet", "--out", "-"])
    assert rc == 0 and shown.startswith("x,y,z,qw")
    rc, shown, err = on_tty(["tiling", "--colors", "2", "--size", "2", "2", "--out", "-"])
    assert rc == 2 and shown == "" and err.startswith("error: --out -: will not write binary data to a terminal")


def test_texture_build_outputs(tmp_path, run, refused):
    build = ["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "16", "--quiet"]
    out = tmp_path / "set"
    rc, _, err = run([*build, "--out", f"{out}/"])  # a folder name may end in '/'
    assert rc == 0, err
    before = snapshot(tmp_path)
    refused(tmp_path, [*build, "--seed", "2", "--no-clobber", "--out", out], str(out), "already exists")
    assert snapshot(tmp_path) == before
    link = tmp_path / "link"
    link.symlink_to(out)
    rc, _, err = run([*build, "--seed", "3", "--out", link])
    assert rc == 0, err
    assert link.is_symlink() and '"seed": 3' in (out / "tileset.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "set"]
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    refused(tmp_path, [*build, "--out", a_file], str(a_file), "not a folder")


def test_each_command_comes_from_the_module_the_map_names():
    # core.cli imports only the module of the command on the command line (start-up); the map must
    # name every command, and the module that really adds it
    import importlib

    import core.cli as cli

    full = next(a for a in build_parser()._actions if isinstance(a.choices, dict)).choices
    assert set(full) == set(cli.COMMAND_MODULES)
    for command, module in cli.COMMAND_MODULES.items():
        only = next(a for a in build_parser([command])._actions if isinstance(a.choices, dict)).choices
        assert command in only
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module, "core").add_parser(sub)
        assert set(sub.choices) == set(only)


def test_a_named_command_does_not_import_the_other_commands():
    import json

    code = ("import json, sys\nfrom core.cli import main\n"
            "try:\n    main(['points', 'measure', '--help'])\nexcept SystemExit:\n    pass\n"
            "sys.stdout = sys.__stdout__\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('core.') and m.endswith('.cli'))))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert json.loads(r.stdout.strip().splitlines()[-1]) == ["core.cli", "core.points.cli"]
