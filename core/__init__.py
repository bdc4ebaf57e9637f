# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner Tiles core: corner tilings, tile sets, point sets. Pure Python + numpy/scipy/scikit-image.

This package never imports ``bpy``; the CLI is ``python -m core`` (``corner-tiles`` when installed).
One package per idea (docs/architecture.md):

- :mod:`core.tiling`: the lattice math, color modes, tile index, tiles and packings;
- :mod:`core.texture`: texture tile sets (build, format, CPU renderer, measures, image reader);
- :mod:`core.points`: blue-noise point sets (FPO, CCVT, measures, point tiles, region queries);
- :mod:`core.distribution`: multi-layer scene distribution over any region, its formats and Dask;
- shared by all: :mod:`core.errors`, :mod:`core.validate`, :mod:`core.atomic`, :mod:`core.instances`
  (the per-instance transform model), :mod:`core.terrain`, :mod:`core.cli`.
"""

from .errors import CornerTilesError, FormatError, OutputError

__all__ = ["CornerTilesError", "FormatError", "OutputError"]
