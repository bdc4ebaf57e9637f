# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner Tiles core: corner tilings, tile sets, point sets. Pure Python + numpy/scipy/scikit-image.

This package never imports ``bpy``; the CLI is ``python -m core``.
"""

from .errors import CornerTilesError, FormatError, OutputError

__all__ = ["CornerTilesError", "FormatError", "OutputError"]
