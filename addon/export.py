# SPDX-License-Identifier: GPL-3.0-or-later
"""Scatter instances out of Blender as rows (internal; scripts use ``addon.api``).

* :func:`export_scatter_transforms` -- the evaluated instances of an object (x, y, z, rotation,
  scale, id; :data:`EXPORT_DTYPE`), optionally written to a file;
* :func:`write_rows` -- structured rows to csv, npy or json, atomically (``core.atomic``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import bpy
import numpy as np

from ..core.errors import CornerTilesError
from ..shader_nodes.compat import evaluated_instances

#: Rows of :func:`export_scatter_transforms` (world space; rotation about Z in radians).
EXPORT_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("rotation", "<f8"),
                         ("scale", "<f8"), ("id", "<i8")])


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
