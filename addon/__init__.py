# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender-facing part of Corner Tiles: preferences, properties (and later operators and panels).

The extension's root ``__init__.py`` calls :func:`register` / :func:`unregister`. Everything added
here is removed again by ``unregister`` (classes, pointer properties), so enabling and disabling the
add-on any number of times leaves Blender as it was.

New modules add their classes to :data:`CLASSES` in dependency order (property groups before the
operators and panels that use them).
"""

from __future__ import annotations

import bpy

from . import jobs, operators_scatter, operators_tileset, panels, preferences, properties

ROOT_PACKAGE = preferences.ROOT_PACKAGE

CLASSES = (
    *preferences.CLASSES,
    *properties.CLASSES,
    *operators_tileset.CLASSES,
    *operators_scatter.CLASSES,
    *panels.CLASSES,
)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def _is_registered(cls) -> bool:
    return bool(getattr(cls, "is_registered", False))


def register() -> None:
    try:
        _register_classes()
        properties.attach()
    except Exception:
        unregister()  # leave nothing half-registered behind
        raise


def unregister() -> None:
    jobs.cancel_all()  # a build still running in a worker thread stops before its classes go
    properties.detach()
    if all(_is_registered(cls) for cls in CLASSES):
        _unregister_classes()
        return
    # Partly registered (a failed register): remove what is there, without raising on the rest.
    for cls in reversed(CLASSES):
        if _is_registered(cls):
            bpy.utils.unregister_class(cls)


def registered_classes() -> list[type]:
    """Classes of this add-on currently registered with Blender (empty after ``unregister``)."""
    return [cls for cls in CLASSES if _is_registered(cls)]
