# SPDX-License-Identifier: GPL-3.0-or-later
"""Texture tile sets (thesis ch. 3): build from example images, store, and render on the CPU.

Public API::

    from core.texture import build_tileset, load_example, read_tileset, write_tileset, render
    ts = build_tileset([load_example("gravel.png", {"normal": "gravel_n.png"})], colors=2,
                       tile_size=128, gutter=4, seed=1, out="gravel_set")
    img = render("gravel_set", cells=(8, 8), px_per_cell=64, mode="deterministic", seed=1)

See docs/texture.md for the method, the format and the sampling convention.
"""

from .._lazy import lazy_exports

#: public name -> the module that defines it; imported on first use (PEP 562), so that importing a
#: light module of this package (the CLI's argument parser, the tile-set reader) does not load the
#: builder's scipy.signal and scikit-image
_LAZY = {"Example": "build", "build_tileset": "build", "load_example": "build",
         "render": "preview", "render_tiles": "preview",
         "TileSet": "tileset_io", "read_tileset": "tileset_io", "write_tileset": "tileset_io"}

__all__ = sorted(_LAZY)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _LAZY)
