# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared helpers of the example scripts (``examples/script_*.py``, ``examples/render_tiled.py``).

The scripts run both ways::

    blender -b [scene.blend] -P examples/script_material.py -- --texture A.png ...
    .venv/bin/python examples/script_material.py --texture A.png ...      # bpy from PyPI

:func:`script_args` returns the script's own arguments in both cases; :func:`corner_tiles` returns the
Corner Tiles package: this checkout when the script lives in one (imported as ``corner_tiles``, as
Blender installs it), else the installed and enabled extension (``bl_ext.<repo>.corner_tiles``).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import bpy

ROOT = Path(__file__).resolve().parent.parent


def script_args(argv: list[str] | None = None) -> list[str]:
    """Arguments after ``--`` (Blender) or after the script name (plain Python)."""
    argv = sys.argv if argv is None else argv
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


class _CoreAlias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Makes ``core`` and ``core.X`` the very modules ``<package>.core`` and ``<package>.core.X``.

    Without it, a process that imports both names (the tests: ``core.tiling.lattice`` directly,
    ``corner_tiles.core.tiling.lattice`` through the add-on) holds two copies of every core module: two
    ``CornerTilesError`` classes, and objects of one copy refused by code of the other.
    """

    def __init__(self, package: str):
        self.package = package

    def find_spec(self, fullname, path=None, target=None):
        if fullname == "core" or fullname.startswith("core."):
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return importlib.import_module(f"{self.package}.{spec.name}")  # the one copy

    def exec_module(self, module):
        pass  # already executed under its package name


def alias_repo_package(name: str = "corner_tiles") -> ModuleType:
    """Import this checkout as the package ``name`` (as Blender installs it), so the relative
    imports of ``shader_nodes`` and ``addon`` (``from ..core import ...``) resolve, and make the
    top-level name ``core`` the same modules as ``<name>.core`` (one copy of each). Importing the
    root package does not import bpy. Used by the scripts, the demo and the tests."""
    if name in sys.modules:
        return sys.modules[name]
    stale = [m for m in sys.modules if m == "core" or m.startswith("core.")]
    if stale:
        raise RuntimeError(f"alias_repo_package() must run before core is imported ({stale[0]} already is)")
    spec = importlib.util.spec_from_file_location(name, ROOT / "__init__.py",
                                                  submodule_search_locations=[str(ROOT)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    sys.meta_path.insert(0, _CoreAlias(name))
    return mod


def corner_tiles() -> ModuleType:
    """The Corner Tiles package (see module docstring)."""
    if (ROOT / "__init__.py").is_file() and (ROOT / "core").is_dir() and (ROOT / "addon").is_dir():
        return alias_repo_package()
    for name, mod in list(sys.modules.items()):
        if name.startswith("bl_ext.") and name.endswith(".corner_tiles"):
            return mod
    try:
        import addon_utils  # Blender only

        for m in addon_utils.modules():
            if m.__name__.endswith(".corner_tiles"):
                return importlib.import_module(m.__name__)
    except ImportError:
        pass
    raise SystemExit("error: Corner Tiles is neither in this folder's checkout nor installed as an extension")


def api() -> ModuleType:
    """``corner_tiles.addon.api`` of :func:`corner_tiles`."""
    return importlib.import_module(corner_tiles().__name__ + ".addon.api")


def add_tileset_arguments(p) -> None:
    """The tile-set and material options of ``script_material.py`` and ``render_tiled.py``
    (read by :func:`build_tileset` and the scripts' ``api.add_tiling_material`` call)."""
    p.add_argument("--tileset", type=Path, help="tile set folder (default: under the cache folder)")
    p.add_argument("--colors", type=int, default=None, help="corner colors C, 2..4 (default: the builder's, 4)")
    p.add_argument("--tile-size", type=int, default=None,
                   help="tile size in px (default: automatic from the example size, 128 px for 512 px)")
    p.add_argument("--gutter", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mode", default="deterministic", choices=("deterministic", "stochastic"))
    p.add_argument("--scale", type=float, default=8.0, help="tiles per UV unit")


def build_tileset(api: ModuleType, args, progress=None) -> Path:
    """``api.build_tileset`` of ``args.texture`` (with ``args.normal`` / ``args.roughness`` as
    channel maps) and the options of :func:`add_tileset_arguments`; returns the tile set folder."""
    channels = {k: v for k, v in (("normal", args.normal), ("roughness", args.roughness)) if v}
    return api.build_tileset([args.texture], args.tileset, colors=args.colors, tile_size=args.tile_size,
                             gutter=args.gutter, seed=args.seed, channels=channels or None, progress=progress)


def ground_plane(size: float = 10.0, name: str = "Ground") -> "bpy.types.Object":
    """A square plane at the origin with a UV map over [0, 1]^2, linked to the scene."""
    import bpy

    me = bpy.data.meshes.new(name)
    h = size / 2
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    uv = me.uv_layers.new(name="UVMap")
    for k, (u, v) in enumerate(((0, 0), (1, 0), (1, 1), (0, 1))):
        uv.data[k].uv = (u, v)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def save_blend(path: Path) -> None:
    """Save the open file as ``path`` (compressed; its folder is made) and say so."""
    import bpy

    path.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(path.resolve()), compress=True)
    print(f"saved: {path}")


def run(main) -> None:
    """Call ``main(args) -> int``; print a CornerTilesError as one line and exit non-zero (in Blender too)."""
    errors = importlib.import_module(corner_tiles().__name__ + ".core.errors")
    try:
        rc = int(main(script_args()) or 0)
    except errors.CornerTilesError as exc:
        print(f"error: {exc}", file=sys.stderr)
        rc = 2
    if rc:
        sys.stdout.flush()
        sys.exit(rc)  # blender -b -P: a SystemExit ends Blender with this status
