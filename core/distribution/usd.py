# SPDX-License-Identifier: GPL-3.0-or-later
"""``scatter --format usd``: a USD stage of PointInstancers (needs ``usd-core``, :data:`USD_PIN`).

Layout of the stage (``FILE.usda`` text, ``FILE.usdc`` / ``FILE.usd`` binary crate)::

    /World                              Xform, the default prim; customLayerData["corner_tiles"]: describe()
      /Prototypes                       class prim (not rendered): one prim per layer, named after it
        /<layer>                        a reference to --prototype NAME=PATH[:PRIM], else a placeholder cone
      /Tiles
        /band_<k>_col_<c>               one PointInstancer per tile (below), xformOp:translate (double3)
          /Prototypes/<layer>           internal references to /World/Prototypes/<layer> (all layers)

**Tiles.** A tile is a cell of the grid (``core.distribution.parts``: band ``k``, column ``c``);
without ``--column`` the bands are cut into tiles of :data:`TILE_WIDTH` world units (anchored at
world 0, like the grid), so that no tile is wide. Each instancer has a double-precision
``xformOp:translate`` at the tile's south-west corner ``(x0, y0, 0)`` and float32 ``positions``
relative to it: the error of ``translate + position`` is at most half a float32 ulp of the tile's
size (6e-8 of it: 0.06 mm for a 1024 m tile, wherever the tile lies in a 100 km world), where
world positions in float32 lose 3.9 mm at 100 km.

**Per instance**: ``positions`` (point3f[]), ``orientations`` (quath[], the standard attribute)
and ``orientationsf`` (quatf[], read instead of ``orientations`` by USD 24.11 and later), ``scales``
(float3[], uniform), ``protoIndices`` (int[]: the layer's index in the ``--layer`` order, which is
also the order of the ``prototypes`` relationship), ``ids`` (int64[]: the point ids) and the
primvar ``rotation`` (float, about +Z). Rows inside an instancer keep the output order.

The stage is built in memory and written when complete (about 60 bytes per instance while it is
built): for worlds of more than a few ten million instances write parts (``--tile-of`` or
``--dask``, one stage per part and a ``stage.usda`` that references them).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import CornerTilesError

#: The usd-core release tested with the project's Python 3.11 / numpy 1.26 (requirements-extras.txt).
USD_PIN = "usd-core==26.11"
USD_SUFFIXES = ("usd", "usda", "usdc")
TILE_WIDTH = 1024.0  # width of a tile when the grid has no columns (a power of two: exact cuts)


def require_usd():
    """The ``pxr`` modules ``(Usd, UsdGeom, Sdf, Vt, Gf)``, or one line naming ``usd-core``."""
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt
    except ImportError:
        raise CornerTilesError(f"USD output needs the package usd-core: pip install '{USD_PIN}' "
                               "(or pip install -r requirements-extras.txt)") from None
    return Usd, UsdGeom, Sdf, Vt, Gf


def parse_prototype(text: str, layer_names) -> tuple[str, str, str | None]:
    """``NAME=PATH[:PRIM]`` -> (layer name, file path, prim path or None: the file's default prim)."""
    where = f"--prototype {text!r}"
    if "=" not in str(text):
        raise CornerTilesError(f"{where}: expected NAME=PATH.usd[:/PRIM] (NAME a --layer name)")
    name, rest = str(text).split("=", 1)
    if name not in layer_names:
        raise CornerTilesError(f"{where}: no layer is called {name!r} (layers: {', '.join(layer_names)})")
    prim = None
    m = re.match(r"^(.*\.usd[ac]?|.*\.usdz):(/.*)$", rest, re.IGNORECASE)
    if m:
        rest, prim = m.group(1), m.group(2)
    if not rest:
        raise CornerTilesError(f"{where}: the file is missing")
    if not Path(rest).is_file():
        raise CornerTilesError(f"{where}: {rest}: no such file")
    return name, rest, prim


def _ident(v: int) -> str:
    return f"m{-v}" if v < 0 else str(v)


class UsdWriter:
    """One PointInstancer per tile (module docstring): the methods of the USD part writer, mixed into
    ``core.distribution.writers._Writer`` by :func:`~core.distribution.writers.open_writer` (this
    module does not import the writers). ``prototypes``: {layer name: (path, prim or None)}."""

    BINARY = True
    prototypes: dict = {}

    def start(self) -> None:
        Usd, UsdGeom, Sdf, Vt, Gf = require_usd()
        self.pxr = (Usd, UsdGeom, Sdf, Vt, Gf)
        given = str(self.file.target.given)
        self.ascii = given.lower().endswith(".usda")
        self.stage = Usd.Stage.CreateInMemory("scatter.usda" if self.ascii else "scatter.usdc")
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(self.stage, 1.0)
        world = UsdGeom.Xform.Define(self.stage, "/World")
        self.stage.SetDefaultPrim(world.GetPrim())
        self.stage.GetRootLayer().customLayerData = {"corner_tiles": json.dumps(self.header)}
        self.stage.CreateClassPrim("/World/Prototypes")
        out_dir = Path(os.path.abspath(given)).parent if self.path is not None else Path.cwd()
        for la in self.header["layers"]:
            name = la["name"]
            path = f"/World/Prototypes/{_prim_name(name)}"
            if name in self.prototypes:
                file, prim = self.prototypes[name]
                p = self.stage.DefinePrim(path, "Xform")
                asset = os.path.relpath(os.path.abspath(file), out_dir)
                if prim:
                    p.GetReferences().AddReference(asset, Sdf.Path(prim))
                else:
                    p.GetReferences().AddReference(asset)
            else:  # a placeholder: a cone of the layer's radius, base on the ground, 4 radii high
                x = UsdGeom.Xform.Define(self.stage, path)
                r = float(la["radius"]) or float(la["spacing"]) / 4
                cone = UsdGeom.Cone.Define(self.stage, path + "/placeholder")
                cone.CreateRadiusAttr(r)
                cone.CreateHeightAttr(4 * r)
                cone.CreateAxisAttr(UsdGeom.Tokens.z)
                cone.AddTranslateOp().Set(Gf.Vec3d(0, 0, 2 * r))
                x.GetPrim().SetCustomDataByKey("corner_tiles:placeholder", True)
            self.stage.GetPrimAtPath(path).SetCustomDataByKey("corner_tiles:layer", name)
        self.stage.DefinePrim("/World/Tiles", "Scope")
        self.proto_names = [_prim_name(la["name"]) for la in self.header["layers"]]
        self.band = float(self.header["band"])
        self.column = self.header.get("column")
        self.cell_rect = None
        self.instancers = 0

    def begin_cell(self, rect) -> None:
        self.cell_rect = tuple(float(v) for v in rect)

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        x0, y0, x1, y1 = self.cell_rect if self.cell_rect is not None else (
            float(chunk["x"].min()), float(chunk["y"].min()), 0.0, 0.0)
        k = math.floor(y0 / self.band)
        width = float(self.column) if self.column is not None else TILE_WIDTH
        tx = np.floor(chunk["x"] / width).astype(np.int64)
        order = np.argsort(tx, kind="stable")
        tx_sorted = tx[order]
        starts = np.flatnonzero(np.r_[True, tx_sorted[1:] != tx_sorted[:-1]])
        for s, e in zip(starts, np.r_[starts[1:], len(order)]):
            c = int(tx_sorted[s])
            self._instancer(chunk[order[s:e]], f"band_{_ident(k)}_col_{_ident(c)}", max(x0, c * width), y0)
        self.count += len(chunk)

    def _instancer(self, rows, name: str, ox: float, oy: float) -> None:
        Usd, UsdGeom, Sdf, Vt, Gf = self.pxr
        path = f"/World/Tiles/{name}"
        inst = UsdGeom.PointInstancer.Define(self.stage, path)
        inst.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(ox, oy, 0.0))
        targets = []
        for pn in self.proto_names:
            p = self.stage.DefinePrim(f"{path}/Prototypes/{pn}")
            p.GetReferences().AddInternalReference(Sdf.Path(f"/World/Prototypes/{pn}"))
            targets.append(p.GetPath())
        inst.CreatePrototypesRel().SetTargets(targets)
        local = np.empty((len(rows), 3), np.float32)
        local[:, 0] = rows["x"] - ox
        local[:, 1] = rows["y"] - oy
        local[:, 2] = rows["z"]
        inst.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(local))
        q = np.stack([rows["qx"], rows["qy"], rows["qz"], rows["qw"]], axis=1)  # Gf: imaginary, then real
        inst.CreateOrientationsAttr(Vt.QuathArray.FromNumpy(q.astype(np.float16)))
        inst.CreateOrientationsfAttr(Vt.QuatfArray.FromNumpy(q.astype(np.float32)))
        s = rows["scale"].astype(np.float32)
        inst.CreateScalesAttr(Vt.Vec3fArray.FromNumpy(np.repeat(s[:, None], 3, axis=1)))
        inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(rows["layer"].astype(np.int32)))
        inst.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.ascontiguousarray(rows["id"])))
        pv = UsdGeom.PrimvarsAPI(inst.GetPrim()).CreatePrimvar("rotation", Sdf.ValueTypeNames.FloatArray,
                                                              UsdGeom.Tokens.vertex)
        pv.Set(Vt.FloatArray.FromNumpy(rows["rotation"].astype(np.float32)))
        self.instancers += 1

    def finish(self) -> None:
        layer = self.stage.GetRootLayer()
        data = dict(self.header, count=self.count, instancers=self.instancers)
        layer.customLayerData = {"corner_tiles": json.dumps(data)}
        if self.ascii:
            self.fh.write(layer.ExportToString().encode())
            return
        with tempfile.TemporaryDirectory(prefix="corner-tiles-usd-") as tmp:
            f = os.path.join(tmp, "stage.usdc")
            if not layer.Export(f):
                raise CornerTilesError(f"{self.file.target.given}: USD could not write the stage")
            with open(f, "rb") as src:
                shutil.copyfileobj(src, self.fh, 1 << 20)


def _prim_name(name: str) -> str:
    """A layer name as a prim name (letters, digits and '_'; not starting with a digit)."""
    n = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return n if n and not n[0].isdigit() else "_" + n


def write_parts_stage(folder, parts, name: str = "stage.usda") -> Path:
    """``stage.usda`` in a ``--dask`` folder: /World with one child per part referencing its file."""
    Usd, UsdGeom, Sdf, Vt, Gf = require_usd()
    stage = Usd.Stage.CreateInMemory("stage.usda")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    for p in parts:
        if not p["count"]:
            continue
        prim = stage.DefinePrim(f"/World/part_{p['index']:05d}", "Xform")
        prim.GetReferences().AddReference("./" + p["file"])
    out = Path(folder) / name
    out.write_text(stage.GetRootLayer().ExportToString())
    return out
