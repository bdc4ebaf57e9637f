# SPDX-License-Identifier: GPL-3.0-or-later
"""``pip install .`` gives the pure-Python core as ``corner_tiles.core`` and a ``corner-tiles`` command.

The wheel is built from this checkout (pip, build isolation: setuptools comes from the package index
like every other requirement) and unpacked beside nothing else of the repository; the core must then
import without bpy, find its bundled data and answer CLI requests.
"""

from __future__ import annotations

import configparser
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_core_package_is_in_the_wheel_list():
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    on_disk = {"corner_tiles"} | {"corner_tiles." + ".".join(p.parent.relative_to(ROOT).parts)
                                  for p in (ROOT / "core").rglob("__init__.py")}
    assert listed == on_disk


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # build from a copy: setuptools writes build/ and *.egg-info next to the sources
    src = out / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE", "__init__.py"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "core", src / "core", ignore=shutil.ignore_patterns("__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out), str(src)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = out.glob("corner_tiles-*.whl")
    site = out / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    return site


def _run(site: Path, *args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run([sys.executable, *args], cwd=cwd or site.parent, env=env, capture_output=True,
                          text=True, timeout=300)


def test_the_wheel_holds_the_core_and_no_blender_code(installed):
    names = {p.relative_to(installed).as_posix() for p in installed.rglob("*") if p.is_file()}
    assert "corner_tiles/core/cli.py" in names and "corner_tiles/core/data/pointtiles_c2_fpo.npz" in names
    assert not any(n.startswith(("corner_tiles/addon/", "corner_tiles/shader_nodes/", "corner_tiles/tests/"))
                   for n in names)
    (info,) = installed.glob("corner_tiles-*.dist-info")
    entry = configparser.ConfigParser()
    entry.read(info / "entry_points.txt")
    assert entry["console_scripts"]["corner-tiles"] == "corner_tiles.core.cli:main"


def test_the_installed_core_imports_without_bpy_and_answers_the_cli(installed, tmp_path):
    probe = ("import sys; import corner_tiles.core.cli as c; "
             "assert 'bpy' not in sys.modules; print(c.__file__)")
    r = _run(installed, "-c", probe)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).is_relative_to(installed)
    out = tmp_path / "s.csv"
    r = _run(installed, "-c", "import sys; from corner_tiles.core.cli import main; sys.exit(main())", "scatter",
             "--region", "0", "0", "8", "8", "--spacing", "1", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = out.read_text().splitlines()
    assert rows[0].startswith("x,y") and len(rows) > 40
    # the same rows as the checkout's own CLI
    ref = tmp_path / "ref.csv"
    r = subprocess.run([sys.executable, "-m", "core", "scatter", "--region", "0", "0", "8", "8", "--spacing", "1",
                        "--out", str(ref), "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert ref.read_text() == out.read_text()


def test_the_installed_package_runs_on_a_local_dask_cluster(installed, tmp_path):
    """Workers import the tasks under the installed name (corner_tiles.core), not a checkout's core."""
    pytest.importorskip("distributed", reason="dask and distributed are optional extras (requirements-extras.txt)")
    args = ["scatter", "--region", "0", "0", "40", "30", "--layer", "trees:4:1", "--layer", "grass:1:2", "--quiet"]
    out = tmp_path / "parts"
    r = _run(installed, "-c", "import sys; from corner_tiles.core.cli import main; sys.exit(main())", *args,
             "--dask", "local:2", "--parts", "3", "--out", f"{out}/")
    assert r.returncode == 0, r.stderr[-3000:]
    ref = tmp_path / "ref.npy"
    r = subprocess.run([sys.executable, "-m", "core", *args, "--out", str(ref)], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    parts = sorted(out.glob("part-*.npy"))
    assert len(parts) == 3
    import numpy as np

    whole = np.load(ref)
    joined = np.concatenate([np.load(p) for p in parts])
    assert joined.tobytes() == whole.tobytes()
