# SPDX-License-Identifier: GPL-3.0-or-later
"""Golden values: outputs pinned across versions ("same seed, same world").

Every other exactness test compares two evaluations of the same code (numpy against the node
trees, a sub-region against a larger query), so a changed hash constant in ``core/tiling/formula.py``
would move every tiling and scatter while they all pass. These tests compare against values
stored in ``tests/golden/golden.json``: tile indices of fixed lattice windows for each mode and
C = 2..8 (stored as numbers, so a diff shows them), and sha256 digests of canonical bytes for
the region queries of each bundled point tile set, a small texture build and the scatter CLI.

Changing any of them is a deliberate, versioned act: bump the version, write in CHANGELOG.md what
moved and why, then regenerate with ``CORNER_TILES_WRITE_GOLDEN=1 .venv/bin/python -m pytest -q
tests/test_golden.py`` and commit the new golden file with the CHANGELOG entry.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from core.cli import main

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden" / "golden.json"
WRITE = bool(os.environ.get("CORNER_TILES_WRITE_GOLDEN"))
COLORS = (2, 3, 4, 5, 6, 7, 8)
MODES = ("deterministic", "stochastic", "semi")
POINT_SETS = (("c2_fpo", 2, "fpo"), ("c2_ccvt", 2, "ccvt"), ("c3_fpo", 3, "fpo"))

HOW_TO_CHANGE = (
    "Golden values pin what users get from a seed ('same seed, same world'). Changing one is a "
    "deliberate, versioned act: bump the version, record in CHANGELOG.md what changed and why, then "
    "regenerate tests/golden/golden.json with CORNER_TILES_WRITE_GOLDEN=1 and commit both together.")


def sha256(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype.str).encode() + str(a.shape).encode())  # canonical: dtype, shape, bytes
        h.update(a.tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- what is pinned

def probability_images(colors: int) -> np.ndarray:
    """Fixed per-color weight images (4 x 5 px) for the semi-stochastic mode, from integers only."""
    y, x = np.mgrid[0:4, 0:5]
    return np.stack([((x * (k + 2) + y * (k + 1) + k) % 5 + 1).astype(np.float64) for k in range(colors)])


def tile_window(colors: int, mode: str, origin=(-5, 3), size=(8, 6), seed=7) -> np.ndarray:
    from core.tiling.lattice import ProbabilityMap, tile_grid

    prob = None
    if mode == "semi":
        i0, j0 = origin
        prob = ProbabilityMap(probability_images(colors), (i0, j0, i0 + size[0] + 1, j0 + size[1] + 1))
    return tile_grid(origin[0], origin[1], size[0], size[1], colors, mode, seed, prob)


def region_query(name: str, colors: int, method: str, mode: str):
    from core.points.region import points_in_region
    from core.points.tiled import load_bundled

    pt = load_bundled(colors, method)
    pts, ids = points_in_region(pt, -3.5, 2.25, 17.0, 11.0, 0.7, seed=5, mode=mode, return_ids=True)
    return pts, ids


def synthetic_example() -> np.ndarray:
    """A 96 px gray example from a closed formula (no image file, no random generator)."""
    y, x = np.mgrid[0:96, 0:96]
    return ((np.sin(x * 0.37) * np.cos(y * 0.23) + np.sin((x + 2 * y) * 0.11)) * 60 + 128).astype(np.uint8)


def texture_atlas(colors: int, tile: int) -> np.ndarray:
    from core.texture.build import build_tileset, load_example

    ts = build_tileset([load_example(synthetic_example()[:, :, None], name="synthetic")], colors, tile,
                       gutter=2, seed=3)
    return ts.images["color"]


SCATTER_CASES = {
    "scatter_layers_npy": (["--region", "-10", "-5", "30", "25", "--layer", "trees:6:1", "--layer", "bushes:2:2",
                            "--layer", "grass:0.7:3"], "out.npy"),
    "scatter_stochastic_csv": (["--region", "-5e1", "-2.5", "-1e1", "12.75", "--spacing", "0.9", "--seed", "11",
                                "--mode", "stochastic", "--method", "ccvt", "--scale-range", "0.5", "2"], "out.csv"),
}


def scatter_output(tmp_path, name: str) -> bytes:
    args, file = SCATTER_CASES[name]
    out = tmp_path / file
    assert main(["scatter", *args, "--out", str(out), "--quiet"]) == 0
    return out.read_bytes()


def compute(name: str, tmp_path):
    """The current value of one golden entry (JSON-able)."""
    kind, _, rest = name.partition(":")
    if kind == "tiles":
        mode, c = rest.split("/")
        return tile_window(int(c), mode).astype(int).tolist()
    if kind == "tiles_far":
        mode, c = rest.split("/")
        return tile_window(int(c), mode, origin=(1_000_003, -2_000_001), size=(5, 3), seed=4_000_000_000
                           ).astype(int).tolist()
    if kind == "region":
        set_name, mode = rest.split("/")
        _, c, method = next(p for p in POINT_SETS if p[0] == set_name)
        pts, ids = region_query(set_name, c, method, mode)
        return {"count": int(len(ids)), "sha256": sha256(pts, ids)}
    if kind == "texture":
        c, t = (int(v) for v in rest.split("/"))
        atlas = texture_atlas(c, t)
        return {"shape": list(atlas.shape), "sha256": sha256(atlas)}
    if kind == "scatter":
        data = scatter_output(tmp_path, rest)
        return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    raise KeyError(name)


NAMES = ([f"tiles:{m}/{c}" for m in MODES for c in COLORS]
         + [f"tiles_far:{m}/{c}" for m in ("deterministic", "stochastic") for c in (2, 4)]
         + [f"region:{s[0]}/{m}" for s in POINT_SETS for m in ("deterministic", "stochastic")]
         + ["texture:2/16", "texture:3/16"]
         + [f"scatter:{n}" for n in SCATTER_CASES])


# ----------------------------------------------------------------------------- the tests

def _stored() -> dict:
    if not GOLDEN.exists():
        return {"version": None, "values": {}}
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", NAMES)
def test_golden_value(name, tmp_path):
    value = compute(name, tmp_path)
    if WRITE:
        doc = _stored()
        if not doc.get("version"):
            doc["version"] = re.search(r'^version = "([^"]+)"', (ROOT / "blender_manifest.toml").read_text(),
                                       re.M).group(1)
        doc.setdefault("values", {})[name] = value
        GOLDEN.parent.mkdir(exist_ok=True)
        lines = [f"  {json.dumps(k)}: {json.dumps(v, separators=(',', ':'))}" for k, v in sorted(doc["values"].items())]
        GOLDEN.write_text('{\n "version": %s,\n "values": {\n%s\n }\n}\n'
                          % (json.dumps(doc["version"]), ",\n".join(lines)))
        pytest.skip("golden value written")
    stored = _stored()["values"]
    assert name in stored, f"no golden value for {name!r}. {HOW_TO_CHANGE}"
    assert value == stored[name], (
        f"the golden value {name!r} changed: stored {json.dumps(stored[name])[:300]}, now "
        f"{json.dumps(value)[:300]}. {HOW_TO_CHANGE}")


def test_golden_values_are_deterministic_within_a_run(tmp_path):
    """Two evaluations agree (so a golden mismatch is a real change, not noise)."""
    for name in ("texture:2/16", "scatter:scatter_layers_npy", "region:c2_fpo/stochastic", "tiles:semi/3"):
        a, b = compute(name, tmp_path / "a"), compute(name, tmp_path / "b")
        assert a == b, name


@pytest.fixture(autouse=True)
def _folders(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()


def test_golden_file_is_small_and_its_version_is_in_the_changelog():
    doc = _stored()
    assert GOLDEN.stat().st_size < 64_000
    assert set(doc["values"]) == set(NAMES), "golden.json and the test's cases differ: " + HOW_TO_CHANGE
    changelog = (ROOT / "CHANGELOG.md").read_text()
    version = doc["version"]
    assert version and re.search(rf"^## {re.escape(version)}\b", changelog, re.M), (
        f"golden values are versioned ({version}); CHANGELOG.md needs a '## {version}' entry. {HOW_TO_CHANGE}")


def test_a_changed_value_is_reported_with_the_changelog_rule(tmp_path, monkeypatch):
    """The failure message says how to change golden values (guards the message itself)."""
    import core.tiling.lattice as lattice

    real = lattice.tile_grid
    monkeypatch.setattr(lattice, "tile_grid", lambda *a, **k: real(*a, **k) + 1)
    with pytest.raises(AssertionError, match="CHANGELOG.md"):
        if not WRITE:
            test_golden_value("tiles:deterministic/2", tmp_path)
        else:
            raise AssertionError("CHANGELOG.md")
