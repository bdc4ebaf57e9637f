# SPDX-License-Identifier: GPL-3.0-or-later
"""The example scripts run (as Blender would run them, with arguments after ``--``)."""

from __future__ import annotations

import os
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender
ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def _texture(tmp_path, name="brick"):
    import skimage.data
    from corner_tiles.core.texture.imageio import write_png
    path = tmp_path / f"{name}.png"
    write_png(path, np.ascontiguousarray(getattr(skimage.data, name)()[:160, :160])[:, :, None])
    return path


def _run_script(monkeypatch, script, *args):
    """Run ``examples/<script>`` in this process with Blender's argv layout."""
    monkeypatch.setattr(sys, "argv", ["blender", "-b", "-P", str(EXAMPLES / script), "--", *map(str, args)])
    runpy.run_path(str(EXAMPLES / script), run_name="__main__")


def _ground(bpy, name="Ground", size=10.0):
    me = bpy.data.meshes.new(name)
    h = size / 2
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    uv = me.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def test_script_material(bpy_clean, tmp_path, monkeypatch, capsys):
    bpy = bpy_clean
    tex = _texture(tmp_path)
    _run_script(monkeypatch, "script_material.py", "--texture", tex, "--colors", 2, "--tile-size", 32, "--gutter", 2,
                "--tileset", tmp_path / "set", "--scale", 5, "--save", tmp_path / "m.blend")
    out = capsys.readouterr().out
    assert "uses node group" in out and (tmp_path / "set" / "tileset.json").is_file()
    assert (tmp_path / "m.blend").is_file()
    ob = bpy.data.objects["Ground"]  # the empty scene got a new ground plane
    nodes = ob.active_material.node_tree.nodes
    group = next(n for n in nodes if n.bl_idname == "ShaderNodeGroup")
    assert group.inputs["Scale"].default_value == 5.0
    assert all(img.packed_file is not None for img in bpy.data.images if img.get("corner_tiles_group"))


def test_script_material_error_is_one_line(bpy_clean, tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit) as exc:
        _run_script(monkeypatch, "script_material.py", "--texture", tmp_path / "missing.png")
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "missing.png" in err and "\n" not in err


def test_script_scatter_exports(bpy_clean, tmp_path, monkeypatch, capsys):
    _run_script(monkeypatch, "script_scatter.py", "--size", 6, "--spacing", 0.5, "--seed", 1,
                "--export", tmp_path / "t.npy")
    rows = np.load(tmp_path / "t.npy")
    out = capsys.readouterr().out
    assert f"exported {len(rows)} transforms" in out and f": {len(rows)} instances" in out
    assert len(rows) > 50 and (np.abs(rows["x"]) <= 3).all() and (np.abs(rows["y"]) <= 3).all()


def test_render_tiled_under_bpy_with_blend(bpy_clean, tmp_path):
    bpy = bpy_clean
    _ground(bpy, "Floor")
    bpy.data.objects.new("Empty", None)  # not a mesh: ignored
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    tex = _texture(tmp_path)
    out = tmp_path / "out.png"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    r = subprocess.run([sys.executable, str(EXAMPLES / "render_tiled.py"), "--blend", str(blend),
                        "--texture", str(tex), "--out", str(out), "--colors", "2", "--tile-size", "32", "--gutter", "2",
                        "--tileset", str(tmp_path / "set"), "--resolution", "160", "96", "--samples", "4",
                        "--save", str(tmp_path / "textured.blend")],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "textured 'Floor'" in r.stdout
    from corner_tiles.core.texture.imageio import read_image
    img = read_image(out).astype(float)
    assert img.shape[:2] == (96, 160)
    # the ground fills the lower part of the view with the brick texture: strong local contrast
    lower = img[60:, :, 0]
    assert lower.std() > 10 and np.abs(np.diff(lower, axis=1)).mean() > 3
    # the saved scene has the material with the packed atlas
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "textured.blend"))
    mat = bpy.data.objects["Floor"].active_material
    assert any(n.bl_idname == "ShaderNodeGroup" for n in mat.node_tree.nodes)
    assert any(i.packed_file is not None for i in bpy.data.images)


def test_render_tiled_without_a_mesh_says_so(bpy_clean, tmp_path, monkeypatch):
    with pytest.raises(SystemExit) as exc:
        _run_script(monkeypatch, "render_tiled.py", "--texture", _texture(tmp_path), "--out", tmp_path / "o.png")
    assert "no mesh with a UV map" in str(exc.value.code)
    assert not (tmp_path / "o.png").exists()
