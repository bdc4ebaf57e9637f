# SPDX-License-Identifier: GPL-3.0-or-later
"""Blue-noise point sets: quality measures, FPO and CCVT optimisers, progressive ranks (thesis ch. 4-5).

Pure numpy/scipy. Public API (import from the modules, e.g. ``from core.points.fpo import fpo``;
the package does not re-export ``fpo``/``ccvt`` so the names keep meaning the modules):

- :mod:`core.points.measures`: :func:`measure` (δX, δ̄X, ψ6 thesis/PSA, spectra, open sets);
- :mod:`core.points.fpo`: :func:`fpo` (farthest-point optimisation, batched, fixed points);
- :mod:`core.points.ccvt`: :func:`ccvt` (capacity-constrained Voronoi, discrete, fixed sites);
- :mod:`core.points.progressive`: :func:`progressive_rank` (every prefix well spaced);
- :mod:`core.points.cli`: ``python -m core points measure|optimize``.
"""

from .measures import average_mindist, d_max, global_mindist, measure, psi6_bond, psi6_psa
from .progressive import progressive_rank

__all__ = ["measure", "global_mindist", "average_mindist", "psi6_bond", "psi6_psa", "d_max",
           "progressive_rank"]
