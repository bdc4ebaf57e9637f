# SPDX-License-Identifier: GPL-3.0-or-later
"""Splitting a region into parts whose outputs concatenate to the whole (``--tile-of K N``)."""

from __future__ import annotations

import math
from typing import Sequence

from ..errors import CornerTilesError

def shard(region: Sequence[float], k: int, n: int, band: float) -> tuple[float, float, float, float] | None:
    """Part ``k`` (0-based) of ``n`` of ``region``: a run of whole bands, so that the parts
    concatenated in order are exactly the whole region's rows. None when the part is empty
    (more parts than bands)."""
    x0, y0, x1, y1 = (float(v) for v in region)
    if not (isinstance(n, int) and n >= 1):
        raise CornerTilesError(f"--tile-of: the number of parts must be a whole number >= 1, not {n!r}")
    if not (isinstance(k, int) and 0 <= k < n):
        raise CornerTilesError(f"--tile-of: the part must be 0..{n - 1} (0-based), not {k!r}")
    b0, b1 = math.floor(y0 / band), math.ceil(y1 / band)
    nb = b1 - b0
    a, b = b0 + (k * nb) // n, b0 + ((k + 1) * nb) // n
    ya, yb = max(y0, a * band), min(y1, b * band)
    if yb <= ya:
        return None
    return x0, ya, x1, yb
