# SPDX-License-Identifier: GPL-3.0-or-later
"""Add-on preferences: cache folder and default tile size (0 = Auto, from the example size).

The preferences belong to the extension's *root* package (``bl_ext.<repo>.corner_tiles`` when
installed, ``corner_tiles`` when the source tree is imported in tests), not to this ``addon``
sub-package: Blender looks them up by the name of the module it enabled.
"""

from __future__ import annotations

import os

import bpy
from bpy.props import IntProperty, StringProperty

# "bl_ext.user_default.corner_tiles.addon" -> "bl_ext.user_default.corner_tiles"
ROOT_PACKAGE = __package__.rpartition(".")[0]
EXTENSION_ID = ROOT_PACKAGE.rpartition(".")[2]

AUTO_TILE_SIZE = 0       # a tile size of 0 means: automatic, from the example size
DEFAULT_TILE_SIZE = AUTO_TILE_SIZE
from .limits import TILE_SIZE_MAX, TILE_SIZE_MIN  # noqa: E402,F401  (explicit sizes: even, 16..4096)


def default_cache_dir(create: bool = False) -> str:
    """The extension's own user folder ``.../extensions/.user/<repo>/corner_tiles/cache``.

    Only an installed extension has one; run from the source tree (tests, development) the cache
    goes to ``<Blender user datafiles>/corner_tiles/cache`` instead.
    """
    try:
        return bpy.utils.extension_path_user(ROOT_PACKAGE, path="cache", create=create)
    except ValueError:  # "The package does not name an extension"
        return bpy.utils.user_resource("DATAFILES", path=os.path.join(EXTENSION_ID, "cache"), create=create)


def _snap_default_tile_size(self, context):
    """0 (Auto), or an even size of at least 16 px: what the texture build takes."""
    from .limits import snap_tile_size

    snapped = snap_tile_size(self.default_tile_size)
    if snapped != self.default_tile_size:
        self.default_tile_size = snapped


class CornerTilesPreferences(bpy.types.AddonPreferences):
    bl_idname = ROOT_PACKAGE

    cache_dir: StringProperty(
        name="Cache Folder",
        description=(
            "Folder for built tile sets and intermediate files. "
            "Leave empty to use the extension's own user folder"
        ),
        subtype="DIR_PATH",
        default="",
    )
    default_tile_size: IntProperty(
        name="Default Tile Size",
        description=("Tile size in pixels for new tile sets (a scene can override it). 0 = Auto: from the "
                     "example size, the largest multiple of 16 up to 128 px whose tile fits three times "
                     "into the example (128 px for a 512 px example)"),
        default=DEFAULT_TILE_SIZE,
        min=AUTO_TILE_SIZE,
        max=TILE_SIZE_MAX,
        step=2,
        subtype="PIXEL",
        update=_snap_default_tile_size,
    )

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "cache_dir")
        if not self.cache_dir:
            row = layout.row()
            row.enabled = False
            row.label(text=f"Default: {default_cache_dir(create=False)}", icon="FILE_FOLDER")
        layout.prop(self, "default_tile_size")
        if self.default_tile_size == AUTO_TILE_SIZE:
            row = layout.row()
            row.enabled = False
            row.label(text="Auto: from the example size", icon="INFO")


CLASSES = (CornerTilesPreferences,)


def get_preferences(context=None):
    """This add-on's preferences, or ``None`` when it is registered without being enabled as an
    add-on (e.g. ``corner_tiles.register()`` from a script or test)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ROOT_PACKAGE)
    return addon.preferences if addon is not None else None


def cache_dir(context=None, create: bool = True) -> str:
    """The cache folder in effect (the preference if set, else :func:`default_cache_dir`)."""
    prefs = get_preferences(context)
    if prefs is not None and prefs.cache_dir:
        path = bpy.path.abspath(prefs.cache_dir)
        if create:
            os.makedirs(path, exist_ok=True)
        return path
    return default_cache_dir(create=create)


def default_tile_size(context=None) -> int:
    """The preferences' default tile size in px; 0 (``AUTO_TILE_SIZE``, the default) = automatic."""
    prefs = get_preferences(context)
    return int(prefs.default_tile_size) if prefs is not None else DEFAULT_TILE_SIZE
