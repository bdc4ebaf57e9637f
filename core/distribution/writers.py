# SPDX-License-Identifier: GPL-3.0-or-later
"""Streaming writers of scatter rows (:data:`core.distribution.engine.DTYPE` chunks): csv, npy, json, parquet.

Public: :func:`open_writer` (a writer for a path and format), :func:`describe` (the description of
an output that the npy sidecar, the Parquet schema and the Dask manifest carry) and
:func:`write_cells` (compute cells of a :class:`~core.distribution.parts.Grid` and stream them).

Each writer goes through :class:`core.atomic.AtomicFile` (a temporary file renamed over the target
on :meth:`commit`, removed on :meth:`abort`), takes one chunk at a time and keeps nothing but a
count, so memory does not grow with the output. A writer is also a context manager (commit on
success, abort on any exception).

* **npy**: a structured array (fields x, y, z, qw, qx, qy, qz, rotation, scale, layer, id:
  :data:`core.distribution.engine.FIELDS`, the column order of every format) whose header is rewritten
  with the final count; beside it ``FILE.json`` (the *sidecar*, :data:`SIDECAR_FORMAT`): the
  :func:`describe` dict and the count -- layer names, region, grid and part, seeds, spacing
  convention, units, up axis. Not written for ``--out -``.
* **csv**, **json**: as before (docs/distribution.md).
* **usd** (needs ``usd-core``): :mod:`core.distribution.usd`, one PointInstancer per tile.
* **parquet** (needs ``pyarrow``, :data:`PYARROW_PIN`): the same eleven columns (``layer`` int16 with
  the names in its field metadata), the :func:`describe` dict as JSON under the schema metadata key
  ``corner_tiles``, one row group per chunk written (one per band, or per cell with columns).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import CornerTilesError

FORMATS = ("csv", "npy", "json", "parquet", "usd")
JSON_FORMAT = "corner-tiles-scatter"
JSON_VERSION = 2  # 2: columns z, qw, qx, qy, qz (the instance model, issue #16)
SIDECAR_FORMAT = "corner-tiles-scatter-sidecar"
SIDECAR_VERSION = 2  # 2: the same
#: The pyarrow release tested with the project's numpy pin (requirements-extras.txt).
PYARROW_PIN = "pyarrow==21.0.0"
SPACING_CONVENTION = (
    "spacing is d_max: the distance of a hexagonal packing of the same density (2 / (sqrt(3) spacing^2) "
    "points per unit area); the closest pair of a layer is min_distance = worst_case_delta_x x spacing "
    "(0.8895 for the bundled FPO set, 0.5961 for CCVT), the mean nearest-neighbour distance about 0.92 x spacing")
ORDER = ("cells of the grid: bands (height 'band') south to north, inside a band columns (width 'column', "
         "null: the whole region) west to east; inside a cell the layers in their given order; inside a "
         "layer the region query's order")


def require_pyarrow():
    """``pyarrow`` (and ``pyarrow.parquet``), or one line naming the package to install."""
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise CornerTilesError(f"Parquet output needs the package pyarrow: pip install '{PYARROW_PIN}' "
                               "(or pip install -r requirements-extras.txt)") from None
    return pyarrow


def describe(dist, grid, part=None, *, density=None, point_set=None, terrain=None) -> dict:
    """What an output holds (JSON-able): layers (index, name, spacing, min_distance, seed, radius,
    sites: the layer whose seed places the shared sites), the whole region and its grid, the part
    (or None), mode, scale range, point set, density, and the conventions (spacing, units, up
    axis, row order), the terrain (image, extent, height range, registration; None without) and the
    instance model. The npy sidecar, the Parquet schema metadata and the Dask manifest carry it."""
    from .engine import DTYPE, FIELDS, min_distance, worst_case_delta_x

    pt = dist.pointtiles
    layers = [{"index": i, "name": la.name, "spacing": la.spacing, "min_distance": min_distance(pt, la.spacing),
               "seed": int(la.seed), "radius": la.r, "sites": dist.layers[dist.groups[i][0]].name,
               "slope": list(la.slope) if la.slope is not None else None,
               "altitude": _finite_pair(la.altitude), "align": dist.alignment(i)}
              for i, la in enumerate(dist.layers)]
    t = dist.terrain
    if t is not None and terrain is None:
        terrain = {"image": None}
    if terrain is not None:
        terrain = dict(terrain, extent=list(t.extent), height_range=list(t.height_range), registration=t.registration)
    p = None
    if part is not None:
        b = part.bounds
        p = {"index": part.index, "count": part.count, "first": part.first, "stop": part.stop,
             "bounds": list(b) if b else None}
    return {
        "fields": list(FIELDS), "dtype": np.lib.format.dtype_to_descr(DTYPE),
        "layers": layers, "region": list(grid.region), "band": grid.band, "column": grid.column, "part": p,
        "mode": dist.mode, "scale_range": list(dist.scale_range),
        "point_set": point_set or {"method": getattr(pt, "method", None), "colors": getattr(pt, "colors", None),
                                   "worst_case_delta_x": worst_case_delta_x(pt)},
        "density": density, "terrain": terrain,
        "instance_model": INSTANCE_MODEL,
        "spacing_convention": SPACING_CONVENTION,
        "units": "world units: those of --region (metres if the region is in metres)",
        "up_axis": "z",
        "handedness": "right-handed: x east, y north, z up; rotation in radians about +z, counter-clockwise "
                      "seen from above, in [0, 2 pi); orientation (qw, qx, qy, qz) a unit quaternion, w >= 0, "
                      "Blender's order: the rotation about +z, tilted towards the terrain normal by the layer's align",
        "order": ORDER,
    } | ({} if getattr(dist, "world", None) is None else {"world": list(dist.world)})


INSTANCE_MODEL = ("core.instances (docs/architecture.md, Instance model): rotation = 2 pi u and scale = "
                  "lo + (hi - lo) u "
                  "from the instance hash of (id, layer seed), streams 0 and 1; orientation = align(normal, align) * "
                  "rotation about +z; the same numbers as Blender's scatter and export_scatter_transforms")


def _finite_pair(pair):
    """(lo, hi) as JSON (an infinite side as null)."""
    if pair is None:
        return None
    return [v if abs(v) != float("inf") else None for v in pair]


def sidecar_path(npy) -> Path:
    """The sidecar of an npy file: ``FILE.npy`` -> ``FILE.npy.json``."""
    p = Path(npy)
    return p.with_name(p.name + ".json")


def legacy_meta(header: dict) -> dict:
    """The head of a json output (unchanged since version 1): region (the part's, when a part),
    band, layers (name, spacing, seed, radius), mode, scale range; plus ``column`` when columns are set."""
    part = header.get("part")
    region = header["region"] if part is None else part["bounds"]
    meta = {"region": region, "band": header["band"],
            "layers": [{"name": la["name"], "spacing": la["spacing"], "seed": la["seed"], "radius": la["radius"]}
                       for la in header["layers"]],
            "mode": header["mode"], "scale_range": header["scale_range"]}
    if header.get("column") is not None:
        meta["column"] = header["column"]
    return meta


class _Writer:
    """Streams :data:`core.distribution.engine.DTYPE` chunks to one output (temporary until
    :meth:`commit`; :class:`core.atomic.AtomicFile`). ``header``: :func:`describe` of the output."""

    BINARY = False  # text formats may go to a terminal (--out -); npy and parquet may not

    def __init__(self, target, header: dict, *, no_clobber: bool = False) -> None:
        from ..atomic import AtomicFile
        self.header = header
        self.names = [la["name"] for la in header["layers"]]
        self.meta = legacy_meta(header)
        self.no_clobber = no_clobber
        self.file = AtomicFile(target, binary=self.BINARY, no_clobber=no_clobber)
        self.path = self.file.path
        self.count = 0
        self.fh = self.file.fh
        try:
            self.start()
        except BaseException:
            self.file.abort()
            raise

    def start(self) -> None:
        pass

    def write(self, chunk: np.ndarray) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        pass

    def commit(self) -> None:
        self.finish()
        self.file.commit()

    def abort(self) -> None:
        self.file.abort()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()
        return False


def _text_rows(chunk: np.ndarray, names, name_fmt: str, sep: str) -> list[str]:
    """Rows of ``chunk`` as text, fields in :data:`FIELDS` order: floats with ``repr`` (exact round
    trip), the layer as its (formatted) name, the id as an integer."""
    from .engine import FIELDS
    cols = []
    for f in FIELDS:
        if f == "layer":
            cols.append(np.asarray([name_fmt(n) for n in names], dtype=object)[chunk["layer"]].tolist())
        elif f == "id":
            cols.append([str(v) for v in chunk["id"].tolist()])
        else:
            cols.append([repr(v) for v in chunk[f].tolist()])
    return [sep.join(r) for r in zip(*cols)]


class CsvWriter(_Writer):
    def start(self) -> None:
        self.fh.write((",".join(_fields()) + "\n").encode())

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        self.fh.write("".join(r + "\n" for r in _text_rows(chunk, self.names, str, ",")).encode())
        self.count += len(chunk)


class JsonWriter(_Writer):
    def start(self) -> None:
        head = dict(self.meta, format=JSON_FORMAT, version=JSON_VERSION, fields=list(_fields()))
        text = json.dumps(head, indent=1)
        self.fh.write((text[:-2] + ',\n "instances": [').encode())

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        rows = _text_rows(chunk, self.names, json.dumps, ", ")
        sep = "\n  " if self.count == 0 else ",\n  "
        self.fh.write((sep + ",\n  ".join("[" + r + "]" for r in rows)).encode())
        self.count += len(chunk)

    def finish(self) -> None:
        self.fh.write(f'\n ],\n "count": {self.count}\n}}\n'.encode())


class NpyWriter(_Writer):
    """A ``.npy`` file (format 1.0) whose header is rewritten with the final count at the end."""

    BINARY = True

    def _header(self, n: int) -> bytes:
        from .engine import DTYPE
        d = "{'descr': %r, 'fortran_order': False, 'shape': (%d,), }" % (np.lib.format.dtype_to_descr(DTYPE), n)
        return d.encode("latin1")

    def start(self) -> None:
        self.sidecar = None
        if self.path is not None:  # not for stdout: FILE.json beside the file
            from ..atomic import AtomicFile
            self.sidecar = AtomicFile(sidecar_path(self.file.target.given), option=self.file.target.option,
                                      no_clobber=self.no_clobber)
        # room for any count: pad to the length of the largest header, aligned to 64 bytes
        longest = len(self._header(10 ** 18)) + 1
        self.header_len = ((10 + longest + 63) // 64) * 64 - 10
        self._write_header(0)

    def _write_header(self, n: int) -> None:
        h = self._header(n)
        h = h + b" " * (self.header_len - len(h) - 1) + b"\n"
        self.fh.write(b"\x93NUMPY\x01\x00" + np.uint16(self.header_len).tobytes() + h)

    def write(self, chunk: np.ndarray) -> None:
        if len(chunk):
            self.fh.write(np.ascontiguousarray(chunk).tobytes())
            self.count += len(chunk)

    def finish(self) -> None:
        self.fh.seek(0)
        self._write_header(self.count)

    def commit(self) -> None:
        self.finish()
        if self.sidecar is None:
            self.file.commit()
            return
        doc = dict(self.header, format=SIDECAR_FORMAT, version=SIDECAR_VERSION, file=Path(self.file.target.given).name,
                   count=self.count)
        self.sidecar.write((json.dumps(doc, indent=1) + "\n").encode())
        self.file.commit()
        self.sidecar.commit()

    def abort(self) -> None:
        if getattr(self, "sidecar", None) is not None:
            self.sidecar.abort()
        self.file.abort()


class ParquetWriter(_Writer):
    """Parquet through pyarrow (module docstring): one row group per chunk."""

    BINARY = True

    def start(self) -> None:
        pa = require_pyarrow()
        import pyarrow.parquet as pq

        from .engine import DTYPE
        names = json.dumps(self.names)
        fields = [pa.field(n, pa.from_numpy_dtype(DTYPE[n]),
                           metadata={"layer_names": names} if n == "layer" else None) for n in DTYPE.names]
        self.schema = pa.schema(fields, metadata={"corner_tiles": json.dumps(dict(
            self.header, format=JSON_FORMAT, version=JSON_VERSION))})
        self.pa = pa
        self.pq_writer = pq.ParquetWriter(self.fh, self.schema)

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        cols = [self.pa.array(np.ascontiguousarray(chunk[n])) for n in chunk.dtype.names]
        self.pq_writer.write_table(self.pa.Table.from_arrays(cols, schema=self.schema), row_group_size=len(chunk))
        self.count += len(chunk)

    def finish(self) -> None:
        self.pq_writer.close()


WRITERS = {"csv": CsvWriter, "npy": NpyWriter, "json": JsonWriter, "parquet": ParquetWriter}


def _fields():
    from .engine import FIELDS
    return FIELDS


def format_of(out, fmt: str | None = None) -> str:
    """``fmt``, else the format named by ``out``'s suffix (CornerTilesError when neither tells)."""
    from ..atomic import STDOUT
    f = fmt or ("csv" if str(out) == STDOUT else Path(str(out)).suffix.lower().lstrip("."))
    if f in ("usda", "usdc"):
        f = "usd"
    if f not in FORMATS:
        raise CornerTilesError(f"--out {out}: cannot tell the format from the file name; "
                               f"use --format {'|'.join(FORMATS)}")
    return f


def open_writer(out, header: dict, fmt: str | None = None, *, no_clobber: bool = False,
                prototypes: dict | None = None) -> _Writer:
    """A streaming writer of ``fmt`` (default: from ``out``'s suffix) to ``out`` (a path, ``-`` or a
    :class:`core.atomic.Target`): ``w.write(chunk)`` per chunk, then ``w.commit()`` (or use it as a
    context manager). ``header``: :func:`describe`. ``prototypes`` (usd only): {layer name: (file,
    prim or None)} (:mod:`core.distribution.usd`)."""
    from ..atomic import Target
    f = format_of(out.given if isinstance(out, Target) else out, fmt)
    if f == "parquet":
        require_pyarrow()
    if f == "usd":
        from .usd import UsdWriter, require_usd
        require_usd()

        class _Usd(UsdWriter, _Writer):
            pass
        _Usd.prototypes = dict(prototypes or {})
        return _Usd(out, header, no_clobber=no_clobber)
    return WRITERS[f](out, header, no_clobber=no_clobber)


def write_cells(dist, cells, writer, progress=None) -> int:
    """Compute each cell (``(x0, y0, x1, y1)``, in order) with ``dist.query_rect`` and write it; returns
    the instances written. ``progress(done_area, count)`` after each cell."""
    done = 0.0
    begin = getattr(writer, "begin_cell", None)  # the USD writer makes one instancer per tile
    for x0, y0, x1, y1 in cells:
        if begin is not None:
            begin((x0, y0, x1, y1))
        writer.write(dist.query_rect(x0, y0, x1, y1))
        done += (x1 - x0) * (y1 - y0)
        if progress is not None:
            progress(done, writer.count)
    return writer.count
