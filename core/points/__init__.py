"""Blue-noise point sets: quality measures, FPO and CCVT optimisers, progressive ranks (thesis ch. 4-5).

Pure numpy/scipy. Public API:

- :func:`measure` and the individual measures in :mod:`core.points.measures`;
- :func:`fpo` (farthest-point optimisation), :func:`ccvt` (capacity-constrained Voronoi);
- :func:`progressive_rank` (rank so that every prefix is well spaced).
"""

from .measures import measure, global_mindist, average_mindist, psi6_bond, psi6_psa, d_max

__all__ = ["measure", "global_mindist", "average_mindist", "psi6_bond", "psi6_psa", "d_max"]

try:  # optimisers are imported lazily-tolerant so a broken optimiser never hides the measures
    from .fpo import fpo  # noqa: F401
    __all__.append("fpo")
except ImportError:  # pragma: no cover
    pass
try:
    from .ccvt import ccvt  # noqa: F401
    __all__.append("ccvt")
except ImportError:  # pragma: no cover
    pass
try:
    from .progressive import progressive_rank  # noqa: F401
    __all__.append("progressive_rank")
except ImportError:  # pragma: no cover
    pass
