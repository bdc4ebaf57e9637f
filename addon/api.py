# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner Tiles scripting API: everything the UI does, as plain functions for ``blender -b -P`` scripts.

::

    from corner_tiles.addon import api          # installed: from bl_ext.user_default.corner_tiles.addon import api

    folder = api.build_tileset(["gravel.png"], gutter=4, seed=1,   # C = 4, tile size from the example
                               channels={"normal": "gravel_n.png"})
    node = api.add_tiling_material(bpy.data.objects["ground"], folder, mode="deterministic", scale=8)
    mod = api.add_scatter(bpy.data.objects["ground"], bpy.data.objects["rock"], spacing=0.5, seed=3)
    rows = api.export_scatter_transforms(bpy.data.objects["ground"], "rocks.csv")

* :func:`build_tileset` -- texture tile set from images (paths, arrays or ``bpy`` images) into a folder;
* :func:`add_tiling_material` -- the set's tiling node group wired into a material (``addon.materials``;
  by default the tile index comes from an index map for the seed, fast to render; ``live_seed=True``
  gives the group a live Seed input computed by Math nodes, slower to render);
* :func:`update_tiling_node`, :func:`tiling_node_settings` -- change / read the mode, seed and index
  source of a tiling node (a map-based node is switched to the group for the new seed);
* :func:`add_scatter`, :func:`apply_scatter`, :func:`remove_scatter`, :func:`scatter_instance_count`
  -- the geometry-nodes scatter (``addon.scatter``, re-exported here);
* :func:`set_layer_masks`, :func:`set_culling`, :func:`set_display`, :func:`scatter_options` -- a
  scatter's masks (slope, altitude, facing, distance to objects, attribute), camera culling and
  viewport display (also ``add_scatter(masks=..., culling=..., display=...)``);
* :func:`set_radius`, :func:`scatter_layers` -- the scatters of an object as one ecosystem
  (``core.distribution``'s rules: smaller layers avoid larger ones; equal spacings share sites);
* :func:`export_scatter_transforms` -- the evaluated instances of an object as rows
  (``core.instances``' row model: x, y, z, quaternion, rotation, scale, int64 id; normal, alignment);
* :func:`image_to_array` -- a ``bpy`` image's pixels as the stored values (uint8 or uint16);
* :func:`probability_map` -- per-color weight images (``bpy`` images, files or arrays) and an extent
  as the ``core.tiling.lattice.ProbabilityMap`` of a semi-stochastic tiling.

Errors are :class:`CornerTilesError` with a sentence naming the problem. See docs/api.md.

This module is the add-on's facade: it owns no logic, it re-exports (or wraps in a line) the
functions of the modules that do the work -- ``addon.tilesets`` (builds and their folders),
``addon.materials`` (tiling nodes), ``addon.images`` (pixels and probability maps),
``addon.scatter`` (the scatter) and ``addon.export`` (instances as rows). The UI operators call
it too, so scripts and buttons go through the same functions (docs/architecture.md, "Layers").
"""

from __future__ import annotations

from typing import Any

import bpy

from ..core.errors import CornerTilesError  # noqa: F401  (public API)
from .export import EXPORT_DTYPE, export_scatter_transforms, write_rows  # noqa: F401  (public API)
from .images import (check_extent, image_file_for_core, image_source, image_to_array,  # noqa: F401  (public API)
                     is_image, probability_map)
from .materials import (add_tiling_material, tiling_group, tiling_node_settings,  # noqa: F401  (public API)
                        update_tiling_node)
from .materials import remove_group_if_unused, tileset_colors  # noqa: F401  (for the UI operators)
from .tilesets import (CancelFn, ProgressFn, build_tileset, default_tileset_dir,  # noqa: F401  (public API)
                       inputs_digest)

__all__ = ["CornerTilesError", "EXPORT_DTYPE", "add_scatter", "add_tiling_material", "apply_scatter",
           "build_tileset", "export_scatter_transforms", "image_to_array", "probability_map", "remove_scatter",
           "scatter_instance_count", "scatter_layers", "scatter_options", "set_culling", "set_display",
           "set_layer_masks", "set_radius",
           "tiling_group", "tiling_node_settings", "update_tiling_node"]


# ----------------------------------------------------------------------------- scatter (re-exports)

def _scatter():
    from . import scatter  # late: it builds geometry-node trees, which the tile-set functions never need

    return scatter


def add_scatter(target: "bpy.types.Object", instance: Any, spacing: float = 1.0, seed: int = 0,
                mode: str = "WORLD", density: Any = None, **kwargs: Any) -> "bpy.types.NodesModifier":
    """Add a tiled blue-noise scatter of ``instance`` (object or collection) on ``target``; returns the
    geometry-nodes modifier. ``mode``: "WORLD" (spacing in world units, seamless across objects) or
    "UV"; ``density``: None, a value, an image or a vertex group name (see ``addon.scatter``)."""
    return _scatter().add_scatter(target, instance, spacing=spacing, seed=seed, mode=mode,
                                  density=density, **kwargs)


def apply_scatter(obj: "bpy.types.Object", mod: "bpy.types.NodesModifier", *args: Any, **kwargs: Any) -> Any:
    """Apply (realize) a scatter modifier on ``obj`` (see ``addon.scatter.apply_scatter``)."""
    return _scatter().apply_scatter(obj, mod, *args, **kwargs)


def remove_scatter(obj: "bpy.types.Object", mod: Any = None, *args: Any, **kwargs: Any) -> Any:
    """Remove a scatter modifier from ``obj`` (see ``addon.scatter.remove_scatter``)."""
    if mod is None:
        return _scatter().remove_scatter(obj, *args, **kwargs)
    return _scatter().remove_scatter(obj, mod, *args, **kwargs)


def scatter_instance_count(obj: "bpy.types.Object", *args: Any, **kwargs: Any) -> int:
    """Number of instances a scatter on ``obj`` makes (see ``addon.scatter.scatter_instance_count``)."""
    return _scatter().scatter_instance_count(obj, *args, **kwargs)


def set_layer_masks(obj: "bpy.types.Object", mod: "bpy.types.NodesModifier", **kwargs: Any) -> Any:
    """Set the masks of a scatter (see ``addon.scatter.set_layer_masks``; masks not given are off)."""
    return _scatter().set_layer_masks(obj, mod, **kwargs)


def set_culling(obj: "bpy.types.Object", mod: "bpy.types.NodesModifier", **kwargs: Any) -> Any:
    """Set the camera culling of a scatter (see ``addon.scatter.set_culling``)."""
    return _scatter().set_culling(obj, mod, **kwargs)


def set_display(obj: "bpy.types.Object", mod: "bpy.types.NodesModifier", *args: Any, **kwargs: Any) -> Any:
    """Set the viewport display of a scatter (see ``addon.scatter.set_display``)."""
    return _scatter().set_display(obj, mod, *args, **kwargs)


def set_radius(obj: "bpy.types.Object", mod: "bpy.types.NodesModifier", radius: Any = None) -> None:
    """Set the avoidance radius of a scatter (None: spacing / 4; see ``addon.scatter.set_radius``)."""
    return _scatter().set_radius(obj, mod, radius)


def scatter_layers(obj: "bpy.types.Object") -> list:
    """The scatter modifiers of ``obj`` in rank order, larger spacing first (``addon.scatter.ecosystem``)."""
    return _scatter().ecosystem(obj)


def scatter_options(obj: "bpy.types.Object", mod: "bpy.types.NodesModifier") -> dict:
    """The masks, culling and display inputs of a scatter (see ``addon.scatter.scatter_options``)."""
    return _scatter().scatter_options(obj, mod)
