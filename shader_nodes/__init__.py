# SPDX-License-Identifier: GPL-3.0-or-later
"""Node-tree builders: the corner tiling as Blender nodes (shader and geometry-node trees).

Public API (importing this package does not import bpy; the builders do when called):

* :func:`build_tiling_group` -- shader node group mapping a texture tile set onto the UV grid.
* :func:`build_tile_index_nodes` -- lattice cell (i, j) -> tile index, for any node tree
  (the geometry-nodes scatter reuses it).
* :class:`NodeOps` -- the ``core.tiling.formula`` ops backend that emits Math nodes.
* :data:`MODES`, :func:`cell_tile_index` -- the corner-color modes; the same index on any
  backend (``core.tiling.formula.NP`` for numpy).
"""

from .lattice_nodes import MODES, build_tile_index_nodes, cell_tile_index, color_function
from .ops import NodeOps
from .tiling_group import build_tiling_group

__all__ = ["MODES", "NodeOps", "build_tile_index_nodes", "build_tiling_group",
           "cell_tile_index", "color_function"]
