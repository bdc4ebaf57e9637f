# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender images and probability maps as the core reads them: pixels as stored values, the file
behind an image, and per-color weight images as a ``core.tiling.lattice.ProbabilityMap``.

Internal to the add-on; ``addon.api`` re-exports :func:`image_to_array` and :func:`probability_map`
for scripts. Used by ``addon.api`` (tile-set builds), ``addon.materials`` (semi-stochastic tilings)
and the operators.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import bpy
import numpy as np

from ..core.errors import CornerTilesError


def is_image(x: Any) -> bool:
    return isinstance(x, bpy.types.Image)


def _linear_to_srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def image_to_array(image: "bpy.types.Image") -> np.ndarray:
    """The pixels of a Blender image as stored values, (H, W, K) with row 0 at the top.

    8-bit images give uint8; float images (16-bit and float files, float generated images) give
    uint16, so their precision is kept. Blender holds float images in scene-linear; for a
    color-managed color space (not Non-Color) the values are encoded back to sRGB, i.e. what the file
    holds (with straight alpha un-premultiplied first: Blender keeps such buffers premultiplied). K: 1 when
    R = G = B everywhere, 3, or 4 when the alpha is not all opaque. Must run in
    Blender's main thread.
    """
    if not is_image(image):
        raise CornerTilesError(f"expected a Blender image, not {type(image).__name__}")
    n = len(image.pixels)  # loads the image if needed
    w, h = (int(v) for v in image.size)
    ch = int(image.channels)
    if w < 1 or h < 1 or n == 0 or n != w * h * ch:
        raise CornerTilesError(f"image {image.name!r} has no pixels (is its file missing?)")
    buf = np.empty(w * h * ch, np.float32)
    image.pixels.foreach_get(buf)
    px = buf.reshape(h, w, ch)[::-1]  # Blender: row 0 = bottom
    if ch >= 3:
        rgb, alpha = px[..., :3], (px[..., 3:4] if ch == 4 else None)
    else:
        rgb, alpha = px[..., :1], (px[..., 1:2] if ch == 2 else None)
    if image.is_float and image.colorspace_settings.name != "Non-Color":
        if alpha is not None and image.alpha_mode == "STRAIGHT":
            # Blender keeps such float buffers premultiplied: back to the straight values of the
            # file (where alpha is 0 the color is gone; _weight_pixels reads an unchanged file then)
            rgb = np.divide(rgb, alpha, out=np.zeros_like(rgb), where=alpha > 0)
        rgb = _linear_to_srgb(rgb)
    if rgb.shape[2] == 3 and np.array_equal(rgb[..., 0], rgb[..., 1]) and np.array_equal(rgb[..., 0], rgb[..., 2]):
        rgb = rgb[..., :1]
    if alpha is not None and not np.all(alpha >= 1.0):
        if rgb.shape[2] == 1:
            rgb = np.repeat(rgb, 3, axis=2)
        out = np.concatenate([rgb, alpha], axis=2)
    else:
        out = rgb
    out = np.clip(np.nan_to_num(out), 0.0, 1.0)
    if image.is_float:
        return np.ascontiguousarray(np.round(out * 65535.0).astype(np.uint16))
    return np.ascontiguousarray(np.round(out * 255.0).astype(np.uint8))


def _image_on_disk(image: "bpy.types.Image") -> Path | None:
    """The image's file when Blender's pixels are exactly that file (saved, unmodified, not packed)."""
    if image.packed_file is not None or image.is_dirty or image.source != "FILE" or not image.filepath:
        return None
    p = Path(bpy.path.abspath(image.filepath, library=image.library))
    return p if p.is_file() else None


def image_file_for_core(image: "bpy.types.Image") -> Path | None:
    """The image's file when core can read it instead of Blender's pixels: unchanged on disk
    (:func:`_image_on_disk`) and of a type core reads (PNG, JPEG, TIFF). Other types Blender
    loads (EXR, HDR, WebP, ...) are read from their pixels: None."""
    from ..core.texture.imageio import SUFFIXES

    p = _image_on_disk(image)
    return p if p is not None and p.suffix.lower() in SUFFIXES else None


def image_source(x: Any, what: str):
    """An example or channel source for core: paths stay paths, images become files or arrays."""
    if is_image(x):
        return image_file_for_core(x) or image_to_array(x), x.name
    if isinstance(x, (str, os.PathLike)):
        s = str(x)
        if s.startswith("skimage:"):
            return s, s.split(":", 1)[1]
        p = Path(bpy.path.abspath(s)) if s.startswith("//") else Path(s)
        return p, p.stem
    if isinstance(x, np.ndarray):
        return x, what
    raise CornerTilesError(f"{what}: expected an image file path, a Blender image or a pixel array, "
                           f"not {type(x).__name__}")


# ----------------------------------------------------------------------------- probability maps

def _weight_pixels(x: Any, what: str) -> np.ndarray:
    """A weight image as float (H, W, K) in [0, 1], row 0 at the top (north)."""
    from ..core.texture.imageio import SUFFIXES, read_image

    if is_image(x):
        arr = None
        if x.is_float and x.alpha_mode == "STRAIGHT" and x.colorspace_settings.name != "Non-Color":
            # Blender premultiplies these (the colors under alpha 0 are gone): an unchanged file is
            # read itself when it has an alpha channel that is not all opaque
            disk = _image_on_disk(x)
            if disk is not None and disk.suffix.lower() in SUFFIXES:
                arr = read_image(disk)
                if arr.ndim != 3 or arr.shape[2] != 4 or np.all(arr[..., 3] == np.iinfo(arr.dtype).max):
                    arr = None
        if arr is None:
            arr = image_to_array(x)  # what Blender shows (any file type Blender reads, packed, painted)
    else:
        src, _name = image_source(x, what)
        arr = read_image(src) if isinstance(src, Path) else np.asarray(src)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise CornerTilesError(f"{what}: expected a gray, RGB or RGBA image, not an array of shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr.astype(np.float64) / 255.0
    if arr.dtype == np.uint16:
        return arr.astype(np.float64) / 65535.0
    return arr.astype(np.float64)


def check_extent(extent: Any) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` in lattice cells as floats, or a :class:`CornerTilesError` saying what is wrong."""
    from ..core.tiling.formula import COORD_LIMIT_NODES

    try:
        vals = tuple(float(v) for v in extent)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the probability map extent must be four numbers (x0, y0, x1, y1), "
                               f"not {extent!r}") from None
    if len(vals) != 4:
        raise CornerTilesError(f"the probability map extent must be four numbers (x0, y0, x1, y1), "
                               f"not {len(vals)}")
    x0, y0, x1, y1 = vals
    if not all(math.isfinite(v) and abs(v) <= COORD_LIMIT_NODES for v in vals):
        raise CornerTilesError(f"the probability map extent {vals} must be finite lattice coordinates "
                               f"within +-{COORD_LIMIT_NODES}")
    if not (x1 > x0 and y1 > y0):
        raise CornerTilesError(f"the probability map extent {vals} is empty: x1 must be greater than x0 "
                               "and y1 greater than y0")
    return vals


def probability_map(probability: Any, colors: int, extent: Any = None):
    """The :class:`core.tiling.lattice.ProbabilityMap` of a semi-stochastic tiling with ``colors`` colors.

    ``probability``: a ``ProbabilityMap`` (then ``extent`` must be None: it has its own); a list of
    one grayscale image per color (Blender images, file paths or arrays; of a color image the mean
    of R, G, B counts); or one RGB(A) image with one channel per color (C <= 4; R = color 0,
    G = 1, B = 2, A = 3; an image without alpha counts as opaque). ``extent``: ``(x0, y0, x1, y1)``
    in lattice cells: the rectangle of the lattice the images are stretched over (row 0 of an
    image = the north edge y1); outside it the border pixels continue. Brighter = more likely;
    only the ratios between the colors at a point matter, and a point where every weight is zero
    gets equal odds. Must run in Blender's main thread when Blender images are given.
    """
    from ..core.tiling import lattice
    from ..core.tiling.tiles import check_colors

    c = check_colors(colors)
    if isinstance(probability, lattice.ProbabilityMap):
        if extent is not None:
            raise CornerTilesError("a ProbabilityMap has its own extent; do not pass another one")
        check_extent(probability.extent)  # the same limits as an extent given with images
        pm = probability
    else:
        if probability is None:
            raise CornerTilesError("the semi-stochastic mode needs probability maps: one grayscale image per "
                                   "color, or one RGB(A) image with one channel per color")
        srcs = list(probability) if isinstance(probability, (list, tuple)) else [probability]
        if extent is None:
            raise CornerTilesError("give the probability map's extent (x0, y0, x1, y1) in lattice cells")
        ext = check_extent(extent)
        if len(srcs) == 1 and c > 4:
            raise CornerTilesError(f"one image holds at most 4 color weights (RGBA), the tile set has {c} colors; "
                                   "give one grayscale image per color")
        if len(srcs) == 1:
            px = _weight_pixels(srcs[0], "the probability image")
            if px.shape[2] == 1:
                raise CornerTilesError(f"the probability image is grayscale, so every color would get the same "
                                       f"weight; give one RGB(A) image with a channel per color or {c} "
                                       "grayscale images, one per color")
            if px.shape[2] == 3:
                px = np.concatenate([px, np.ones_like(px[..., :1])], axis=2)
            planes = [px[..., k] for k in range(c)]
        elif len(srcs) == c:
            planes = []
            for k, src in enumerate(srcs):
                px = _weight_pixels(src, f"the probability image of color {k}")
                planes.append(px[..., 0] if px.shape[2] == 1 else px[..., :3].mean(axis=2))
            sizes = {p.shape for p in planes}
            if len(sizes) > 1:
                got = ", ".join(f"{p.shape[1]}x{p.shape[0]}" for p in planes)
                raise CornerTilesError(f"the probability images must all have the same size, not {got} px")
        else:
            raise CornerTilesError(f"{len(srcs)} probability images given for a tile set of {c} colors; give "
                                   f"{c} grayscale images (one per color) or one RGB(A) image with a channel "
                                   "per color")
        pm = lattice.ProbabilityMap(np.stack(planes), ext)
    if pm.colors != c:
        raise CornerTilesError(f"the probability map has {pm.colors} colors, the tile set has {c}")
    if not np.any(pm.weights > 0):
        raise CornerTilesError("the probability maps are zero everywhere; paint where each color may appear "
                               "(brighter = more likely)")
    return pm
