# SPDX-License-Identifier: GPL-3.0-or-later
"""Texture tile sets (thesis ch. 3): build from example images, store, and render on the CPU.

Public API::

    from core.texture import build_tileset, load_example, read_tileset, write_tileset, render
    ts = build_tileset([load_example("gravel.png", {"normal": "gravel_n.png"})], colors=2,
                       tile_size=128, gutter=4, seed=1, out="gravel_set")
    img = render("gravel_set", cells=(8, 8), px_per_cell=64, mode="deterministic", seed=1)

See docs/texture.md for the method, the format and the sampling convention.
"""

from .build import Example, build_tileset, load_example
from .preview import render, render_tiles
from .tileset_io import TileSet, read_tileset, write_tileset

__all__ = ["Example", "TileSet", "build_tileset", "load_example", "read_tileset", "render",
           "render_tiles", "write_tileset"]
