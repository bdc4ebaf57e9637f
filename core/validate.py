# SPDX-License-Identifier: GPL-3.0-or-later
"""Validators for the values that enter the project: one per kind of value, shared by the CLI, the
core API and the add-on.

Each takes the value and the ``name`` to show (an option such as ``--spacing`` for the CLI, a
parameter or field name for the API and UI), returns the value in its working type, and raises
:class:`core.errors.CornerTilesError` with one sentence naming the value and the problem. None of
them changes a value it accepts (floats stay the same float), so accepted inputs give the same
output as before; they refuse what used to crash, hang or overflow:

=====================  ==========================================================================
:func:`number`         finite float (str, int, float, numpy); refuses NaN, inf, non-numbers and
                       integers too large for a float (300 digits give 1e299, which is finite)
:func:`whole`          integer within [lo, hi]; refuses 1.5, "x", bools
:func:`seed`           32-bit unsigned seed (core); :func:`node_seed`: the seeds node trees hold exactly
:func:`tiling_mode`    a corner-color mode, by any spelling ``core.tiling.formula.mode_name`` accepts
:func:`spacing`        point spacing: > 0 and within [SPACING_MIN, SPACING_MAX] (1e-200 and 1e200
                       used to divide by zero)
:func:`coordinate`     a world coordinate: finite, ``|v| <= COORD_MAX``
:func:`region`         a world rectangle X0 Y0 X1 Y1: coordinates as above, X1 > X0, Y1 > Y0
:func:`instances`      an expected point count against a limit; the message says how many
:func:`bands`          a band height for a region: > 0 and at most MAX_BANDS bands (1e-9 hung)
:func:`scale`          a positive finite scale factor (texture scale, instance scale)
=====================  ==========================================================================
"""

from __future__ import annotations

import math
import numbers

from .errors import CornerTilesError
from .tiling.formula import MODES, SEED_MAX_CORE, SEED_MAX_NODES, mode_name

#: Point spacings outside this range cannot be computed (spacing**2 under- or overflows).
SPACING_MIN = 1e-100
SPACING_MAX = 1e100
#: World coordinates beyond this are refused (areas and counts would overflow).
COORD_MAX = 1e100
#: No run writes more instances than this, with --force or not (10^12 npy rows are 40 TB).
MAX_INSTANCES = 10 ** 12
#: At most this many bands per scatter run.
MAX_BANDS = 1_000_000
#: At most this many parts for --tile-of.
MAX_PARTS = 1_000_000


def _show(value) -> str:
    text = str(value)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def number(value, name: str) -> float:
    """A finite float."""
    if isinstance(value, bool):
        raise CornerTilesError(f"{name} must be a number, not {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise CornerTilesError(f"{name} is too large: {_show(value)}") from None
    except (TypeError, ValueError):
        raise CornerTilesError(f"{name} must be a number, not {_show(repr(value))}") from None
    if not math.isfinite(v):
        raise CornerTilesError(f"{name} must be finite, not {_show(value)}")
    return v


def whole(value, name: str, lo: int | None = None, hi: int | None = None) -> int:
    """An integer in [lo, hi] (either bound may be None)."""
    if isinstance(value, bool):
        raise CornerTilesError(f"{name} must be a whole number, not {value!r}")
    if isinstance(value, numbers.Integral):
        v = int(value)
    else:
        try:
            v = int(str(value).strip()) if isinstance(value, str) else int(value)
        except (TypeError, ValueError, OverflowError):
            raise CornerTilesError(f"{name} must be a whole number, not {_show(value)}") from None
        if not isinstance(value, str) and v != value:
            raise CornerTilesError(f"{name} must be a whole number, not {_show(value)}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        if lo is not None and hi is not None:
            rng = f"from {lo:,} to {hi:,}"
        elif lo is not None:
            rng = f"at least {lo:,}"
        else:
            rng = f"at most {hi:,}"
        raise CornerTilesError(f"{name} must be {rng}, not {_show(v)}")
    return v


def seed(value, name: str = "--seed") -> int:
    """A 32-bit unsigned seed (``core.tiling.formula.SEED_MAX_CORE``)."""
    return whole(value, name, 0, SEED_MAX_CORE)


def node_seed(value, name: str = "seed") -> int:
    """A seed that node trees evaluate exactly (``core.tiling.formula.SEED_MAX_NODES``: float32 sockets)."""
    return whole(value, name, 0, SEED_MAX_NODES)


def tiling_mode(value, name: str = "mode") -> str:
    """The one name of a corner-color mode (``core.tiling.formula.MODES``)."""
    m = mode_name(value)
    if m is None:
        raise CornerTilesError(f"{name} must be one of {', '.join(MODES)}, not {_show(repr(value))}")
    return m


def spacing(value, name: str = "spacing") -> float:
    """A point spacing (d_max, world units)."""
    v = number(value, name)
    if not v > 0:
        raise CornerTilesError(f"{name} must be positive, not {_show(value)}")
    if not SPACING_MIN <= v <= SPACING_MAX:
        raise CornerTilesError(f"{name} {v:g} is outside the supported range {SPACING_MIN:g} .. {SPACING_MAX:g}")
    return v


def coordinate(value, name: str) -> float:
    """A world coordinate."""
    v = number(value, name)
    if abs(v) > COORD_MAX:
        raise CornerTilesError(f"{name} {v:g} is too large (world coordinates must stay within +-{COORD_MAX:g})")
    return v


def region(x0, y0, x1, y1, name: str = "--region") -> tuple[float, float, float, float]:
    """A non-empty world rectangle ``[x0, x1) x [y0, y1)``."""
    vals = tuple(coordinate(v, f"{name} {k}") for v, k in zip((x0, y0, x1, y1), ("X0", "Y0", "X1", "Y1")))
    a, b, c, d = vals
    if not (c > a and d > b):
        raise CornerTilesError(f"{name} {a:g} {b:g} {c:g} {d:g} is empty: need X1 > X0 and Y1 > Y0")
    return vals


def count_text(n: float) -> str:
    """A (possibly astronomical) count in words: "1,234,567", "3.4e+20", "more than 1e308"."""
    if not math.isfinite(n):
        return "more than 1e308"
    return f"{n:,.0f}" if n < 1e15 else f"{n:.3g}"


def instances(estimate: float, limit: int = MAX_INSTANCES, name: str = "the region",
              what: str = "instances", hint: str = "use a larger spacing or a smaller region") -> float:
    """``estimate`` (an expected count) when it is at most ``limit``."""
    est = float(estimate)
    if not est <= limit:  # also NaN / inf
        raise CornerTilesError(f"{name} would hold about {count_text(est)} {what}, more than "
                               f"{'any run can write' if limit == MAX_INSTANCES else 'the limit'} "
                               f"({limit:,}); {hint}")
    return est


def bands(band, y0: float, y1: float, name: str = "--band") -> float:
    """A band height for the rows ``[y0, y1)``: positive and at most :data:`MAX_BANDS` bands."""
    h = number(band, name)
    if not h > 0:
        raise CornerTilesError(f"{name} must be a positive number, not {_show(band)}")
    with_errors = (y1 / h, y0 / h)
    n = (math.ceil(with_errors[0]) - math.floor(with_errors[1])
         if all(math.isfinite(v) for v in with_errors) else math.inf)
    if n > MAX_BANDS:
        raise CornerTilesError(f"{name} {h:g} cuts the region's height {y1 - y0:g} into {count_text(n)} bands, "
                               f"more than {MAX_BANDS:,}; use a larger band height")
    return h


def scale(value, name: str = "scale") -> float:
    """A positive finite scale factor."""
    v = number(value, name)
    if not v > 0:
        raise CornerTilesError(f"{name} must be positive, not {_show(value)}")
    return v


__all__ = ["number", "whole", "seed", "spacing", "coordinate", "region", "instances", "bands", "scale",
           "count_text", "SPACING_MIN", "SPACING_MAX", "COORD_MAX", "MAX_INSTANCES", "MAX_BANDS", "MAX_PARTS"]
