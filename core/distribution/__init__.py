# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene distribution: instance transforms of several scatter layers for any region of an unbounded world.

What lives where (README.md beside this file says more):

* :mod:`.engine` -- layers, the per-id hash, avoidance between layers, :class:`Distribution`
  (query any rectangle, bit-identical to the crop of a larger query).
* :mod:`.plan` -- splitting a region into parts whose outputs concatenate to the whole.
* :mod:`.writers` -- streaming writers of the rows (csv, npy, json).
* :mod:`.cli` -- ``python -m core scatter``.

The names below are imported lazily (``from core.distribution import Distribution`` loads the engine
only then), so building the command-line parser does not import numpy's heavier friends.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "DTYPE": "engine", "FIELDS": "engine", "DEFAULT_CHUNK_POINTS": "engine", "MAX_LAYERS": "engine",
    "MAX_MARGIN_POINTS": "engine", "Layer": "engine", "parse_layer": "engine", "check_layer": "engine",
    "hash_unit": "engine", "near_any": "engine", "Distribution": "engine",
    "shard": "plan",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
