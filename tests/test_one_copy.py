# SPDX-License-Identifier: GPL-3.0-or-later
"""The tests (and scripts) import the core as ``core`` and, through the add-on, as ``corner_tiles.core``:
both names are the same modules (``examples.script_common.alias_repo_package``), so one error class and
one set of types serve both."""

from __future__ import annotations

import numpy as np
import pytest


def test_core_and_corner_tiles_core_are_the_same_modules():
    import core.errors
    import core.tiling.lattice
    import corner_tiles.core.errors
    import corner_tiles.core.tiling.lattice

    assert core.tiling.lattice is corner_tiles.core.tiling.lattice
    assert core.errors.CornerTilesError is corner_tiles.core.errors.CornerTilesError


def test_shader_builder_takes_a_probability_map_made_through_core():
    from core.tiling.lattice import ProbabilityMap

    from corner_tiles.core.errors import CornerTilesError
    from corner_tiles.shader_nodes.lattice_nodes import check_probability_map

    pm = ProbabilityMap(np.stack([np.ones((2, 2)), np.zeros((2, 2))]), (0, 0, 8, 8))
    weights, extent = check_probability_map(pm.on_lattice(), 2)
    assert weights.shape == (2, 2, 2) and extent == (0, 0, 8, 8)
    with pytest.raises(CornerTilesError, match="3 colors"):  # the error the core raises, caught by its one class
        check_probability_map(ProbabilityMap(np.ones((3, 2, 2)), (0, 0, 8, 8)).on_lattice(), 2)
