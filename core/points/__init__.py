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

from .._lazy import lazy_exports

#: public name -> the module that defines it; imported on first use (PEP 562), so that importing a
#: light module of this package (the CLI's argument parser, say) does not load scipy
_LAZY = {"measure": "measures", "global_mindist": "measures", "average_mindist": "measures",
         "psi6_bond": "measures", "psi6_psa": "measures", "d_max": "measures",
         "progressive_rank": "progressive"}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _LAZY)
