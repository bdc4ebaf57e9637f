# SPDX-License-Identifier: GPL-3.0-or-later
"""Scatter instances out of Blender as rows (internal; scripts use ``addon.api``).

* :func:`export_scatter_transforms` -- the evaluated instances of an object (:data:`EXPORT_DTYPE`:
  position, orientation quaternion, rotation about Z, scale, int64 id as ``core.instances``' rows,
  then the normal and alignment the scatter applied), optionally written to a file;
* :func:`write_rows` -- structured rows to csv, npy or json, atomically (``core.atomic``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import bpy
import numpy as np

from ..core import instances
from ..core.errors import CornerTilesError
from ..shader_nodes import schema
from ..shader_nodes.compat import evaluated_instances

#: Rows of :func:`export_scatter_transforms` (world space): the fields of ``core.instances``'
#: ``INSTANCE_DTYPE`` in its order (x, y, z, qw, qx, qy, qz, rotation, scale, id), then the surface
#: normal (nx, ny, nz, world space, unit) and the alignment factor the scatter applied. ``id`` is the
#: int64 id of ``core.points.region.point_ids`` (the CLI's), ``rotation`` the model's rotation about the
#: up axis (before the tilt), the quaternion the full orientation (w >= 0). The export keeps this dtype
#: whatever the CLI's npy columns are; values equal ``core.instances.instances()`` for the same id.
EXPORT_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("qw", "<f8"), ("qx", "<f8"),
                         ("qy", "<f8"), ("qz", "<f8"), ("rotation", "<f8"), ("scale", "<f8"),
                         ("id", "<i8"), ("nx", "<f8"), ("ny", "<f8"), ("nz", "<f8"), ("alignment", "<f8")])
_ATTRS = ("id", schema.ATTR_ID_A, schema.ATTR_ID_B, schema.ATTR_ID_K, schema.ATTR_ROTATION,
          schema.ATTR_ALIGNMENT, schema.ATTR_NORMAL)


def _rows_from_matrices(m: np.ndarray, attrs: dict) -> np.ndarray:
    """(n, 4, 4) world matrices (row-major, translation in column 3) and instance attributes ->
    EXPORT_DTYPE rows."""
    out = np.empty(len(m), EXPORT_DTYPE)
    out["x"], out["y"], out["z"] = m[:, 0, 3], m[:, 1, 3], m[:, 2, 3]
    linear = m[:, :3, :3]
    scale = np.linalg.norm(linear, axis=1)  # column lengths (uniform scale)
    out["scale"] = scale[:, 0]
    safe = np.where(scale > 0, scale, 1.0)
    q = instances.matrix_to_quaternion(linear / safe[:, None, :])
    out["qw"], out["qx"], out["qy"], out["qz"] = q.T
    rotation = attrs.get(schema.ATTR_ROTATION)
    out["rotation"] = (np.asarray(rotation, np.float64) if rotation is not None
                       else np.mod(np.arctan2(m[:, 1, 0], m[:, 0, 0]), 2.0 * math.pi))
    fields = [attrs.get(n) for n in (schema.ATTR_ID_A, schema.ATTR_ID_B, schema.ATTR_ID_K)]
    if all(f is not None for f in fields):
        out["id"] = instances.ids_from_fields(*fields)
    else:  # not a Corner Tiles scatter of this version: Blender's id, or the index
        ids = attrs.get("id")
        out["id"] = ids.astype(np.int64) if ids is not None and ids.dtype.kind == "i" else np.arange(len(m))
    normal = attrs.get(schema.ATTR_NORMAL)
    if normal is not None:
        n = np.asarray(normal, np.float64).reshape(-1, 3)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)
        out["nx"], out["ny"], out["nz"] = n.T
    else:
        out["nx"], out["ny"], out["nz"] = 0.0, 0.0, 1.0
    alignment = attrs.get(schema.ATTR_ALIGNMENT)
    out["alignment"] = np.asarray(alignment, np.float64) if alignment is not None else 0.0
    return out


def _instances_from_geometry(obj, dg) -> np.ndarray:
    """Instances of the evaluated object's own geometry with their attributes (all versions:
    ``shader_nodes.compat.evaluated_instances``)."""
    local, attrs = evaluated_instances(obj, dg, _ATTRS)
    if len(local) == 0:
        return np.empty(0, EXPORT_DTYPE)
    world = np.asarray(obj.matrix_world, np.float64)[None] @ local
    # ct_normal is stored in world space (the scatter works there; moving the instances back into
    # object space leaves generic attributes as they are)
    return _rows_from_matrices(world, attrs)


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


def _full_display(obj) -> list:
    """Put every scatter modifier of ``obj`` shown as bounds, points or a proxy to the FULL display;
    returns ``[(modifier, input identifier, old value)]`` to restore."""
    from . import scatter, scatter_nodes

    changed = []
    for m in obj.modifiers:
        if not scatter.is_scatter_modifier(m):
            continue
        ident = scatter._inputs(m.node_group).get("Display")
        if ident is not None and int(m[ident]) != scatter_nodes.DISPLAY_MODES["FULL"]:
            changed.append((m, ident, int(m[ident])))
            m[ident] = scatter_nodes.DISPLAY_MODES["FULL"]
    if changed:
        obj.update_tag()
    return changed


def export_scatter_transforms(obj: "bpy.types.Object", path: str | os.PathLike | None = None, *,
                              modifier: "bpy.types.Modifier | str | None" = None,
                              format: str | None = None) -> np.ndarray:
    """The evaluated instances of ``obj`` as a structured array (:data:`EXPORT_DTYPE`: x, y, z in
    world space, the orientation quaternion qw qx qy qz, the rotation about Z in [0, 2 pi) of the
    instance model, uniform scale, the int64 id, the normal nx ny nz and the alignment factor),
    optionally written to ``path``. For a Corner Tiles scatter the rows equal
    ``core.instances.instances(id, seed, x, y, z, scale_range=..., normals=(nx, ny, nz),
    alignment=...)`` of the CLI (ids exact, rotation and scale within 1e-6).

    ``modifier``: only the instances of that geometry-nodes modifier (the others are switched off
    while evaluating, then restored). A scatter displayed as bounds, points or a proxy in the
    viewport is exported with its full instances (its Display is FULL while evaluating; masks and
    culling stay). ``id``: rebuilt from the instances' id fields (``ct_id_a/b/k``); for other
    instances their ``id`` attribute, else their index. ``format``: csv, npy or json (default: from
    the path's suffix, else csv).
    """
    if not isinstance(obj, bpy.types.Object):
        raise CornerTilesError(f"export_scatter_transforms needs an object, not {type(obj).__name__}")
    if path is not None:
        _export_target(path, format)  # a bad path or format is refused before anything is evaluated
    from .scatter import isolate, restore

    hidden = []
    if modifier is not None:
        mod = obj.modifiers.get(modifier) if isinstance(modifier, str) else modifier
        if mod is None or mod.name not in obj.modifiers or obj.modifiers[mod.name] != mod:
            raise CornerTilesError(f"{obj.name} has no modifier {getattr(modifier, 'name', modifier)!r}")
        hidden = isolate(obj, mod, all_nodes=True)  # the scatters above still pass their layers down
        if not mod.show_viewport:
            hidden.append((mod, None, False))
            mod.show_viewport = True
    displayed = _full_display(obj)
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        rows = _instances_from_geometry(obj, dg)
    finally:
        restore(obj, hidden + displayed)  # the same (modifier, input, old value) entries
        if hidden or displayed:
            obj.update_tag()
            bpy.context.evaluated_depsgraph_get().update()
    if path is not None:
        write_rows(rows, path, format)
    return rows
