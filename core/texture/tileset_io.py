# SPDX-License-Identifier: GPL-3.0-or-later
"""The texture tile set on disk: ``tileset.json`` + one atlas image per channel.

Format (version 1), shared with the shader nodes::

    {"format": "corner-tiles-texture-set", "version": 1, "colors": C, "tile_size": PX, "gutter": G,
     "cell_size": PX + 2*G, "packing": [[...rows north to south...]], "atlas_size": [w, h],
     "channels": [{"name": "color", "file": "color.png", "colorspace": "sRGB", "bit_depth": 8|16,
                   "components": 1|3|4}, ...],   # "color" first; alpha = components 4 of color
     "sources": [{"file": basename, "size": [w, h], "sha256": ...}], "seed": S,
     "method": {...}, "created_by": "corner-tiles <version>"}

Atlas layout: the tile at packing row r (from the north = image top), column c occupies
x in [c*cell, (c+1)*cell), y_from_top in [r*cell, (r+1)*cell); its tile_size x tile_size content
sits at offset G inside, upright. The gutter holds the neighbouring packing tile's real content.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CornerTilesError, FormatError
from ..tiling.packing import explain_packing
from ..atomic import write_text
from .imageio import read_image, write_png

FORMAT = "corner-tiles-texture-set"
VERSION = 1
META_FILE = "tileset.json"


def colorspace_for(name: str) -> str:
    """'sRGB' for the color channel (and anything that looks like a color), else 'Non-Color'."""
    n = name.lower()
    if n in ("color", "albedo", "basecolor", "base_color", "diffuse", "emission"):
        return "sRGB"
    return "Non-Color"


@dataclass
class TileSet:
    """A texture tile set in memory: metadata (the JSON document) and atlas arrays by channel name."""

    meta: dict
    images: dict = field(default_factory=dict)  # name -> (H, W, K) uint8/uint16
    source_map: np.ndarray | None = None        # (H, W, 3) int32 (example, y, x) per atlas pixel, build only
    path: Path | None = None

    @property
    def colors(self) -> int:
        return int(self.meta["colors"])

    @property
    def tile_size(self) -> int:
        return int(self.meta["tile_size"])

    @property
    def gutter(self) -> int:
        return int(self.meta["gutter"])

    @property
    def cell_size(self) -> int:
        return int(self.meta["cell_size"])

    @property
    def packing(self) -> np.ndarray:
        return np.asarray(self.meta["packing"], np.int64)

    @property
    def lut(self) -> np.ndarray:
        """(C^4, 2): (row from north, column) of each tile index in this set's packing."""
        p = self.packing
        lut = np.full((self.colors ** 4, 2), -1, np.int64)
        r, c = np.mgrid[0 : p.shape[0], 0 : p.shape[1]]
        lut[p.ravel(), 0] = r.ravel()
        lut[p.ravel(), 1] = c.ravel()
        return lut

    @property
    def channel_names(self) -> list[str]:
        return [ch["name"] for ch in self.meta["channels"]]

    def tile(self, index: int, name: str = "color", with_gutter: bool = False) -> np.ndarray:
        """The pixels of one tile (rows north to south), optionally with its gutter."""
        r, c = self.lut[int(index)]
        cell, g, t = self.cell_size, self.gutter, self.tile_size
        y0, x0 = r * cell, c * cell
        img = self.images[name]
        if with_gutter:
            return img[y0 : y0 + cell, x0 : x0 + cell]
        return img[y0 + g : y0 + g + t, x0 + g : x0 + g + t]


def check_output(out, *, no_clobber: bool = False, option: str | None = None, probe: bool = True,
                 create_parents: bool = True) -> Path:
    """The resolved output folder (symlinks followed); refuses files, non-empty folders that are
    not tile sets, an existing output with ``no_clobber`` and a parent we cannot write in
    (:func:`core.atomic.check_output`). A missing parent folder is refused unless
    ``create_parents`` (the API's default: :func:`write_tileset` creates it; the CLI refuses it).
    Raises :class:`CornerTilesError`."""
    from ..atomic import check_output as check_target

    if create_parents and out is not None and str(out) not in ("", "-"):
        parent = Path(out).parent
        if not parent.exists() and not parent.is_symlink():
            return Path(out).resolve()  # nothing there yet; write_tileset checks everything
    target = check_target(out, option=option, kind="dir", no_clobber=no_clobber, probe=probe)
    path = target.path.resolve()
    if target.exists and any(path.iterdir()) and not (path / META_FILE).exists():
        raise CornerTilesError(f"{path}: folder exists and is not a tile set; refusing to overwrite it")
    return path


def write_tileset(ts: TileSet, out, *, no_clobber: bool = False, option: str | None = None) -> Path:
    """Write atomically (:class:`core.atomic.AtomicDir`): everything goes to a temporary folder
    next to ``out``, then is renamed; an existing tile set folder at ``out`` is replaced only after
    the new one is complete, and is left as it was on any failure. A missing parent folder is
    created (as before). Errors are :class:`CornerTilesError` (``OutputError`` for OSErrors)."""
    from ..atomic import AtomicDir, output_error

    given = out
    p = Path(out)
    if not p.parent.exists():
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise output_error(given, exc, option) from None
    path = check_output(out, no_clobber=no_clobber, option=option, probe=False)
    with AtomicDir(path, option=option, no_clobber=no_clobber) as tmp:
        for ch in ts.meta["channels"]:
            write_png(tmp / ch["file"], ts.images[ch["name"]])
        write_text(tmp / META_FILE, dump_meta(ts.meta), option=option)
    ts.path = path
    return path


def dump_meta(meta: dict) -> str:
    """JSON with one key per line and the packing one row per line (readable, diff-friendly)."""
    parts = []
    for key, val in meta.items():
        if key == "packing":
            rows = ",\n  ".join(json.dumps([int(v) for v in row]) for row in val)
            parts.append(f' "packing": [\n  {rows}\n ]')
        else:
            parts.append(f" {json.dumps(key)}: {json.dumps(val)}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def _need(doc, key, kind, path):
    if key not in doc:
        raise FormatError(f"{path}: missing field {key!r}")
    val = doc[key]
    if kind is int and (not isinstance(val, int) or isinstance(val, bool)):
        raise FormatError(f"{path}: field {key!r} must be a whole number, not {val!r}")
    if kind is list and not isinstance(val, list):
        raise FormatError(f"{path}: field {key!r} must be a list")
    return val


def read_tileset(folder, load_images: bool = True) -> TileSet:
    """Read and validate a tile set folder; every problem is a :class:`FormatError` naming the file."""
    folder = Path(folder)
    meta_path = folder / META_FILE
    if not folder.is_dir():
        raise FormatError(f"{folder}: no such tile set folder")
    try:
        doc = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise FormatError(f"{folder}: not a tile set (no {META_FILE})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{meta_path}: not readable JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise FormatError(f"{meta_path}: not a corner-tiles texture set (format {found!r})")
    if doc.get("version") != VERSION:
        raise FormatError(f"{meta_path}: unsupported version {doc.get('version')!r} (this reader knows {VERSION})")
    c = _need(doc, "colors", int, meta_path)
    t = _need(doc, "tile_size", int, meta_path)
    g = _need(doc, "gutter", int, meta_path)
    cell = _need(doc, "cell_size", int, meta_path)
    if t < 1 or g < 0 or cell != t + 2 * g:
        raise FormatError(f"{meta_path}: inconsistent sizes (tile_size {t}, gutter {g}, cell_size {cell})")
    packing = _need(doc, "packing", list, meta_path)
    problems = explain_packing(packing, c) if 2 <= c <= 8 else [f"colors {c} out of range"]
    if problems:
        raise FormatError(f"{meta_path}: invalid packing: {problems[0]}")
    m = c * c
    size = _need(doc, "atlas_size", list, meta_path)
    if list(size) != [m * cell, m * cell]:
        raise FormatError(f"{meta_path}: atlas_size {size} does not match {m}x{m} cells of {cell} px")
    channels = _need(doc, "channels", list, meta_path)
    if not channels or not isinstance(channels[0], dict) or channels[0].get("name") != "color":
        raise FormatError(f'{meta_path}: the first channel must be "color"')
    ts = TileSet(meta=doc, path=folder)
    if load_images:
        for ch in channels:
            for key in ("name", "file", "bit_depth", "components"):
                if key not in ch:
                    raise FormatError(f"{meta_path}: channel {ch.get('name', '?')!r} lacks {key!r}")
            img = read_image(folder / ch["file"])
            if img.shape[:2] != (m * cell, m * cell):
                raise FormatError(f"{folder / ch['file']}: atlas is {img.shape[1]}x{img.shape[0]} px, "
                                  f"expected {m * cell}x{m * cell}")
            if img.shape[2] != ch["components"]:
                raise FormatError(f"{folder / ch['file']}: has {img.shape[2]} components, "
                                  f"metadata says {ch['components']}")
            ts.images[ch["name"]] = img
    return ts
