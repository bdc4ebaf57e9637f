# SPDX-License-Identifier: GPL-3.0-or-later
"""Terrain: a height image over a world rectangle, sampled bilinearly, with its exact normals.

A :class:`Terrain` stretches a height image over the world extent ``(x0, y0, x1, y1)`` and maps its
values to heights in ``height_range = (lo, hi)``: integer images (8/16-bit PNG, TIFF) by
``lo + (hi - lo) * value / type max``, float images (EXR, float arrays) by ``lo + (hi - lo) * value``
(so ``height_range=(0, 1)``, the default, takes an EXR's values as heights in world units).

Conventions (docs/terrain.md):

* **Row 0 is the north edge** (``y = y1``), columns grow east, as for density images
  (``core.points.region.sample_image``) and as image files store them.
* **Pixel registration.** ``"area"`` (default, the density images' convention): pixel ``(r, c)``
  covers ``[x0 + c dx, x0 + (c+1) dx) x (y1 - (r+1) dy, y1 - r dy]`` and its value sits at the pixel's
  centre. ``"point"``: the pixel centres of the first and last columns/rows lie on the extent's
  edges (a 1025 x 1025 heightmap for a 1024 m square with 1 m between samples).
* **Bilinear** between the four nearest pixel centres. Outside the hull of the pixel centres
  (half a pixel wide at the extent's edges with ``"area"``, and anywhere outside the extent) the
  coordinate is **clamped**: the height continues flat from the edge pixels.
* **Normals** are the exact normals of that surface: with ``g = (dh/dx, dh/dy)`` the analytic
  derivative of the bilinear patch a point lies in, ``n = (-g_x, -g_y, 1) / |(-g_x, -g_y, 1)|`` (+Z
  up, unit length). On a cell border the patch of the cell to the south-east is used (one-sided);
  where a coordinate is clamped its derivative is 0. **Slope** is ``atan(|g|)`` in degrees (0 flat,
  90 vertical); **altitude** is the height.

Everything is vectorised (points are processed in blocks of :data:`BLOCK` to bound memory);
1e6 points take a fraction of a second.

Images are read by :func:`read_height_image`: PNG and TIFF through ``core.texture.imageio.read_image``
(the project's one image reader: 8/16 bit; a float TIFF arrives clipped to [0, 1] and quantised to
16 bit), EXR through :func:`read_exr`, a small reader of our own (neither numpy, scipy, scikit-image
nor imageio's installed plugins read OpenEXR): scanline files, uncompressed, ZIPS or ZIP, half /
float / uint channels, channel ``Y``, else ``R``, else the only channel.
"""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .errors import CornerTilesError, FormatError

BLOCK = 1 << 20  # points per block of work
REGISTRATIONS = ("area", "point")


class TerrainSample(NamedTuple):
    """Height (n,), unit normal (n, 3) and slope in degrees (n,) at points."""

    height: np.ndarray
    normal: np.ndarray
    slope: np.ndarray


def _pair(value, name: str, *, ordered: bool = True) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise CornerTilesError(f"{name} must be two numbers (low, high), not {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise CornerTilesError(f"{name} must be finite numbers, not {value!r}")
    if ordered and lo > hi:
        raise CornerTilesError(f"{name} must have low <= high, not {value!r}")
    return lo, hi


def check_extent(extent) -> tuple[float, float, float, float]:
    try:
        x0, y0, x1, y1 = (float(v) for v in extent)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the terrain extent must be four numbers X0 Y0 X1 Y1, not {extent!r}") from None
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        raise CornerTilesError(f"the terrain extent must be finite numbers, not {extent!r}")
    if not (x1 > x0 and y1 > y0):
        raise CornerTilesError(f"the terrain extent ({x0:g}, {y0:g}) - ({x1:g}, {y1:g}) is empty: "
                               "need X1 > X0 and Y1 > Y0")
    return x0, y0, x1, y1


def _height_array(image) -> tuple[np.ndarray, float]:
    """(2-D array of the stored values, their full-scale value): the first channel of an image."""
    a = np.asarray(image)
    if a.ndim == 3 and 1 <= a.shape[2] <= 4:
        a = a[:, :, 0]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise CornerTilesError(f"a height image must be a 2-D (or gray/RGB) array, not shape {np.shape(image)}")
    if a.dtype.kind in "iu":
        full = float(np.iinfo(a.dtype).max)
    elif a.dtype.kind == "f":
        if a.dtype.itemsize > 8:
            a = a.astype(np.float64)
        full = 1.0
        if not np.all(np.isfinite(a)):
            raise CornerTilesError("the height image contains NaN or infinite values")
    else:
        raise CornerTilesError(f"a height image must hold numbers, not {a.dtype}")
    return np.ascontiguousarray(a), full


class Terrain:
    """Heights from ``image`` (array, gray or first channel) over ``extent`` = (x0, y0, x1, y1),
    mapped to ``height_range`` = (lo, hi); ``registration`` ``"area"`` or ``"point"`` (module docstring)."""

    def __init__(self, image, extent, height_range=(0.0, 1.0), *, registration: str = "area"):
        self.extent = check_extent(extent)
        self.height_range = _pair(height_range, "the height range")
        if registration not in REGISTRATIONS:
            raise CornerTilesError(f"the pixel registration must be 'area' or 'point', not {registration!r}")
        self.registration = registration
        self._raw, full = _height_array(image)
        self.shape = self._raw.shape
        h, w = self.shape
        if registration == "point" and (w < 2 or h < 2):
            raise CornerTilesError(f"a {w} x {h} image has no pixel spacing: 'point' registration needs "
                                   "at least 2 x 2 pixels")
        lo, hi = self.height_range
        self._offset = lo
        self._scale = (hi - lo) / full
        x0, y0, x1, y1 = self.extent
        if registration == "area":
            self._sx, self._sy, self._o = w / (x1 - x0), h / (y1 - y0), -0.5
        else:
            self._sx, self._sy, self._o = (w - 1) / (x1 - x0), (h - 1) / (y1 - y0), 0.0

    @classmethod
    def from_file(cls, path, extent, height_range=(0.0, 1.0), *, registration: str = "area",
                  channel: str | None = None) -> "Terrain":
        """A terrain from a height image file (:func:`read_height_image`)."""
        return cls(read_height_image(path, channel), extent, height_range, registration=registration)

    # ---- evaluation
    def _axis(self, t, scale, n):
        """Clamped pixel coordinate -> (first index, fraction, derivative factor) along one axis."""
        u = t * scale + self._o
        inside = (u >= 0) & (u <= n - 1)
        u = np.clip(u, 0.0, n - 1.0)
        if n == 1:
            return np.zeros(u.shape, np.int64), np.zeros(u.shape), np.zeros(u.shape)
        i0 = np.minimum(u.astype(np.int64), n - 2)  # u >= 0: truncation is floor
        return i0, u - i0, np.where(inside, scale, 0.0)

    def _block(self, x, y, want_gradient: bool):
        x0, _, _, y1 = self.extent
        h, w = self.shape
        c0, fu, dx = self._axis(x - x0, self._sx, w)
        r0, fv, dy = self._axis(y1 - y, self._sy, h)
        flat = self._raw.ravel()
        k = r0 * w + c0
        c1 = 0 if w == 1 else 1
        r1 = 0 if h == 1 else w
        h00 = flat[k].astype(np.float64)
        h01 = flat[k + c1].astype(np.float64)
        h10 = flat[k + r1].astype(np.float64)
        h11 = flat[k + r1 + c1].astype(np.float64)
        d0, d1 = h01 - h00, h11 - h10  # along u on the north / south row of the cell
        value = h00 + fu * d0 + fv * ((h10 - h00) + fu * (d1 - d0))
        height = self._offset + self._scale * value
        if not want_gradient:
            return height, None
        du = d0 + fv * (d1 - d0)
        dv = (h10 - h00) + fu * (d1 - d0)
        gx = self._scale * du * dx
        gy = -self._scale * dv * dy  # v (rows) grows to the south
        return height, np.stack([gx, gy], axis=-1)

    def _evaluate(self, x, y, want_gradient: bool):
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        shape = x.shape
        x, y = x.ravel(), y.ravel()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise CornerTilesError("terrain sample points must have finite coordinates")
        height = np.empty(x.size)
        grad = np.empty((x.size, 2)) if want_gradient else None
        for s in range(0, x.size, BLOCK):
            hb, gb = self._block(x[s:s + BLOCK], y[s:s + BLOCK], want_gradient)
            height[s:s + BLOCK] = hb
            if want_gradient:
                grad[s:s + BLOCK] = gb
        return height.reshape(shape), None if grad is None else grad.reshape(shape + (2,))

    def height(self, x, y) -> np.ndarray:
        """Bilinear height at points (x, y) (any broadcastable shapes)."""
        return self._evaluate(x, y, False)[0]

    def gradient(self, x, y) -> np.ndarray:
        """(..., 2) exact derivatives (dh/dx, dh/dy) of the bilinear surface."""
        return self._evaluate(x, y, True)[1]

    def normal(self, x, y) -> np.ndarray:
        """(..., 3) unit normals of the surface (+Z up)."""
        return normals_from_gradient(self.gradient(x, y))

    def slope(self, x, y) -> np.ndarray:
        """Slope in degrees (0 flat .. 90 vertical)."""
        return slope_degrees(self.gradient(x, y))

    def sample(self, x, y) -> TerrainSample:
        """Height, normal and slope at once (one pass over the image)."""
        height, g = self._evaluate(x, y, True)
        return TerrainSample(height, normals_from_gradient(g), slope_degrees(g))

    # ---- masks
    def slope_between(self, x, y, lo: float, hi: float) -> np.ndarray:
        """Mask of the points whose slope (degrees) lies in [lo, hi]."""
        lo, hi = _pair((lo, hi), "the slope range")
        if lo < 0 or hi > 90:
            raise CornerTilesError(f"slopes are 0..90 degrees; the range ({lo:g}, {hi:g}) is outside")
        s = self.slope(x, y)
        return (s >= lo) & (s <= hi)

    def altitude_between(self, x, y, lo: float, hi: float) -> np.ndarray:
        """Mask of the points whose height lies in [lo, hi]."""
        lo, hi = _pair((lo, hi), "the altitude range")
        h = self.height(x, y)
        return (h >= lo) & (h <= hi)

    def mask(self, x, y, *, slope=None, altitude=None) -> np.ndarray:
        """Points passing both limits (``slope``/``altitude``: (lo, hi) or None), in one pass."""
        height, g = self._evaluate(x, y, slope is not None)
        keep = np.ones(height.shape, bool)
        if slope is not None:
            lo, hi = _pair(slope, "the slope range")
            if lo < 0 or hi > 90:
                raise CornerTilesError(f"slopes are 0..90 degrees; the range ({lo:g}, {hi:g}) is outside")
            s = slope_degrees(g)
            keep &= (s >= lo) & (s <= hi)
        if altitude is not None:
            lo, hi = _pair(altitude, "the altitude range")
            keep &= (height >= lo) & (height <= hi)
        return keep


def normals_from_gradient(g) -> np.ndarray:
    """Unit normals ``(-gx, -gy, 1) / norm`` of a height field with gradient ``g`` (..., 2)."""
    g = np.asarray(g, np.float64)
    n = np.concatenate([-g, np.ones(g.shape[:-1] + (1,))], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def slope_degrees(g) -> np.ndarray:
    """Slope ``atan(|g|)`` in degrees of gradients (..., 2)."""
    g = np.asarray(g, np.float64)
    return np.degrees(np.arctan(np.hypot(g[..., 0], g[..., 1])))


# ----------------------------------------------------------------------------- reading images

def read_height_image(path, channel: str | None = None) -> np.ndarray:
    """A height image file as a 2-D array, row 0 = north: EXR (:func:`read_exr`, float32), else
    PNG/TIFF through ``core.texture.imageio.read_image`` (uint8/uint16, the first channel)."""
    path = Path(path)
    if path.suffix.lower() == ".exr":
        return read_exr(path, channel)
    if channel is not None:
        raise CornerTilesError(f"{path}: a channel can only be chosen in an EXR file")
    from .texture.imageio import read_image

    return read_image(path)[:, :, 0]


_EXR_MAGIC = 20000630
_COMPRESSIONS = {0: "none", 1: "RLE", 2: "ZIPS", 3: "ZIP", 4: "PIZ", 5: "PXR24", 6: "B44", 7: "B44A",
                 8: "DWAA", 9: "DWAB", 10: "HTJ2K"}
_LINES_PER_CHUNK = {0: 1, 2: 1, 3: 16}
_PIXEL_TYPES = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}


def _cstr(data: bytes, pos: int, path: Path) -> tuple[str, int]:
    end = data.find(b"\0", pos)
    if end < 0:
        raise FormatError(f"{path}: the EXR header is truncated")
    return data[pos:end].decode("latin-1"), end + 1


def _exr_header(data: bytes, path: Path):
    if len(data) < 8 or struct.unpack("<i", data[:4])[0] != _EXR_MAGIC:
        raise FormatError(f"{path}: not an OpenEXR file")
    flags = struct.unpack("<I", data[4:8])[0]
    if flags & 0x1000:
        raise FormatError(f"{path}: multi-part EXR files are not supported (save a single-part scanline EXR)")
    if flags & 0x800:
        raise FormatError(f"{path}: deep EXR files are not supported")
    if flags & 0x200:
        raise FormatError(f"{path}: tiled EXR files are not supported (save it as scanlines)")
    pos, attrs = 8, {}
    while True:
        name, pos = _cstr(data, pos, path)
        if name == "":
            break
        typ, pos = _cstr(data, pos, path)
        if pos + 4 > len(data):
            raise FormatError(f"{path}: the EXR header is truncated")
        (size,) = struct.unpack("<i", data[pos:pos + 4])
        pos += 4
        if size < 0 or pos + size > len(data):
            raise FormatError(f"{path}: the EXR header is truncated")
        attrs[name] = (typ, data[pos:pos + size])
        pos += size
    for need in ("channels", "compression", "dataWindow"):
        if need not in attrs:
            raise FormatError(f"{path}: the EXR header has no {need!r} attribute")
    channels, raw, p = [], attrs["channels"][1], 0
    while p < len(raw) and raw[p] != 0:
        name, p = _cstr(raw, p, path)
        if p + 16 > len(raw):
            raise FormatError(f"{path}: the EXR channel list is truncated")
        ptype, _, xs, ys = struct.unpack("<iB3xii", raw[p:p + 16])
        p += 16
        if ptype not in _PIXEL_TYPES:
            raise FormatError(f"{path}: EXR channel {name!r} has an unknown pixel type {ptype}")
        if xs != 1 or ys != 1:
            raise FormatError(f"{path}: EXR channel {name!r} is subsampled ({xs} x {ys}); not supported")
        channels.append((name, _PIXEL_TYPES[ptype]))
    if not channels:
        raise FormatError(f"{path}: the EXR file has no channels")
    compression = attrs["compression"][1][0]
    xmin, ymin, xmax, ymax = struct.unpack("<iiii", attrs["dataWindow"][1][:16])
    width, height = xmax - xmin + 1, ymax - ymin + 1
    if width < 1 or height < 1:
        raise FormatError(f"{path}: the EXR image is empty")
    return channels, compression, (xmin, ymin, width, height), pos


def _unzip(chunk: bytes, size: int, path: Path) -> np.ndarray:
    """OpenEXR's ZIP/ZIPS chunk: zlib, then the byte predictor undone and the two halves interleaved."""
    try:
        t = np.frombuffer(zlib.decompress(chunk), np.uint8)
    except zlib.error:
        raise FormatError(f"{path}: an EXR data block is corrupt") from None
    if t.size != size:
        raise FormatError(f"{path}: an EXR data block has {t.size} bytes, expected {size}")
    d = t.astype(np.int64)
    d[1:] -= 128
    t = (np.cumsum(d) & 255).astype(np.uint8)
    out = np.empty(size, np.uint8)
    half = (size + 1) // 2
    out[0::2] = t[:half]
    out[1::2] = t[half:]
    return out


def read_exr(path, channel: str | None = None) -> np.ndarray:
    """One channel of a scanline OpenEXR file as float32 (H, W), row 0 = the top (north) row.

    ``channel``: its name; default ``Y``, else ``R``, else the file's only channel. Supported:
    single-part scanline files, compression none / ZIPS / ZIP, half, float and uint channels;
    anything else gets a :class:`FormatError` naming what is not supported.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no such file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    channels, compression, (_, ymin, width, height), pos = _exr_header(data, path)
    names = [c[0] for c in channels]
    if channel is None:
        channel = next((c for c in ("Y", "R") if c in names), names[0] if len(names) == 1 else None)
        if channel is None:
            raise FormatError(f"{path}: the EXR file has channels {', '.join(names)}; none is Y or R "
                              "(choose one by name)")
    elif channel not in names:
        raise FormatError(f"{path}: the EXR file has no channel {channel!r} (it has {', '.join(names)})")
    if compression not in _LINES_PER_CHUNK:
        raise FormatError(f"{path}: EXR compression {_COMPRESSIONS.get(compression, compression)} is not "
                          "supported; save it uncompressed, ZIP or ZIPS (or as a 16-bit PNG/TIFF)")
    lines = _LINES_PER_CHUNK[compression]
    line_bytes = width * sum(dt.itemsize for _, dt in channels)
    offset = 0
    for name, dt in channels:
        if name == channel:
            ctype = dt
            break
        offset += width * dt.itemsize
    n_chunks = -(-height // lines)
    if pos + 8 * n_chunks > len(data):
        raise FormatError(f"{path}: the EXR file is truncated (offset table)")
    table = np.frombuffer(data, "<u8", n_chunks, pos)
    out = np.empty((height, width), np.float32)
    filled = np.zeros(height, bool)
    for start in table:
        start = int(start)
        if start + 8 > len(data):
            raise FormatError(f"{path}: the EXR file is truncated")
        y, size = struct.unpack("<ii", data[start:start + 8])
        row = y - ymin
        if not (0 <= row < height) or row % lines:
            raise FormatError(f"{path}: an EXR data block starts at an unexpected line {y}")
        count = min(lines, height - row)
        chunk = data[start + 8:start + 8 + size]
        if len(chunk) != size or size < 0:
            raise FormatError(f"{path}: the EXR file is truncated")
        expected = count * line_bytes
        if compression == 0 or size == expected:  # a block that would not shrink is stored raw
            if size != expected:
                raise FormatError(f"{path}: an EXR data block has {size} bytes, expected {expected}")
            block = np.frombuffer(chunk, np.uint8)
        else:
            block = _unzip(chunk, expected, path)
        block = block.reshape(count, line_bytes)[:, offset:offset + width * ctype.itemsize]
        out[row:row + count] = np.ascontiguousarray(block).view(ctype).astype(np.float32)
        filled[row:row + count] = True
    if not filled.all():
        raise FormatError(f"{path}: the EXR file lacks the data of {int((~filled).sum())} lines")
    return out
