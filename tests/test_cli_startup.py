# SPDX-License-Identifier: GPL-3.0-or-later
"""The CLI starts light: building the parser and answering a small request load no heavy library.

Start-up time itself is measured by the benchmarks (bench/points.py, bench/distribution.py), not
here; these tests pin what makes it short: the modules a request never uses are not imported
(package ``__init__`` files resolve their public names lazily, sub-command modules import their
numerical dependencies where they use them).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("scipy.signal", "scipy.stats", "scipy.optimize", "scipy.interpolate", "skimage")

_PROBE = """
import json, sys
from core.cli import main
argv = json.loads(sys.argv[1])
try:
    code = main(argv)
except SystemExit as exc:
    code = exc.code
sys.stdout = sys.__stdout__
print(json.dumps({"code": code, "modules": sorted(m for m in sys.modules)}))
"""


def _modules_after(argv, tmp_path) -> tuple[int, set]:
    r = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv)], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    last = r.stdout.strip().splitlines()[-1]
    out = json.loads(last)
    return out["code"], set(out["modules"])


def _loaded(modules: set, names) -> list:
    return [n for n in names if any(m == n or m.startswith(n + ".") for m in modules)]


@pytest.mark.parametrize("argv", [["--help"], ["tiling", "--help"], ["points", "region", "--help"],
                                  ["points", "optimize", "--help"], ["texture", "preview", "--help"],
                                  ["texture", "build", "--help"], ["scatter", "--help"]])
def test_help_loads_no_heavy_library(argv, tmp_path):
    code, modules = _modules_after(argv, tmp_path)
    assert code == 0
    assert _loaded(modules, HEAVY) == []


def test_a_small_tiling_request_loads_no_scipy(tmp_path):
    out = tmp_path / "t.npy"
    code, modules = _modules_after(["tiling", "--colors", "2", "--size", "4", "4", "--out", str(out)], tmp_path)
    assert code == 0 and out.is_file()
    assert _loaded(modules, ("scipy", "skimage")) == []


def test_a_small_scatter_request_loads_no_signal_processing(tmp_path):
    out = tmp_path / "s.csv"
    code, modules = _modules_after(["scatter", "--region", "0", "0", "5", "5", "--spacing", "1", "--out", str(out),
                                    "--quiet"], tmp_path)
    assert code == 0 and out.stat().st_size > 0
    assert _loaded(modules, HEAVY) == []


def test_lazy_package_names_are_the_module_objects():
    import core.points
    import core.texture
    from core.points.measures import measure
    from core.texture.build import build_tileset

    assert core.texture.build_tileset is build_tileset and core.points.measure is measure
    assert core.texture.preview.render is core.texture.render  # submodules resolve as attributes
    assert set(core.texture.__all__) <= set(dir(core.texture))
    with pytest.raises(AttributeError):
        core.texture.no_such_name
