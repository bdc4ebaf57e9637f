# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene distribution: instance transforms of several scatter layers for any region of an unbounded world.

What lives where (README.md beside this file says more):

* :mod:`.engine` -- layers, the per-id hash, avoidance between layers, :class:`Distribution`
  (query any rectangle, bit-identical to the crop of a larger query).
* :mod:`.parts` -- the grid (bands x columns), :func:`plan` of N parts whose outputs concatenate to
  the single-process output, :func:`shard` (``--tile-of`` of whole bands).
* :mod:`.writers` -- the public streaming part writer (csv, npy + JSON sidecar, json, Parquet),
  :func:`describe` (what an output holds), :func:`write_cells`.
* :mod:`.cluster` -- ``--dask``: one task per part on a Dask cluster, a manifest.
* :mod:`.cli` -- ``python -m core scatter``.

The names below are imported lazily (``from core.distribution import Distribution`` loads the engine
only then), so building the command-line parser does not import numpy's heavier friends.
"""

from __future__ import annotations

from .._lazy import lazy_exports

_EXPORTS = {
    "DTYPE": "engine", "FIELDS": "engine", "DEFAULT_CHUNK_POINTS": "engine", "MAX_LAYERS": "engine",
    "MAX_MARGIN_POINTS": "engine", "Layer": "engine", "parse_layer": "engine", "check_layer": "engine",
    "near_any": "engine", "Distribution": "engine", "min_distance": "engine",
    "spacing_for_min_distance": "engine",
    "shard": "parts", "plan": "parts", "Plan": "parts", "Part": "parts", "Grid": "parts", "grid_for": "parts",
    "part_of": "parts",
    "open_writer": "writers", "describe": "writers", "write_cells": "writers", "FORMATS": "writers",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
