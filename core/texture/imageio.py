# SPDX-License-Identifier: GPL-3.0-or-later
"""Image reading and writing for texture tile sets.

Reading goes through imageio (Pillow / tifffile plugins, installed with scikit-image); every problem
becomes a :class:`core.errors.FormatError` naming the file. Writing PNG uses a small encoder of our
own (zlib, filter "Up"), because Pillow cannot write 16-bit RGB(A) PNGs; that keeps 16-bit input
16-bit in the atlas. Images are returned as ``(H, W, K)`` arrays (K = 1, 3 or 4), dtype uint8 or
uint16, row 0 at the top (north).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from ..errors import FormatError

SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")


def _png_header(path: Path):
    """(width, height, bit_depth, color_type) from a PNG's IHDR, or None if not a PNG."""
    with open(path, "rb") as fh:
        head = fh.read(33)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or len(head) < 33 or head[12:16] != b"IHDR":
        return None
    w, h, depth, ctype = struct.unpack(">IIBB", head[16:26])
    return w, h, depth, ctype


def _read_png_own(path: Path) -> np.ndarray:
    """Decode a non-interlaced 8/16-bit gray/RGB/RGBA PNG (used where Pillow would drop to 8 bit)."""
    data = path.read_bytes()
    pos, idat, ihdr = 8, [], None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if len(body) != length:
            raise FormatError(f"{path}: the PNG file is truncated")
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + length
    if ihdr is None:
        raise FormatError(f"{path}: not a PNG image (no header)")
    w, h, depth, ctype, _, _, interlace = ihdr
    comps = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if comps is None or depth not in (8, 16) or interlace:
        raise FormatError(f"{path}: unsupported PNG kind (color type {ctype}, {depth} bit, interlace {interlace})")
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error:
        raise FormatError(f"{path}: the PNG file is truncated or corrupt") from None
    bpp = comps * depth // 8
    stride = w * bpp
    if len(raw) < h * (stride + 1):
        raise FormatError(f"{path}: the PNG file is truncated")
    rows = np.frombuffer(raw[: h * (stride + 1)], np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), np.int32)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f, line = rows[y, 0], rows[y, 1:].astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        elif f == 1:  # Sub: running sum per byte lane
            cur = (np.cumsum(line.reshape(-1, bpp), axis=0) & 255).ravel()
        else:  # Average / Paeth: sequential in x
            cur = line.copy()
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                if f == 3:
                    cur[x] = (cur[x] + ((a + b) >> 1)) & 255
                else:
                    c = prev[x - bpp] if x >= bpp else 0
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                    cur[x] = (cur[x] + pr) & 255
        out[y] = cur
        prev = cur
    buf = out.astype(np.uint8)
    if depth == 16:
        img = buf.reshape(h, w * comps, 2)
        img = (img[..., 0].astype(np.uint16) << 8) | img[..., 1]
    else:
        img = buf
    return img.reshape(h, w, comps)


def read_image(path) -> np.ndarray:
    """Read an image as (H, W, K) uint8/uint16 (K = 1, 3, 4; gray+alpha becomes RGBA)."""
    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path}: no such file")
    if path.is_dir():
        raise FormatError(f"{path}: is a folder, not an image")
    if path.suffix.lower() not in SUFFIXES:
        raise FormatError(f"{path}: unsupported image type {path.suffix!r} (use PNG, JPEG or TIFF)")
    try:
        if path.stat().st_size == 0:
            raise FormatError(f"{path}: the file is empty, not a readable image")
        hdr = _png_header(path)
    except OSError as exc:
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        if hdr is not None and hdr[2] == 16 and hdr[3] in (2, 4, 6):
            img = _read_png_own(path)  # Pillow reads 16-bit colour PNGs as 8 bit
        else:
            import imageio.v3 as iio

            plugin = "tifffile" if path.suffix.lower() in (".tif", ".tiff") else "pillow"
            img = np.asarray(iio.imread(path, plugin=plugin))
    except FormatError:
        raise
    except Exception as exc:  # imageio/Pillow raise many kinds for broken files
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if "can not handle the given uri" in msg or "cannot identify image file" in msg:
            # the decoders found no image format they know in the bytes: say so, not their wording
            raise FormatError(f"{path}: not a readable image (its contents are not PNG, JPEG or TIFF data)") from None
        raise FormatError(f"{path}: unreadable or truncated image ({msg})") from None
    if img.dtype == bool:
        img = img.astype(np.uint8) * 255
    if img.dtype not in (np.uint8, np.uint16):
        if np.issubdtype(img.dtype, np.floating):
            img = np.clip(np.nan_to_num(img), 0, 1)
            img = np.round(img * 65535).astype(np.uint16)
        else:
            raise FormatError(f"{path}: unsupported pixel type {img.dtype} (use 8 or 16 bit)")
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] not in (1, 2, 3, 4):
        raise FormatError(f"{path}: unsupported image layout {img.shape} (need gray, RGB or RGBA)")
    if img.shape[2] == 2:  # gray + alpha -> RGBA
        img = np.concatenate([img[..., :1]] * 3 + [img[..., 1:]], axis=2)
    if img.shape[0] < 1 or img.shape[1] < 1:
        raise FormatError(f"{path}: the image is empty")
    return np.ascontiguousarray(img)


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def png_bytes(img: np.ndarray, level: int = 6) -> bytes:
    """Encode (H, W[, K]) uint8/uint16 as PNG bytes (filter Up on every row)."""
    a = np.asarray(img)
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, k = a.shape
    ctype = {1: 0, 2: 4, 3: 2, 4: 6}[k]
    if a.dtype == np.uint16:
        depth = 16
        rows = a.astype(">u2").view(np.uint8).reshape(h, w * k * 2)
    elif a.dtype == np.uint8:
        depth = 8
        rows = a.reshape(h, w * k)
    else:
        raise TypeError(f"png_bytes needs uint8 or uint16, not {a.dtype}")
    up = rows.copy()
    up[1:] = rows[1:] - rows[:-1]  # uint8 wrap-around is the PNG "Up" filter
    lines = np.concatenate([np.full((h, 1), 2, np.uint8), up], axis=1)
    lines[0, 0] = 2
    ihdr = struct.pack(">IIBBBBB", w, h, depth, ctype, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr)
            + _chunk(b"IDAT", zlib.compress(lines.tobytes(), level)) + _chunk(b"IEND", b""))


def write_png(path, img: np.ndarray, **kw) -> None:
    """Write ``img`` as PNG, atomically (:func:`core.atomic.write_bytes`; keywords go there)."""
    from ..atomic import write_bytes

    kw.setdefault("option", None)
    write_bytes(path, png_bytes(img), **kw)


def to_float(img: np.ndarray) -> np.ndarray:
    """uint8/uint16 -> float32 in [0, 1]."""
    scale = 65535.0 if img.dtype == np.uint16 else 255.0
    return img.astype(np.float32) / scale


def from_float(img: np.ndarray, bit_depth: int) -> np.ndarray:
    """float in [0, 1] -> uint8 or uint16 (rounded, clipped)."""
    top = 65535 if bit_depth == 16 else 255
    return np.round(np.clip(img, 0, 1) * top).astype(np.uint16 if bit_depth == 16 else np.uint8)
