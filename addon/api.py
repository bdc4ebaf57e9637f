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
* :func:`export_scatter_transforms` -- the evaluated instances of an object as rows
  (x, y, z, rotation, scale, id);
* :func:`image_to_array` -- a ``bpy`` image's pixels as the stored values (uint8 or uint16);
* :func:`probability_map` -- per-color weight images (``bpy`` images, files or arrays) and an extent
  as the ``core.lattice.ProbabilityMap`` of a semi-stochastic tiling.

Errors are :class:`CornerTilesError` with a sentence naming the problem. See docs/api.md.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from pathlib import Path
from typing import Any, Callable

import bpy
import numpy as np

from ..core.errors import CornerTilesError
from ..shader_nodes.compat import evaluated_instances
from .images import (check_extent, image_file_for_core, image_source, image_to_array,  # noqa: F401  (public API)
                     is_image, probability_map)
from .materials import (add_tiling_material, tiling_group, tiling_node_settings,  # noqa: F401  (public API)
                        update_tiling_node)

__all__ = ["CornerTilesError", "EXPORT_DTYPE", "add_scatter", "add_tiling_material", "apply_scatter",
           "build_tileset", "export_scatter_transforms", "image_to_array", "probability_map", "remove_scatter",
           "scatter_instance_count", "tiling_group", "tiling_node_settings", "update_tiling_node"]

ProgressFn = Callable[[str, float], None]
CancelFn = Callable[[], bool]

#: Rows of :func:`export_scatter_transforms` (world space; rotation about Z in radians).
EXPORT_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("rotation", "<f8"),
                         ("scale", "<f8"), ("id", "<i8")])


# ----------------------------------------------------------------------------- tile sets

def _slug(text: str) -> str:
    return (re.sub(r"[^A-Za-z0-9]+", "_", str(text)).strip("_") or "tileset")[:40]


def inputs_digest(parts) -> str:
    """Short hash of what goes into a build: ``parts`` = ``[(role, source), ...]`` with the examples
    first, then each channel (by name) for every example; a source is a file (its bytes), a pixel
    array (shape and bytes) or a text such as ``skimage:gravel``. One folder per distinct input: a
    rebuilt example, or the same example with another normal map, never lands in an old tile set."""
    h = hashlib.sha256()
    for role, src in parts:
        h.update(str(role).encode())
        if isinstance(src, Path):
            with open(src, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        elif isinstance(src, np.ndarray):
            h.update(str(src.shape).encode())
            h.update(np.ascontiguousarray(src).tobytes())
        else:
            h.update(str(src).encode())
    return h.hexdigest()[:10]


def default_tileset_dir(name: str, colors: int, tile_size, gutter: int, seed: int, digest: str,
                        context=None) -> Path:
    """``<cache>/tilesets/<name>_c<C>_t<T>_g<G>_s<seed>_<digest>`` (cache: the preferences' folder;
    ``digest``: :func:`inputs_digest`). The UI and the API name their folders with this one function."""
    from . import preferences
    root = Path(preferences.cache_dir(context, create=True)) / "tilesets"
    return root / f"{_slug(name)}_c{colors}_t{tile_size}_g{gutter}_s{seed}_{digest}"


def build_tileset(examples: Any, out_dir: str | os.PathLike | None = None, *, colors: int | None = None,
                  tile_size: int | None = None, gutter: int = 4, seed: int = 0,
                  channels: dict[str, Any] | None = None, progress: ProgressFn | None = None,
                  cancel: CancelFn | None = None) -> Path:
    """Build a texture tile set and write it to a folder; returns the folder.

    ``examples``: one or a list of example textures -- file paths (PNG, JPEG, TIFF; 8/16 bit),
    ``skimage:gravel|grass|brick``, ``bpy.types.Image`` (packed, generated or edited images are
    read from their pixels, 16-bit/float kept as 16 bit) or uint8/uint16 arrays (row 0 = top).
    ``channels``: extra maps cut with the same seams, ``{"normal": src, "roughness": src, ...}``;
    a source, or a list with one source per example. ``colors``: corner colors C (2..4; the set has
    C^4 tiles), None = ``core.texture.build.DEFAULT_COLORS`` (4). ``tile_size``: px, even, >= 16;
    None = automatic from the example size (``core.texture.build.default_tile_size``: the largest
    multiple of 16 up to 128 px whose tile + overlap fits three times into the smallest example side,
    e.g. 128 px for a 512 px example, 32 px for a 128 px one). ``out_dir``: default a new folder under the
    add-on preferences' cache folder (``tilesets/<example>_c<C>_t<T>_g<G>_s<seed>_<hash>``).
    ``progress(stage, fraction)``: stages read, corners, edges, tiles, atlas, write.
    ``cancel()``: polled at every progress step; when it returns True the build stops with
    ``CornerTilesError("... cancelled")`` and nothing is written. Exceptions raised by ``progress``
    propagate the same way. Blender images must be passed from the main thread (paths and arrays
    may be built from any thread).
    """
    from ..core.texture import build as tbuild
    from ..core.texture.tileset_io import write_tileset
    from .limits import check_colors, check_gutter, check_seed, check_tile_size
    from .messages import os_error

    # the numbers first, with the ranges of the panel's fields (addon.limits): nothing is read yet
    colors, tile_size = check_colors(colors), check_tile_size(tile_size)
    gutter, seed = check_gutter(gutter), check_seed(seed, "the tile set seed")
    if out_dir is not None and not isinstance(out_dir, (str, os.PathLike)):
        raise CornerTilesError(f"out_dir must be a folder path, not {type(out_dir).__name__}")
    for fn_name, fn in (("progress", progress), ("cancel", cancel)):
        if fn is not None and not callable(fn):
            raise CornerTilesError(f"{fn_name} must be a function, not {type(fn).__name__}")
    if isinstance(examples, (str, os.PathLike, np.ndarray)) or is_image(examples):
        examples = [examples]
    exs = list(examples)
    if not exs:
        raise CornerTilesError("at least one example image is needed")
    per_example: list[dict] = [{} for _ in exs]
    for name, src in (channels or {}).items():
        if isinstance(src, (list, tuple)):
            if len(src) != len(exs):
                raise CornerTilesError(f"channel {name!r}: {len(src)} images given for {len(exs)} examples; "
                                       "give one per example")
            srcs = list(src)
        elif len(exs) == 1:
            srcs = [src]
        else:
            raise CornerTilesError(f"channel {name!r}: with {len(exs)} examples give a list of one image per example")
        for d, s in zip(per_example, srcs):
            d[name] = s
    loaded, names, parts, channel_parts = [], [], [], {}
    for k, (ex, chans) in enumerate(zip(exs, per_example)):
        src, nm = image_source(ex, f"example {k + 1}")
        ch = {n: image_source(s, f"{nm} {n}")[0] for n, s in chans.items()}
        names.append(nm)
        parts.append(("example", src))
        for n, c in ch.items():
            channel_parts.setdefault(n, []).append(c)
        try:
            loaded.append(tbuild.load_example(src, ch, name=nm) if not isinstance(src, Path)
                          else tbuild.load_example(src, ch))
        except CornerTilesError:
            raise
        except OSError as exc:
            raise os_error(exc, "read", exc.filename or src) from None

    def step(stage: str, fraction: float) -> None:
        if cancel is not None and cancel():
            raise CornerTilesError("the tile set build was cancelled")
        if progress is not None:
            progress(stage, fraction)

    ts = tbuild.build_tileset(loaded, colors, tile_size, gutter=gutter, seed=seed, progress=step)
    step("write", 0.0)
    if out_dir is None:
        digest = inputs_digest(parts + [(n, c) for n in sorted(channel_parts) for c in channel_parts[n]])
        try:
            out = default_tileset_dir(names[0], int(ts.meta["colors"]), int(ts.meta["tile_size"]), int(gutter),
                                      int(seed), digest)
        except CornerTilesError:
            raise
        except OSError as exc:  # the cache folder cannot be made
            raise os_error(exc, "make the cache folder", exc.filename or "for tile sets") from None
    else:
        out = Path(bpy.path.abspath(str(out_dir))) if str(out_dir).startswith("//") else Path(out_dir)
    try:
        write_tileset(ts, out)  # atomic: on failure nothing is left under out (or an old set stays)
    except CornerTilesError:  # core's own message (core.errors.OutputError is also an OSError)
        raise
    except OSError as exc:  # read-only or missing folder, disk full, a path through a file...
        raise os_error(exc, "write the tile set to", out) from None
    if progress is not None:
        progress("write", 1.0)
    return out.resolve()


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


# ----------------------------------------------------------------------------- export

def _rows_from_matrices(m: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(n, 4, 4) world matrices (row-major, translation in column 3) -> EXPORT_DTYPE rows."""
    out = np.empty(len(m), EXPORT_DTYPE)
    out["x"], out["y"], out["z"] = m[:, 0, 3], m[:, 1, 3], m[:, 2, 3]
    out["rotation"] = np.mod(np.arctan2(m[:, 1, 0], m[:, 0, 0]), 2.0 * math.pi)
    out["scale"] = np.linalg.norm(m[:, :3, 0], axis=1)
    out["id"] = ids
    return out


def _instances_from_geometry(obj, dg) -> np.ndarray:
    """Instances of the evaluated object's own geometry with their ``id`` attribute (all versions:
    ``shader_nodes.compat.evaluated_instances``)."""
    local, attrs = evaluated_instances(obj, dg, ("id",))
    if len(local) == 0:
        return np.empty(0, EXPORT_DTYPE)
    world = np.asarray(obj.matrix_world, np.float64)[None] @ local
    ids = attrs.get("id")
    ids = ids.astype(np.int64) if ids is not None and ids.dtype.kind == "i" else np.arange(len(local), dtype=np.int64)
    return _rows_from_matrices(world, ids)


def _export_target(path: str | os.PathLike, format: str | None):
    """The checked output (``core.atomic.check_output``: a symlink is written through; a folder,
    device, pipe, a missing folder or one under a file are refused) and the format."""
    from ..core.atomic import check_output

    if not isinstance(path, (str, os.PathLike)):
        raise CornerTilesError(f"the export path must be a file path, not {type(path).__name__}")
    text = os.fspath(path)
    if text.endswith(("/", os.sep)):
        raise CornerTilesError(f"{text!r}: give a file name to export to, not a folder")
    path = Path(bpy.path.abspath(text)) if text.startswith("//") else Path(text)
    if format is not None and not isinstance(format, str):
        raise CornerTilesError(f"format must be 'csv', 'npy' or 'json', not {format!r}")
    fmt = (format or path.suffix.lstrip(".") or "csv").lower()
    if fmt not in ("csv", "npy", "json"):
        raise CornerTilesError(f"{path}: unknown export format {fmt!r}; use csv, npy or json")
    return check_output(path, option=None, kind="file"), fmt


def write_rows(rows: np.ndarray, path: str | os.PathLike, format: str | None = None) -> Path:
    """Write structured rows as csv (header line), npy (the structured array) or json
    (``{"fields": [...], "count": n, "instances": [[...], ...]}``); format from the suffix if None.

    Atomic (``core.atomic``, the writer of every output of the project): the rows go to a short
    hidden temporary file in the same folder, which then replaces ``path`` (written through a
    symlink); on any failure (read-only folder, disk full...) the temporary file is removed, an
    earlier file at ``path`` stays as it was, and a CornerTilesError names the path and the cause."""
    from ..core.atomic import atomic_write
    from .messages import os_error

    target, fmt = _export_target(path, format)
    names = rows.dtype.names
    try:
        with atomic_write(target) as fh:
            if fmt == "npy":
                np.save(fh, rows, allow_pickle=False)
            elif fmt == "csv":
                cols = [rows[n].tolist() for n in names]
                lines = [",".join(names)] + [",".join(repr(v) for v in r) for r in zip(*cols)]
                fh.write(("\n".join(lines) + "\n").encode())
            else:
                cols = [rows[n].tolist() for n in names]
                fh.write(json.dumps({"format": "corner-tiles-instances", "version": 1, "fields": list(names),
                                     "count": int(len(rows)),
                                     "instances": [list(r) for r in zip(*cols)]}).encode())
    except CornerTilesError:  # core.errors.OutputError: already names the path and the problem
        raise
    except OSError as exc:
        raise os_error(exc, "write", path) from None
    return Path(path)


def export_scatter_transforms(obj: "bpy.types.Object", path: str | os.PathLike | None = None, *,
                              modifier: "bpy.types.Modifier | str | None" = None,
                              format: str | None = None) -> np.ndarray:
    """The evaluated instances of ``obj`` as a structured array (:data:`EXPORT_DTYPE`: x, y, z in
    world space, rotation about Z in [0, 2 pi), uniform scale, id), optionally written to ``path``.

    ``modifier``: only the instances of that geometry-nodes modifier (the others are switched off
    while evaluating, then restored). ``id``: the instances' ``id`` attribute (the scatter's stable
    id) when present, else their index. ``format``: csv, npy or json (default: from the path's
    suffix, else csv).
    """
    if not isinstance(obj, bpy.types.Object):
        raise CornerTilesError(f"export_scatter_transforms needs an object, not {type(obj).__name__}")
    if path is not None:
        _export_target(path, format)  # a bad path or format is refused before anything is evaluated
    hidden = []
    if modifier is not None:
        mod = obj.modifiers.get(modifier) if isinstance(modifier, str) else modifier
        if mod is None or mod.name not in obj.modifiers or obj.modifiers[mod.name] != mod:
            raise CornerTilesError(f"{obj.name} has no modifier {getattr(modifier, 'name', modifier)!r}")
        for m in obj.modifiers:
            if m != mod and m.type == "NODES" and m.show_viewport:
                hidden.append(m)
                m.show_viewport = False
        if not mod.show_viewport:
            hidden.append((mod,))
            mod.show_viewport = True
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        rows = _instances_from_geometry(obj, dg)
    finally:
        for m in hidden:
            if isinstance(m, tuple):
                m[0].show_viewport = False
            else:
                m.show_viewport = True
        if hidden:
            bpy.context.evaluated_depsgraph_get().update()
    if path is not None:
        write_rows(rows, path, format)
    return rows
