# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner tilings: the lattice, its colors and tile indices, and the packings (thesis ch. 2-3).

Everything the textures, the point tiles and the node trees agree on about *which tile goes where*
lives here, written once (docs/architecture.md, "Lattice and tile index"):

- :mod:`core.tiling.formula`: the lattice math (hashes, the three color modes, the tile index) over
  a small set of exact integer operations, so that numpy (``formula.NP``), the shader nodes and the
  geometry nodes (``shader_nodes.ops.NodeOps``) evaluate the same function; the mode vocabulary
  (``MODES``, ``mode_name``) and the seed and coordinate limits;
- :mod:`core.tiling.lattice`: that math on numpy arrays with the user-facing pieces (validation,
  probability maps for the semi-stochastic mode, corner and tile grids);
- :mod:`core.tiling.tiles`: the index <-> corner-color convention, complete and pruned tile sets;
- :mod:`core.tiling.packing`, :mod:`core.tiling.packing_search`: every tile once in a C^2 x C^2
  toroidal grid (the texture atlas layout); the shipped packings are ``core/data/packing_c*.json``;
- :mod:`core.tiling.measures`: same-color clusters, color statistics, local repetition of a tiling;
- :mod:`core.tiling.cli`: ``python -m core tiling`` and ``python -m core packing``.

Import from the modules (``from core.tiling.lattice import tile_grid``); the package itself
re-exports nothing, so importing one module does not load the others.
"""
