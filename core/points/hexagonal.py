# SPDX-License-Identifier: GPL-3.0-or-later
"""The hexagonal packing relation between point spacing and density, in one place.

n points spread as a hexagonal (triangular) lattice over an area A are ``d_max = sqrt(2 A / (sqrt(3) n))``
apart, the largest minimum distance n points can have. The project measures spacing in units of
d_max (δX = d_min / d_max) and a scatter's ``spacing`` *is* d_max of its density, so:

* density ``2 / (sqrt(3) spacing^2)`` points per unit area (:func:`expected_points` for an area);
* a point tile of n points (on average) has side ``spacing * sqrt(sqrt(3) n / 2)``
  (:func:`tile_side_factor` is the factor).
"""

from __future__ import annotations

import math

SQRT3 = math.sqrt(3.0)


def hex_spacing(n: float, area: float = 1.0) -> float:
    """d_max of n points over ``area``: ``sqrt(2 area / (sqrt(3) n))``."""
    return math.sqrt(2.0 * area / (SQRT3 * n))


def expected_points(area: float, spacing: float) -> float:
    """Points of a full-density scatter with ``spacing`` over ``area``: ``area * 2 / (sqrt(3) spacing^2)``."""
    return area * 2.0 / (SQRT3 * spacing * spacing)


def tile_side_factor(mean_points: float) -> float:
    """Tile side per unit of spacing for tiles of ``mean_points`` points: ``sqrt(sqrt(3) n / 2)``."""
    return math.sqrt(SQRT3 * mean_points / 2.0)
