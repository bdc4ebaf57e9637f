# SPDX-License-Identifier: GPL-3.0-or-later
"""Fuzz the scripting API and the operators as a user would: bad numbers (inf, nan, negative, zero,
out of range), wrong types (numeric text such as "4" counts, as on the command line:
``core.validate``), unwritable and missing folders, a full disk, missing images, repeated
calls. Every case must give a CornerTilesError (API) or an ERROR report (operators) naming the
problem -- never another exception -- and leave the .blend as it was: the number of objects, meshes,
images, node groups and materials (and their names) is compared before and after each failing call.

docs/reliability.md ("Add-on and API") lists what is tried here and what the user gets.
"""

from __future__ import annotations

import errno
import importlib
import math
import os
import resource
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender

INF, NAN = float("inf"), float("nan")


def _data(bpy):
    d = bpy.data
    return {kind: sorted(x.name for x in getattr(d, kind))
            for kind in ("objects", "meshes", "images", "node_groups", "materials")}


def _gravel(size=96):
    import skimage.data
    return np.ascontiguousarray(skimage.data.gravel()[:size, :size])


def _plane(bpy, name="ground", size=2.0):
    me = bpy.data.meshes.new(name)
    h = size / 2
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    layer = me.uv_layers.new(name="UVMap")
    layer.data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    return ob


def _rock(bpy):
    me = bpy.data.meshes.new("rock")
    me.from_pydata([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [], [(0, 1, 2)])
    ob = bpy.data.objects.new("rock", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


@pytest.fixture(scope="module")
def tileset(bpy_module, tmp_path_factory):
    """A tiny tile set (C = 2, 16 px tiles), built once for the module."""
    from corner_tiles.addon import api
    return api.build_tileset(_gravel(), tmp_path_factory.mktemp("fuzz") / "set", colors=2, tile_size=16, gutter=2)


@pytest.fixture
def api(bpy_clean):
    from corner_tiles.addon import api
    return api


@pytest.fixture
def error():
    from corner_tiles.core.errors import CornerTilesError
    return CornerTilesError


def _blocker(tmp_path) -> Path:
    """A regular file: any path under it cannot be made, even as root (chmod does not stop root)."""
    f = tmp_path / "a_file"
    f.write_text("not a folder")
    return f


# ----------------------------------------------------------------------------- numbers

BUILD_BAD = [
    ({"colors": 1}, "number of colors"), ({"colors": 5}, "number of colors"), ({"colors": 8}, "number of colors"),
    ({"colors": 2.5}, "number of colors"), ({"colors": True}, "number of colors"),
    ({"colors": "three"}, "number of colors"),
    ({"colors": NAN}, "number of colors"), ({"tile_size": 15}, "tile size"), ({"tile_size": 17}, "tile size"),
    ({"tile_size": 0}, "tile size"), ({"tile_size": -16}, "tile size"), ({"tile_size": 4098}, "tile size"),
    ({"tile_size": INF}, "tile size"), ({"tile_size": 32.5}, "tile size"), ({"tile_size": "32px"}, "tile size"),
    ({"gutter": -1}, "gutter"), ({"gutter": 65}, "gutter"), ({"gutter": 1.5}, "gutter"), ({"gutter": None}, "gutter"),
    ({"seed": -1}, "seed"), ({"seed": 2 ** 24}, "seed"), ({"seed": 1.5}, "seed"), ({"seed": NAN}, "seed"),
    ({"seed": "one"}, "seed"), ({"out_dir": 5}, "out_dir"), ({"progress": "x"}, "progress"),
]


@pytest.mark.parametrize("kw,match", BUILD_BAD, ids=[f"{k}={v!r}" for (d, _m) in BUILD_BAD for k, v in d.items()])
def test_build_tileset_refuses_bad_numbers_before_reading(api, bpy_clean, error, tmp_path, kw, match):
    before = _data(bpy_clean)
    args = {"out_dir": tmp_path / "out", "colors": 2, "tile_size": 16, **kw}
    with pytest.raises(error, match=match):
        api.build_tileset(tmp_path / "not_read.png", **args)  # a missing file: the numbers are checked first
    assert _data(bpy_clean) == before and not (tmp_path / "out").exists()


MATERIAL_BAD = [
    ({"scale": INF}, "scale"), ({"scale": -INF}, "scale"), ({"scale": NAN}, "scale"), ({"scale": -1}, "scale"),
    ({"scale": 0}, "scale"), ({"scale": 1e-4}, "scale"), ({"scale": 1e6}, "scale"), ({"scale": "four"}, "scale"),
    ({"scale": None}, "scale"), ({"scale": True}, "scale"), ({"seed": -1}, "seed"), ({"seed": 2 ** 24}, "seed"),
    ({"seed": 1.5}, "seed"), ({"seed": NAN}, "seed"), ({"seed": "zero"}, "seed"), ({"seed": True}, "seed"),
    ({"live_seed": "yes"}, "live_seed"), ({"live_seed": None}, "live_seed"), ({"mode": "bogus"}, "mode"),
    ({"mode": 3}, "mode"), ({"name": 5}, "name"), ({"name": ""}, "name"),
    ({"probability": "w.png"}, "semi-stochastic"), ({"extent": (0, 0, 1, 1)}, "semi-stochastic"),
    ({"mode": "semi-stochastic"}, "probability"),
    ({"mode": "semi-stochastic", "probability": [np.ones((4, 4))] * 2, "extent": (0, 0, INF, 1)}, "extent"),
    ({"mode": "semi-stochastic", "probability": [np.ones((4, 4))] * 2, "extent": (1, 1, 0, 0)}, "extent"),
    ({"mode": "semi-stochastic", "probability": [np.zeros((4, 4))] * 2}, "zero everywhere"),
]


@pytest.mark.parametrize("kw,match", MATERIAL_BAD, ids=[repr(d)[:40] for d, _m in MATERIAL_BAD])
def test_add_tiling_material_refuses_bad_inputs_and_changes_nothing(api, bpy_clean, error, tileset, kw, match):
    bpy = bpy_clean
    ob = _plane(bpy)
    before = _data(bpy)
    with pytest.raises(error, match=match):
        api.add_tiling_material(ob, tileset, **{"mode": "stochastic", **kw})
    assert _data(bpy) == before and ob.active_material is None


def test_add_tiling_material_bad_targets_and_folders(api, bpy_clean, error, tileset, tmp_path):
    bpy = bpy_clean
    ob = _plane(bpy)
    before = _data(bpy)
    for target, folder, match in ((ob, None, "folder path"), (ob, 5, "folder path"),
                                  (ob, tmp_path / "gone", "tileset.json|tile set"),
                                  (ob, _blocker(tmp_path), "tileset.json|tile set"),
                                  (None, tileset, "material or a mesh"),
                                  ("Ground", tileset, "material or a mesh")):
        with pytest.raises(error, match=match):
            api.add_tiling_material(target, folder)
    assert _data(bpy) == before


def test_repeated_add_tiling_material_makes_one_node_and_one_group(api, bpy_clean, tileset):
    bpy = bpy_clean
    ob = _plane(bpy)
    nodes = {api.add_tiling_material(ob, tileset, mode="stochastic", live_seed=True, seed=s).name for s in (1, 2, 1)}
    assert len(nodes) == 1 and len(bpy.data.materials) == 1
    groups = [g for g in bpy.data.node_groups if g.get("corner_tiles_tileset")]
    assert len(groups) == 1 and ob.active_material.node_tree.nodes[nodes.pop()].inputs["Seed"].default_value == 1


SCATTER_BAD = [
    ({"spacing": INF}, "spacing"), ({"spacing": NAN}, "spacing"), ({"spacing": 0}, "spacing"),
    ({"spacing": -1}, "spacing"), ({"spacing": 1e-9}, "spacing"), ({"spacing": 1e7}, "spacing"),
    ({"spacing": "half"}, "spacing"), ({"spacing": None}, "spacing"), ({"spacing": True}, "spacing"),
    ({"spacing": 0.001}, "limit"), ({"seed": -1}, "seed"), ({"seed": 2 ** 24}, "seed"), ({"seed": NAN}, "seed"),
    ({"seed": 0.5}, "seed"), ({"seed": True}, "seed"), ({"align": NAN}, "align"), ({"align": 2}, "align"),
    ({"viewport_percent": INF}, "viewport"),
    ({"density": NAN}, "density"), ({"density": -0.1}, "density"), ({"density": True}, "density"),
    ({"scale_range": (NAN, 1)}, "scale_range"), ({"scale_range": (1, INF)}, "scale_range"),
    ({"scale_range": 3}, "scale_range"), ({"mode": "XY"}, "mode"), ({"rotation": 5}, "rotation"),
    ({"tiling": "bogus"}, "tiling must be one of"), ({"tiling": "semi-stochastic"}, "deterministic or stochastic"),
]


@pytest.mark.parametrize("kw,match", SCATTER_BAD, ids=[repr(d)[:40] for d, _m in SCATTER_BAD])
def test_add_scatter_refuses_bad_inputs_and_changes_nothing(api, bpy_clean, error, kw, match):
    bpy = bpy_clean
    ground, rock = _plane(bpy, size=100.0), _rock(bpy)
    before = _data(bpy)
    with pytest.raises(error, match=match):
        api.add_scatter(ground, rock, **{"spacing": 1.0, "tiling": "stochastic", **kw})
    assert _data(bpy) == before and len(ground.modifiers) == 0


# ----------------------------------------------------------------------------- files and folders

def test_build_into_unwritable_or_missing_folder_is_a_clear_error(api, bpy_clean, error, tmp_path):
    blocker = _blocker(tmp_path)
    for out in (blocker / "set", blocker / "deeper" / "set"):
        with pytest.raises(error, match=r"a_file/.*set: a part of the path is a file"):
            api.build_tileset(_gravel(), out, colors=2, tile_size=16)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # no temporary folder left


def _file_size_limit(limit: int):
    """A real 'file too large' fault (ulimit -f) for the writes made inside the ``with``."""
    class _Limit:
        def __enter__(self):
            self.old = resource.getrlimit(resource.RLIMIT_FSIZE)
            self.sig = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # else the process is killed
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, self.old[1]))

        def __exit__(self, *exc):
            resource.setrlimit(resource.RLIMIT_FSIZE, self.old)
            signal.signal(signal.SIGXFSZ, self.sig)
    return _Limit()


def test_build_on_a_full_disk_keeps_the_earlier_set(api, bpy_clean, error, tmp_path):
    out = tmp_path / "set"
    api.build_tileset(_gravel(), out, colors=2, tile_size=16, seed=1)
    good = {p.name: p.read_bytes() for p in out.iterdir()}
    with _file_size_limit(2048), pytest.raises(error, match=r"set: the file (would be|is) larger"):
        api.build_tileset(_gravel(), out, colors=2, tile_size=16, seed=2)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == good  # the earlier good set is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]   # and no temporary folder is left


def test_build_with_an_unwritable_cache_folder(api, bpy_clean, error, tmp_path, monkeypatch):
    from corner_tiles.addon import preferences

    blocker = _blocker(tmp_path)

    def cache_dir(context=None, create=True):
        path = blocker / "cache"
        if create:
            os.makedirs(path, exist_ok=True)
        return str(path)

    monkeypatch.setattr(preferences, "cache_dir", cache_dir)
    with pytest.raises(error, match=r"cannot make the cache folder .*: a part of the path is a file"):
        api.build_tileset(_gravel(), colors=2, tile_size=16)


def test_export_errors_and_atomic_replace(api, bpy_clean, error, tmp_path, monkeypatch):
    bpy = bpy_clean
    ob = _plane(bpy)
    blocker = _blocker(tmp_path)
    for path, fmt, match in ((blocker / "rows.csv", None, "is a file, not a folder"),
                             (tmp_path / "missing" / "rows.csv", None, "does not exist"),
                             (tmp_path, None, "unknown export format|folder"),
                             (str(tmp_path) + "/", None, "not a folder"),
                             (tmp_path / "rows.xlsx", None, "unknown export format"),
                             (tmp_path / "rows.csv", 3, "format"),
                             (5, None, "file path")):
        with pytest.raises(error, match=match):
            api.export_scatter_transforms(ob, path, format=fmt)
    out = tmp_path / "rows.npy"
    rows = np.zeros(50_000, api.EXPORT_DTYPE)
    rows["id"] = np.arange(len(rows))
    api.write_rows(rows, out)
    good = out.read_bytes()
    too_big = r"cannot write .*rows.npy: (the file (would be|is) larger|only part of the file)"
    with _file_size_limit(4096), pytest.raises(error, match=too_big):
        api.write_rows(rows[::-1].copy(), out)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "save", full)
    with pytest.raises(error, match=r"rows.npy: the disk is full"):
        api.write_rows(rows, out)
    assert out.read_bytes() == good  # the earlier good file is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "rows.npy"]  # no part file left
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "target.csv")
    api.write_rows(rows[:3], link)
    assert link.is_symlink() and (tmp_path / "target.csv").read_text().startswith("x,y,z")  # written through


def test_missing_images_are_named(api, bpy_clean, error, tileset, tmp_path):
    bpy = bpy_clean
    img = bpy.data.images.new("lost", 8, 8)
    img.source = "FILE"
    img.filepath = str(tmp_path / "lost.png")
    before = _data(bpy)
    with pytest.raises(error, match="'lost' has no pixels"):
        api.build_tileset(img, tmp_path / "out", colors=2, tile_size=16)
    with pytest.raises(error, match="no such file|does not exist|cannot read"):
        api.build_tileset(tmp_path / "missing.png", tmp_path / "out", colors=2, tile_size=16)
    ob = _plane(bpy)
    before = _data(bpy)
    with pytest.raises(error, match="lost|no such file|does not exist"):
        api.add_tiling_material(ob, tileset, mode="semi-stochastic", probability=[img, img])
    with pytest.raises(error, match="missing.png"):
        api.add_tiling_material(ob, tileset, mode="semi-stochastic", probability=str(tmp_path / "missing.png"))
    assert _data(bpy) == before and not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- limits agree

def test_limits_match_the_builder_and_the_node_groups(bpy_module):
    from corner_tiles.addon import limits, scatter_nodes
    from corner_tiles.core.texture import build
    from corner_tiles.shader_nodes import lattice_nodes

    assert limits.COLORS_MAX == build.MAX_TEXTURE_COLORS and limits.TILE_SIZE_MIN == build.MIN_TILE
    assert limits.SEED_MAX_NODES == lattice_nodes.SEED_MAX_NODES
    spacing = next(extra for name, _t, _d, extra in scatter_nodes.INPUTS if name == "Spacing")
    assert spacing["min_value"] == pytest.approx(limits.SPACING_MIN)
    assert [limits.snap_tile_size(v) for v in (0, 1, 15, 16, 17, 33, 4095, 5000)] == [0, 16, 16, 16, 18, 34, 4096, 4096]


# ----------------------------------------------------------------------------- the UI

def test_ui_fields_offer_only_what_the_build_takes(ui):
    bpy, addon = ui
    s = bpy.context.scene.corner_tiles
    rna = s.bl_rna.properties
    from corner_tiles.core.texture import build

    assert (rna["colors"].hard_min, rna["colors"].hard_max) == (2, build.MAX_TEXTURE_COLORS)
    s.colors = 8
    assert s.colors == 4
    for typed, kept in ((17, 18), (3, 16), (0, 0), (128, 128), (4095, 4096)):
        s.tile_size = typed
        assert s.tile_size == kept
    assert rna["material_scale"].hard_max == addon.limits.SCALE_MAX
    s.material_scale = INF
    assert math.isfinite(s.material_scale) and s.material_scale <= addon.limits.SCALE_MAX


def test_operator_errors_are_reports_in_ui_wording(ui, tmp_path, monkeypatch):
    bpy, addon = ui
    img = bpy.data.images.new("tiny", 24, 24)
    img.pixels.foreach_set(np.random.default_rng(1).random(24 * 24 * 4).astype(np.float32))
    img.pack()
    s = bpy.context.scene.corner_tiles
    s.image, s.colors, s.tile_size = img, 2, 32
    before = _data(bpy)
    with pytest.raises(RuntimeError) as exc:
        bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True)
    assert "too small for 32 px tiles" in str(exc.value) and "choose a smaller Tile Size" in str(exc.value)
    assert "--" not in str(exc.value)
    blocker = _blocker(tmp_path)
    monkeypatch.setattr(addon.preferences, "cache_dir", lambda context=None, create=True: str(blocker / "cache"))
    s.tile_size = 16
    with pytest.raises(RuntimeError, match=r"a_file/cache/tilesets/.*: a part of the path is a file"):
        bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True)
    assert _data(bpy) == before and not s.tileset_dir

    messages = importlib.import_module("corner_tiles.addon.messages")
    for script, ui_text in (("about 9 instances; use a larger spacing (or pass force=True)",
                             "(or raise the Instance Limit in the Scatter panel)"),
                            ("too small; use a smaller --tile-size", "choose a smaller Tile Size"),
                            ("cannot write x: the file is larger than this process may write (file size limit, "
                             "e.g. ulimit -f)", "(file size limit)")):
        out = messages.for_artist(script)
        assert ui_text in out and "force=" not in out and "--" not in out and "ulimit" not in out


def test_scatter_panel_refuses_a_tiny_spacing_and_explains_an_empty_one(ui):
    bpy, addon = ui
    ground, rock = _plane(bpy, size=10.0), _rock(bpy)
    mod = addon.scatter.add_scatter(ground, rock, spacing=1.0, tiling="stochastic")
    layer = ground.corner_tiles_scatter.layers[0]
    ids = {it.name: it.identifier for it in mod.node_group.interface.items_tree
           if getattr(it, "item_type", "SOCKET") == "SOCKET" and it.in_out == "INPUT"}
    ops = addon.layers
    import time

    t0 = time.perf_counter()
    layer.spacing = 1e-4  # typed into the panel: ~2e10 instances
    assert time.perf_counter() - t0 < 1.0
    assert layer.spacing == pytest.approx(1.0) and mod[ids["Spacing"]] == pytest.approx(1.0)  # not applied
    assert "Instance Limit" in layer.status and "not applied" in layer.status
    ground.corner_tiles_scatter.instance_limit = 10 ** 9  # the node group's cell limit still holds
    layer.spacing = 1e-3
    assert layer.spacing == pytest.approx(1.0) and "lattice cells" in layer.status
    layer.spacing = 0.5  # a good edit is applied and clears the message
    assert mod[ids["Spacing"]] == pytest.approx(0.5) and layer.status == ""
    layer.spacing = 1e6
    assert mod[ids["Spacing"]] == pytest.approx(1e6)
    assert ops.count_layer(ground, layer) == 0
    assert "larger than the surface" in ops.empty_reason(ground, layer)
    sys.path.insert(0, str(Path(__file__).parent))
    from types import SimpleNamespace

    from test_ui_panels import Layout

    layout = Layout(bpy)
    addon.panels.CORNER_TILES_PT_scatter.draw(SimpleNamespace(layout=layout), SimpleNamespace(object=ground))
    assert any("larger than the surface" in text for text in layout.texts()), layout.texts()
