# SPDX-License-Identifier: GPL-3.0-or-later
"""The extension package: manifest, bundled wheels, and a real install into bpy.

Fast checks (no Blender): the manifest's fields and wheel list agree with the pins, the environment
and Blender's own platform mapping. The slow check builds the linux-x64 zip with
``tools/build_extension.py`` (wheels are downloaded once into ``wheels/`` and reused), validates it
with Blender's CLI, installs it with ``extensions.package_install_files`` in a fresh Blender session
(a subprocess, so ``BLENDER_USER_RESOURCES`` is isolated before bpy starts), checks the add-on is
enabled and its wheels import, disables, re-enables and uninstalls it, and checks nothing is left.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_tool():
    spec = importlib.util.spec_from_file_location("build_extension", ROOT / "tools" / "build_extension.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


tool = _load_tool()


def _manifest() -> dict:
    with open(ROOT / "blender_manifest.toml", "rb") as fh:
        return tomllib.load(fh)


def _cli_module():
    try:
        cli = tool.find_cli()
    except tool.BuildError as exc:
        pytest.skip(str(exc))
    spec = importlib.util.spec_from_file_location("blender_ext_cli", cli)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ----------------------------------------------------------------------------- manifest (fast)

def test_manifest_fields():
    m = _manifest()
    assert m["schema_version"] == "1.0.0"
    assert m["id"] == "corner_tiles" and m["type"] == "add-on" and m["name"] == "Corner Tiles"
    assert re.fullmatch(r"\d+\.\d+\.\d+", m["version"])
    assert len(m["tagline"]) <= 64 and m["tagline"][-1].isalnum()
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert m["blender_version_min"] == "4.2.0"
    assert set(m["permissions"]) == {"files"}  # only what the add-on uses
    assert set(m["platforms"]) == set(tool.PLATFORMS)
    build = m["build"]
    assert "paths" not in build  # the CLI allows paths or paths_exclude_pattern, not both
    for dev in ("/.venv/", "/.git/", "/tests/", "/tools/", "/bench/", "/docs/", "/dist/", "/wheels/", "__pycache__/"):
        assert dev in build["paths_exclude_pattern"], dev
    # Extensions have no bl_info (that is the legacy add-on format).
    for f in [ROOT / "__init__.py", *sorted((ROOT / "addon").glob("*.py"))]:
        assert "bl_info" not in f.read_text(encoding="utf-8"), f


def test_wheel_pins_match_the_environment():
    """The bundled versions are the ones the test suite runs against (.venv, requirements.txt)."""
    req = dict(
        line.split("==") for line in (ROOT / "requirements.txt").read_text().splitlines()
        if "==" in line and not line.startswith("#")
    )
    for name in ("scipy", "scikit-image"):
        assert tool.WHEEL_PINS[name] == req[name], name
    for name, version in tool.WHEEL_PINS.items():
        assert importlib.metadata.version(name) == version, name
    assert "numpy" not in tool.WHEEL_PINS  # Blender ships numpy
    # every run-time requirement of scikit-image except numpy is bundled
    needs = {
        re.split(r"[ ;<>=!~\[]", r, maxsplit=1)[0].lower()
        for r in importlib.metadata.requires("scikit-image") or [] if "extra ==" not in r
    }
    assert needs - {"numpy"} <= {n.lower() for n in tool.WHEEL_PINS}, needs


def test_manifest_wheels_are_one_per_pin_and_platform():
    listed = tool.manifest_wheel_names(_manifest())
    assert listed == tool.wheels_for(listed, list(tool.PLATFORMS))  # nothing unpinned listed
    assert not any(w.lower().startswith("numpy") for w in listed)
    for platform in tool.PLATFORMS:
        assert tool.missing_pins(listed, platform) == [], platform
        names = [tool.wheel_fields(w)[0] for w in tool.wheels_for(listed, [platform])]
        assert sorted(names) == sorted(tool.normalize_name(n) for n in tool.WHEEL_PINS), platform


def test_platform_mapping_agrees_with_blender():
    """Our wheel-tag -> platform mapping is the one Blender's CLI uses when it splits the zips."""
    cli = _cli_module()
    for w in tool.manifest_wheel_names(_manifest()):
        tag = tool.wheel_fields(w)[2]
        ours = tool.blender_platforms_of_tag(tag)
        for platform in tool.PLATFORMS:
            theirs = cli.blender_platform_compatible_with_wheel_platform(platform, tag)
            assert (ours is None or platform in ours) == theirs, (w, platform)


# ----------------------------------------------------------------------------- build + install (slow)

SESSION = r"""
import json, os, subprocess, sys
import bpy, addon_utils

zip_path, user_dir = sys.argv[1], sys.argv[2]
PKG = "bl_ext.user_default.corner_tiles"
site = os.path.join(user_dir, "extensions", ".local", "lib",
                    "python{}.{}".format(*sys.version_info[:2]), "site-packages")
out = {}

def state():
    prefs = bpy.context.preferences
    return {
        "in_addons": PKG in prefs.addons,
        "check": list(addon_utils.check(PKG)),
        "scene_prop": "corner_tiles" in bpy.types.Scene.bl_rna.properties.keys(),
        "object_prop": "corner_tiles_scatter" in bpy.types.Object.bl_rna.properties.keys(),
        "wm_prop": "corner_tiles_job" in bpy.types.WindowManager.bl_rna.properties.keys(),
        "modules": sorted(m for m in sys.modules if m == PKG or m.startswith(PKG + ".")),
        # operators (corner_tiles.*) and panels/menus/etc. (CORNER_TILES_*)
        "ops": sorted(dir(bpy.ops.corner_tiles)),
        "types": sorted(n for n in dir(bpy.types) if n.upper().startswith("CORNER_TILES")),
    }

bpy.ops.wm.read_factory_settings(use_empty=True)
out["before"] = state()
out["install"] = sorted(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True))
out["installed"] = state()
addon = sys.modules[PKG + ".addon"]
classes = list(addon.CLASSES)
out["registered"] = [c.__name__ for c in addon.registered_classes()]
out["all_classes"] = [c.__name__ for c in classes]
out["module_file"] = sys.modules[PKG].__file__
prefs = bpy.context.preferences.addons[PKG].preferences
out["prefs"] = {"type": type(prefs).__name__, "bl_idname": type(prefs).bl_idname,
                "tile_size": prefs.default_tile_size, "cache_pref": prefs.cache_dir}
out["cache_dir"] = addon.preferences.cache_dir(create=True)
out["cache_dir_created"] = os.path.isdir(out["cache_dir"])
out["extension_path_user"] = bpy.utils.extension_path_user(PKG, path="cache")
scene = bpy.context.scene
scene.corner_tiles.seed = 12345
out["seed"] = scene.corner_tiles.seed
out["tile_size"] = scene.corner_tiles.resolved_tile_size()
out["site_listing"] = sorted(os.listdir(site)) if os.path.isdir(site) else None

# The bundled wheels must work on their own with Blender's numpy: import them in a fresh Python
# whose path puts the extension's site-packages first (this session already has the venv's copies).
probe = (
    "import sys; sys.path.insert(0, sys.argv[1]); import json, numpy as np, scipy, scipy.ndimage, skimage, "
    "skimage.filters, PIL, imageio, tifffile, networkx, lazy_loader, packaging; "
    "img = np.zeros((16, 16)); img[8, 8] = 1.0; "
    "g = scipy.ndimage.gaussian_filter(img, 1.0); s = skimage.filters.sobel(g); "
    "print(json.dumps({'files': {m.__name__: m.__file__ for m in (scipy, skimage, PIL, imageio, tifffile, "
    "networkx, lazy_loader, packaging, np)}, 'sum': float(g.sum()), 'sobel_max': float(s.max())}))"
)
res = subprocess.run([sys.executable, "-c", probe, site], capture_output=True, text=True)
out["wheel_probe"] = json.loads(res.stdout) if res.returncode == 0 else {"error": res.stderr[-2000:]}

bpy.ops.preferences.addon_disable(module=PKG)
out["disabled"] = state()
out["disabled_registered"] = [c.__name__ for c in classes if c.is_registered]
bpy.ops.preferences.addon_enable(module=PKG)
out["reenabled"] = state()

repo_index = [r.module for r in bpy.context.preferences.extensions.repos].index("user_default")
out["uninstall"] = sorted(bpy.ops.extensions.package_uninstall(repo_index=repo_index, pkg_id="corner_tiles"))
out["removed"] = state()
out["removed_registered"] = [c.__name__ for c in classes if c.is_registered]
out["repo_listing"] = sorted(os.listdir(os.path.join(user_dir, "extensions", "user_default")))
out["site_after"] = sorted(os.listdir(site)) if os.path.isdir(site) else []
out["cache_dir_after"] = os.path.isdir(out["cache_dir"])
print("RESULT " + json.dumps(out))
# end here: bpy 4.2 crashes in its interpreter-exit clean-up once an add-on was enabled (a bpy
# module bug); a failure above still ends with a traceback and exit 1
sys.stdout.flush()
os._exit(0)
"""

NOTHING = {"in_addons": False, "check": [False, False], "scene_prop": False, "object_prop": False,
           "wm_prop": False, "modules": [], "ops": [], "types": []}
BUNDLED_TOP_LEVEL = {"scipy", "skimage", "PIL", "imageio", "tifffile", "networkx", "lazy_loader", "packaging"}


def _build_linux_zip(out_dir: Path) -> Path:
    res = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_extension.py"), "--platform", "linux-x64",
         "--output-dir", str(out_dir)],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )
    if res.returncode != 0 and "could not download" in res.stderr:
        pytest.skip(f"wheels not cached and not downloadable: {res.stderr.strip()}")
    assert res.returncode == 0, res.stdout + res.stderr
    zips = sorted(out_dir.glob("corner_tiles-*-linux_x64.zip"))
    assert len(zips) == 1, res.stdout
    assert str(zips[0]) in res.stdout  # the tool prints what it built
    return zips[0]


@pytest.mark.blender
@pytest.mark.slow
def test_build_install_enable_remove(tmp_path):
    if importlib.util.find_spec("bpy") is None:  # not imported here: the session runs in a subprocess
        pytest.skip("bpy is not installed")
    zip_path = _build_linux_zip(tmp_path / "dist")

    # What is in the zip: the package, the linux + pure wheels, no development files.
    with zipfile.ZipFile(zip_path) as zf:
        names = zf.namelist()
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode("utf-8"))
    for needed in ("__init__.py", "blender_manifest.toml", "addon/__init__.py", "addon/preferences.py",
                   "addon/properties.py", "core/__init__.py"):
        assert needed in names, needed
    top = {n.split("/", 1)[0] for n in names if "/" in n}
    assert not top & {"tests", "tools", "bench", "docs", "dist", ".venv", ".git", ".ci", "out", "examples"}, top
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert not any(n.startswith(".") or "/." in n for n in names)
    zip_wheels = sorted(n.split("/", 1)[1] for n in names if n.startswith("wheels/"))
    expected = tool.wheels_for(tool.manifest_wheel_names(_manifest()), ["linux-x64"])
    assert zip_wheels == expected
    assert manifest["build"]["generated"]["platforms"] == ["linux-x64"]
    assert all(tool.blender_platforms_of_tag(tool.wheel_fields(w)[2]) in (None, {"linux-x64"}) for w in zip_wheels)

    # Blender's own validator accepts the archive.
    assert "Success" in tool.run_cli(tool.find_cli(), ["validate", str(zip_path)])

    user_dir = tmp_path / "blender_user"
    user_dir.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user_dir))
    res = subprocess.run([sys.executable, "-c", SESSION, str(zip_path), str(user_dir)],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("RESULT ")]
    assert res.returncode == 0 and lines, res.stdout[-3000:] + res.stderr[-3000:]
    out = json.loads(lines[-1][len("RESULT "):])

    assert out["before"] == NOTHING
    assert out["install"] == ["FINISHED"]
    inst = out["installed"]
    assert inst["in_addons"] and inst["check"] == [True, True]
    assert inst["scene_prop"] and inst["object_prop"] and inst["wm_prop"]
    assert out["registered"] == out["all_classes"] and out["registered"]
    assert Path(out["module_file"]).resolve() == (user_dir / "extensions" / "user_default" / "corner_tiles"
                                                  / "__init__.py").resolve()
    # preferences belong to the extension's root package, with defaults
    assert out["prefs"] == {"type": "CornerTilesPreferences", "bl_idname": "bl_ext.user_default.corner_tiles",
                            "tile_size": 0, "cache_pref": ""}
    # default cache folder: the extension's user folder (outside the add-on's own folder)
    assert out["cache_dir"] == out["extension_path_user"]
    assert Path(out["cache_dir"]).is_relative_to(user_dir) and out["cache_dir_created"]
    assert not Path(out["cache_dir"]).is_relative_to(user_dir / "extensions" / "user_default")
    assert (out["seed"], out["tile_size"]) == (12345, None)  # Auto (0 in the scene and the preferences)

    # wheels were unpacked for the extension, numpy was not
    assert out["site_listing"] is not None
    assert BUNDLED_TOP_LEVEL <= set(out["site_listing"])
    assert "numpy" not in out["site_listing"]
    probe = out["wheel_probe"]
    assert "error" not in probe, probe
    site = Path(probe["files"]["scipy"]).parents[1]
    for mod in BUNDLED_TOP_LEVEL:
        assert Path(probe["files"][mod]).is_relative_to(site), (mod, probe["files"][mod])
    assert not Path(probe["files"]["numpy"]).is_relative_to(site)  # Blender's (here: the venv's) numpy
    assert probe["sum"] == pytest.approx(1.0, abs=1e-6) and probe["sobel_max"] > 0

    # disable: nothing registered (Blender keeps disabled modules imported); enable again: all back
    assert {**out["disabled"], "modules": []} == NOTHING and out["disabled_registered"] == []
    assert out["reenabled"]["check"] == [True, True] and out["reenabled"]["scene_prop"]

    # uninstall (while enabled): files, wheels, classes, properties and modules all gone
    assert out["uninstall"] == ["FINISHED"]
    assert out["removed"] == NOTHING and out["removed_registered"] == []
    assert "corner_tiles" not in out["repo_listing"]
    assert not BUNDLED_TOP_LEVEL & set(out["site_after"])
    assert not out["cache_dir_after"]  # Blender removes the extension's user folder with it


# ----------------------------------------------------------------------------- tool errors (fast)

def test_tool_reports_unreachable_index(tmp_path, monkeypatch):
    """No network (here: no index at all) gives one clear error naming the platform and packages."""
    for key in [k for k in os.environ if k.startswith("PIP_")]:
        monkeypatch.delenv(key)
    monkeypatch.setenv("PIP_CONFIG_FILE", os.devnull)
    monkeypatch.setenv("PIP_NO_INDEX", "1")
    with pytest.raises(tool.BuildError, match=r"could not download the windows-x64 wheels \(scipy==1\.15\.3"):
        tool.download_wheels(tmp_path / "wheels", ["windows-x64"])
    assert list((tmp_path / "wheels").iterdir()) == []  # nothing half-downloaded left


def test_tool_errors_name_the_problem(tmp_path):
    with pytest.raises(tool.BuildError, match="does not exist"):
        tool.find_cli(str(tmp_path / "blender_ext.py"))
    with pytest.raises(tool.BuildError, match="blender_manifest.toml not found"):
        tool.read_manifest(tmp_path)
    # a checkout without wheels, building offline: says which wheels are missing for which platform
    (tmp_path / "blender_manifest.toml").write_text((ROOT / "blender_manifest.toml").read_text())
    try:
        tool.find_cli()
    except tool.BuildError as exc:
        pytest.skip(str(exc))
    with pytest.raises(tool.BuildError, match=r"no linux-x64 wheel in .* for scipy==1\.15\.3"):
        tool.build(tmp_path, tmp_path / "dist", ["linux-x64"], download=False)
    with pytest.raises(tool.BuildError, match="unknown platform 'amiga-m68k'"):
        tool.build(tmp_path, tmp_path / "dist", ["amiga-m68k"], download=False)
