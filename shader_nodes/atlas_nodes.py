# SPDX-License-Identifier: GPL-3.0-or-later
"""Packing lookup and atlas sampling: from a tile index to the texture set's pixels.

* The packing position of a tile index is read from a tiny C^4 x 1 lookup image (8 bit, Non-Color,
  Closest): red = row from the north, green = column, as byte values. A Closest 8-bit lookup at a
  pixel centre returns exactly ``byte/255`` on every device, and ``round(255 * value)`` recovers the
  integer.
* Atlas UV of tile-local (fx, fy) in the tile at (row, col) (tileset.json format, v up from the
  image bottom in Blender): ``u = (col*cell + G + fx*PX) / W``,
  ``v = (H - row*cell - G - PX + fy*PX) / H``.
* One Image Texture node per channel, Linear filtering, images packed into the .blend. Bilinear taps
  that reach over the tile edge land in the gutter, which holds the neighbouring content.
"""

from __future__ import annotations

import numpy as np

from .builders import NodeBuilder

LUT_ROLE = "packing-lut"


def lut_pixels(lut: np.ndarray) -> np.ndarray:
    """RGBA float pixels (bottom row first, as Blender stores them) of the lookup image."""
    n = lut.shape[0]
    px = np.zeros((1, n, 4), np.float32)
    px[0, :, 0] = lut[:, 0] / 255.0
    px[0, :, 1] = lut[:, 1] / 255.0
    px[0, :, 3] = 1.0
    return px


def make_lut_image(bpy, name: str, lut: np.ndarray):
    """A packed C^4 x 1 byte image holding (row, col) per tile index."""
    if lut.max() > 255:
        raise ValueError("packing positions beyond 255 do not fit an 8-bit lookup image")
    img = bpy.data.images.new(name, width=lut.shape[0], height=1, alpha=True, float_buffer=False)
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"
    img.pixels.foreach_set(lut_pixels(lut).ravel())
    img.update()
    img.pack()
    return img


def build_packing_lookup(b: NodeBuilder, t_socket, lut_image, tiles: int, location=(0.0, 0.0), parent=None):
    """(row, col) sockets of tile index ``t_socket`` from the lookup image."""
    x, y = location
    u = b.math("MULTIPLY_ADD", t_socket, 1.0 / tiles, 0.5 / tiles, (x, y), "LUT u", parent)
    vec = b.node("ShaderNodeCombineXYZ", u, 0.5, location=(x + 160, y), label="LUT coord", parent=parent,
                 hide=True)
    tex = b.node("ShaderNodeTexImage", location=(x + 320, y), label="packing LUT", parent=parent,
                 interpolation="Closest", extension="EXTEND", image=lut_image)
    b.link(vec.outputs[0], tex.inputs["Vector"])
    sep = b.node("ShaderNodeSeparateColor", tex.outputs["Color"], location=(x + 600, y), label="row, col",
                 parent=parent, hide=True)
    row = b.math("MULTIPLY", sep.outputs[0], 255.0, 0.0, (x + 760, y), "row*255", parent)
    col = b.math("MULTIPLY", sep.outputs[1], 255.0, 0.0, (x + 760, y - 40), "col*255", parent)
    row = b.math("ROUND", row, 0.0, 0.0, (x + 920, y), "row", parent)
    col = b.math("ROUND", col, 0.0, 0.0, (x + 920, y - 40), "col", parent)
    return row, col


def build_atlas_uv(b: NodeBuilder, row, col, fx, fy, meta: dict, location=(0.0, 0.0), parent=None):
    """Atlas UV vector socket for tile-local (fx, fy) inside the tile at packing (row, col)."""
    x, y = location
    w, h = (float(v) for v in meta["atlas_size"])
    px, g, cell = float(meta["tile_size"]), float(meta["gutter"]), float(meta["cell_size"])
    u0 = b.math("MULTIPLY_ADD", col, cell / w, g / w, (x, y), "tile u0", parent)
    v0 = b.math("MULTIPLY_ADD", row, -cell / h, (h - g - px) / h, (x, y - 40), "tile v0", parent)
    u = b.math("MULTIPLY_ADD", fx, px / w, u0, (x + 160, y), "atlas u", parent)
    v = b.math("MULTIPLY_ADD", fy, px / h, v0, (x + 160, y - 40), "atlas v", parent)
    uv = b.node("ShaderNodeCombineXYZ", u, v, location=(x + 320, y), label="atlas UV", parent=parent, hide=True)
    return uv.outputs[0]


def build_atlas_lookups(b: NodeBuilder, uv_socket, images: dict, location=(0.0, 0.0), parent=None,
                        interpolation: str = "Linear"):
    """One Image Texture node per channel (``images``: name -> bpy image); returns name -> node."""
    x, y = location
    out = {}
    for k, (name, img) in enumerate(images.items()):
        tex = b.node("ShaderNodeTexImage", location=(x, y - 280 * k), label=f"atlas {name}", parent=parent,
                     interpolation=interpolation, extension="REPEAT", image=img)
        b.link(uv_socket, tex.inputs["Vector"])
        out[name] = tex
    return out
