# SPDX-License-Identifier: GPL-3.0-or-later
"""Run the Blender tests on every supported Blender: ``make test-blender-matrix``.

    .venv/bin/python tools/blender_matrix.py                  # every version in VERSIONS, then cross-version
    .venv/bin/python tools/blender_matrix.py --versions 4.2.23
    .venv/bin/python tools/blender_matrix.py --write-docs     # also refresh the table in docs/install.md

For each version: a venv of its own under ``.venv-blender/<version>`` (kept between runs; rebuilt
when requirements.txt or the version's pins change) with ``bpy`` from PyPI, the numpy that Blender
release bundles, and the project's other pins; then ``pytest -m blender`` (the bpy tests, the
installed-zip tests included). Last, the files the older versions saved (a material and a scatter,
with their renders) are opened and rendered by the newest version (``tests/test_cross_version.py``).

Blender 4.2's bpy module crashes at interpreter exit (signal 11) once an add-on has been enabled, after
the tests have run. A run counts as passed only if pytest's JUnit report exists, counts more than
zero tests and no failure or error; the crash at exit is then reported, not hidden, and not a failure.
A crash before the report is written, a missing bpy or an empty run fails.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENVS = ROOT / ".venv-blender"
OUT = ROOT / "out" / "matrix"
DOC = ROOT / "docs" / "install.md"

# Blender version -> the numpy that release bundles (bpy from PyPI pins it, except 4.2, whose
# wheel pins none: Blender 4.2's own Python ships numpy 1.24.3). Oldest first; the newest is the
# project's main pin and reads the files the older ones save.
VERSIONS = {
    "4.2.23": "1.24.3",
    "4.5.18": "1.26.4",
    "5.0.1": "1.26.4",
}
CRASH_AT_EXIT = {139, -11}  # SIGSEGV as a shell / Python reports it


def _req_pins() -> list[str]:
    """requirements.txt without bpy and numpy (each version brings its own), without ruff (lint only, runs in
    the project venv) and without trailing comments (pip takes each pin as an argument)."""
    lines = (ROOT / "requirements.txt").read_text().splitlines()
    pins = [ln.split("#", 1)[0].strip() for ln in lines]
    return [pin for pin in pins if pin and pin.split("==")[0].strip() not in ("bpy", "numpy", "ruff")]


def main_bpy_pin() -> str:
    """The bpy version requirements.txt pins (the project venv's Blender)."""
    for ln in (ROOT / "requirements.txt").read_text().splitlines():
        if ln.strip().startswith("bpy=="):
            return ln.split("==", 1)[1].strip()
    return ""


def venv_python(version: str) -> Path:
    return VENVS / version / "bin" / "python"


def ensure_venv(version: str, numpy_version: str, boot: str) -> Path:
    """The venv of ``version`` with its pins installed (cached by a stamp of the pins)."""
    pins = [f"bpy=={version}", f"numpy=={numpy_version}", *_req_pins()]
    stamp_name = ".installed-" + hashlib.sha1("\n".join(pins).encode()).hexdigest()[:12]
    venv = VENVS / version
    py = venv_python(version)
    if (venv / stamp_name).exists() and py.exists():
        return py
    print(f"[matrix] {version}: setting up {venv.relative_to(ROOT)} ({', '.join(pins[:2])})", flush=True)
    if not py.exists():
        subprocess.run([boot, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", *pins], check=True)
    for old in venv.glob(".installed-*"):
        old.unlink()
    (venv / stamp_name).touch()
    return py


def junit_counts(path: Path) -> dict | None:
    """tests / failures / errors / skipped of a pytest JUnit report, or None if unreadable."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    suites = [root] if root.tag == "testsuite" else list(root.iter("testsuite"))
    keys = ("tests", "failures", "errors", "skipped")
    return {k: sum(int(s.get(k, 0)) for s in suites) for k in keys}


def judge(rc: int, counts: dict | None) -> tuple[bool, str]:
    """(passed, note) of one pytest run from its exit code and JUnit counts."""
    if counts is None:
        return False, f"no test report (pytest exit {rc})"
    if counts["tests"] == 0:
        return False, "ran no test"
    bad = counts["failures"] + counts["errors"]
    if bad:
        return False, f"{counts['failures']} failed, {counts['errors']} errors"
    if rc == 0:
        return True, ""
    if rc in CRASH_AT_EXIT:
        return True, "bpy crashed at interpreter exit after a passing run (bpy 4.2 module bug)"
    return False, f"pytest exit {rc} with a passing report"


def run_pytest(py: Path, version: str, args: list[str], env_extra: dict) -> dict:
    OUT.mkdir(parents=True, exist_ok=True)
    report = OUT / f"{version}-{env_extra.get('CT_MATRIX_STEP', 'tests')}.xml"
    report.unlink(missing_ok=True)
    env = dict(os.environ, **env_extra)
    cmd = [str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}", *args]
    print(f"[matrix] {version}: {' '.join(cmd[1:])}", flush=True)
    t0 = time.monotonic()
    rc = subprocess.run(cmd, cwd=ROOT, env=env).returncode
    counts = junit_counts(report)
    ok, note = judge(rc, counts)
    return {"version": version, "ok": ok, "note": note, "rc": rc, "seconds": round(time.monotonic() - t0),
            **(counts or {})}


def blender_numpy(py: Path) -> str:
    res = subprocess.run([str(py), "-c", "import numpy; print(numpy.__version__)"], capture_output=True, text=True)
    return res.stdout.strip() or "?"


def table(results: list[dict]) -> str:
    rows = ["| Blender (bpy) | numpy | Blender tests | cross-version | result |",
            "|---|---|---|---|---|"]
    for r in results:
        cross = r.get("cross")
        cross_txt = "-" if cross is None else (f"opens files of {cross['from']}: "
                                               f"{'ok' if cross['ok'] else 'FAILED ' + cross['note']}")
        bad = r.get("failures", 0) + r.get("errors", 0)
        tests = (f"{r['tests'] - r['skipped'] - bad} passed, {bad} failed, {r['skipped']} skipped" if "tests" in r
                 else r["note"] or "-")
        result = "ok" if r["ok"] and (cross is None or cross["ok"]) else "FAILED"
        if r["note"]:
            result += f" ({r['note']})"
        rows.append(f"| {r['version']} | {r['numpy']} | {tests} | {cross_txt} | {result} |")
    return "\n".join(rows)


def write_docs(results: list[dict]) -> None:
    text = DOC.read_text()
    begin, end = "<!-- matrix:begin -->", "<!-- matrix:end -->"
    if begin not in text or end not in text:
        raise SystemExit(f"error: {DOC} has no {begin} ... {end} block for the table")
    stamp = time.strftime("%Y-%m-%d")
    block = f"{begin}\nTested by `make test-blender-matrix` on {stamp} (linux-x64):\n\n{table(results)}\n{end}"
    head, rest = text.split(begin, 1)
    DOC.write_text(head + block + rest.split(end, 1)[1])
    print(f"[matrix] table written to {DOC.relative_to(ROOT)}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--versions", nargs="+", default=list(VERSIONS), metavar="X.Y.Z",
                    help=f"Blender versions to test (default: {' '.join(VERSIONS)})")
    ap.add_argument("--boot", default="python3.11", help="Python 3.11 used to create the venvs")
    ap.add_argument("--write-docs", action="store_true", help="refresh the tested-versions table in docs/install.md")
    ap.add_argument("--skip-main-tests", action="store_true",
                    help="do not rerun the Blender tests on the main bpy pin (make test ran them)")
    ap.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = ap.parse_args(argv)
    unknown = [v for v in args.versions if v not in VERSIONS]
    if unknown:
        ap.error(f"unknown Blender version {', '.join(unknown)}; supported: {', '.join(VERSIONS)}")
    versions = [v for v in VERSIONS if v in args.versions]  # oldest first
    newest = list(VERSIONS)[-1]
    results = []
    main_pin = main_bpy_pin()
    for v in versions:
        if v == main_pin:  # the project venv (make venv) already has it
            py = ROOT / ".venv" / "bin" / "python"
            if not py.exists():
                ap.error("no .venv: run `make venv` first (the matrix uses it for bpy " + v + ")")
            if args.skip_main_tests:
                results.append({"version": v, "ok": True, "note": "Blender tests: run by make test",
                                "numpy": blender_numpy(py)})
                continue
        else:
            try:
                py = ensure_venv(v, VERSIONS[v], args.boot)
            except (subprocess.CalledProcessError, OSError) as exc:
                results.append({"version": v, "ok": False, "note": f"could not set up bpy {v}: {exc}",
                                "numpy": "?"})
                continue
        saved = OUT / "saved" / v
        r = run_pytest(py, v, ["-m", "blender", "tests", *args.pytest_args],
                       {"CT_MATRIX_SAVE_DIR": str(saved), "CT_MATRIX_STEP": "tests"})
        r["numpy"] = blender_numpy(py)
        results.append(r)
    older = [r["version"] for r in results if r["version"] != newest and r["ok"]]
    if newest in versions and older:
        py = ROOT / ".venv" / "bin" / "python" if newest == main_pin else venv_python(newest)
        for r in results:
            if r["version"] == newest:
                dirs = os.pathsep.join(str(OUT / "saved" / v) for v in older)
                c = run_pytest(py, newest, ["tests/test_cross_version.py"],
                               {"CT_MATRIX_OPEN_DIRS": dirs, "CT_MATRIX_STEP": "cross"})
                r["cross"] = {"from": ", ".join(older), "ok": c["ok"], "note": c["note"]}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "results.json").write_text(json.dumps(results, indent=1))
    print("\n" + table(results))
    if args.write_docs:
        write_docs(results)
    failed = [r["version"] for r in results if not r["ok"] or not r.get("cross", {"ok": True})["ok"]]
    if failed:
        print(f"\nerror: the Blender tests failed on {', '.join(failed)}", file=sys.stderr)
        return 1
    print(f"\nBlender {', '.join(r['version'] for r in results)}: all passed")
    print(f"matrix: {len(results)} passed, 0 failed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
