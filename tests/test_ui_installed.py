# SPDX-License-Identifier: GPL-3.0-or-later
"""The operators of the *installed* extension, headless: build the linux zip, install it with
``extensions.package_install_files`` in a fresh Blender session (a subprocess with its own user
folder), and click through what an artist does -- build a tile set from a packed image, add it to
a material, scatter rocks, undo -- then uninstall and check no operator or panel is left.

This is where relative imports, the ``bl_ext.user_default.corner_tiles`` package name and the
extension's own cache folder meet the UI code.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SESSION = r"""
import json, os, sys
import bpy, numpy as np

zip_path = sys.argv[1]
PKG = "bl_ext.user_default.corner_tiles"
out = {}
bpy.ops.wm.read_factory_settings(use_empty=True)
out["install"] = sorted(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True))
out["ops"] = sorted(dir(bpy.ops.corner_tiles))

# a packed example image (a smooth pattern with some noise), a plane with a material, a rock
rng = np.random.default_rng(1)
n = 96
y, x = np.mgrid[0:n, 0:n] / n
g = 0.5 + 0.25 * np.sin(40 * x) * np.cos(33 * y) + 0.1 * rng.random((n, n))
img = bpy.data.images.new("pattern", n, n)
px = np.ones((n, n, 4), np.float32)
px[..., :3] = g[..., None]
img.pixels.foreach_set(px.ravel())
img.pack()
me = bpy.data.meshes.new("ground")
me.from_pydata([(0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0)], [], [(0, 1, 2, 3)])
me.uv_layers.new()
ground = bpy.data.objects.new("ground", me)
bpy.context.scene.collection.objects.link(ground)
mat = bpy.data.materials.new("ground")
if mat.node_tree is None:  # Blender 4.x makes materials without nodes
    mat.use_nodes = True
me.materials.append(mat)
rme = bpy.data.meshes.new("rock")
rme.from_pydata([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [], [(0, 1, 2)])
rock = bpy.data.objects.new("rock", rme)
bpy.context.scene.collection.objects.link(rock)
bpy.context.view_layer.objects.active = ground

s = bpy.context.scene.corner_tiles
s.image, s.colors, s.tile_size, s.gutter, s.material_mode = img, 2, 32, 2, "STOCHASTIC"
bpy.ops.ed.undo_push(message="ready")
out["build"] = sorted(bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True))
out["tileset_dir"] = s.tileset_dir
out["tileset_json"] = os.path.isfile(os.path.join(s.tileset_dir, "tileset.json"))
out["group"] = s.node_group.name if s.node_group else None
out["add"] = sorted(bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="STOCHASTIC", scale=2.0))
out["material_groups"] = [nd.node_tree.name for nd in mat.node_tree.nodes if nd.bl_idname == "ShaderNodeGroup"]
out["scatter"] = sorted(bpy.ops.corner_tiles.scatter_add("EXEC_DEFAULT", True, instance="rock", tiling="STOCHASTIC"))
out["layers"] = [la.instance_count for la in ground.corner_tiles_scatter.layers]
bpy.context.view_layer.objects.active = rock
try:
    bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True)
    out["no_material"] = "no error"
except RuntimeError as err:
    out["no_material"] = str(err)
bpy.context.view_layer.objects.active = ground
for _ in range(3):
    bpy.ops.ed.undo()
out["after_undo"] = {"groups": sorted(g.name for g in bpy.data.node_groups),
                     "material_nodes": sorted(nd.bl_idname for nd in bpy.data.materials["ground"].node_tree.nodes),
                     "modifiers": [m.name for m in bpy.data.objects["ground"].modifiers],
                     "tileset_dir": bpy.context.scene.corner_tiles.tileset_dir}

repo_index = [r.module for r in bpy.context.preferences.extensions.repos].index("user_default")
out["uninstall"] = sorted(bpy.ops.extensions.package_uninstall(repo_index=repo_index, pkg_id="corner_tiles"))
out["ops_after"] = sorted(dir(bpy.ops.corner_tiles))
out["types_after"] = sorted(t for t in dir(bpy.types) if t.upper().startswith("CORNER_TILES"))
print("RESULT " + json.dumps(out))
# end here: bpy 4.2 crashes in its interpreter-exit clean-up once an add-on was enabled (a bpy
# module bug); a failure above still ends with a traceback and exit 1
sys.stdout.flush()
os._exit(0)
"""


@pytest.mark.blender
@pytest.mark.slow
def test_installed_extension_operators(tmp_path):
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("bpy is not installed")
    res = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_extension.py"), "--platform", "linux-x64",
         "--output-dir", str(tmp_path / "dist")],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )
    if res.returncode != 0 and "could not download" in res.stderr:
        pytest.skip(f"wheels not cached and not downloadable: {res.stderr.strip()}")
    assert res.returncode == 0, res.stdout + res.stderr
    zip_path = next((tmp_path / "dist").glob("corner_tiles-*-linux_x64.zip"))

    user_dir = tmp_path / "blender_user"
    user_dir.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user_dir))
    res = subprocess.run([sys.executable, "-c", SESSION, str(zip_path)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("RESULT ")]
    assert res.returncode == 0 and lines, res.stdout[-3000:] + res.stderr[-3000:]
    out = json.loads(lines[-1][len("RESULT "):])

    assert out["install"] == ["FINISHED"]
    assert {"build_tileset", "add_to_material", "scatter_add", "scatter_remove", "scatter_apply"} <= set(out["ops"])
    assert out["build"] == ["FINISHED"] and out["add"] == ["FINISHED"] and out["scatter"] == ["FINISHED"]
    # the tile set went to the extension's own user folder, not into the add-on's folder
    tileset = Path(out["tileset_dir"])
    assert tileset.is_relative_to(user_dir) and out["tileset_json"]
    assert not tileset.is_relative_to(user_dir / "extensions" / "user_default")
    assert out["material_groups"] == [out["group"]]
    assert len(out["layers"]) == 1 and out["layers"][0] > 0
    assert out["no_material"].endswith("rock has no active material; add a material first")
    # three undo steps: back to the scene before the build
    assert out["after_undo"] == {"groups": [], "material_nodes": ["ShaderNodeBsdfPrincipled",
                                                                  "ShaderNodeOutputMaterial"],
                                 "modifiers": [], "tileset_dir": ""}
    assert out["uninstall"] == ["FINISHED"] and out["ops_after"] == [] and out["types_after"] == []
