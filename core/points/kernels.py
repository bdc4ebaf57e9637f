# SPDX-License-Identifier: GPL-3.0-or-later
"""Which implementation of an optimiser runs: its compiled (numba) kernels or the numpy code.

One rule for FPO (``core/points/_torus_kernel.py``, ``_fpo_kernel.py``) and CCVT
(``_ccvt_kernel.py``): ``kernel="numba"`` asks for the compiled code (an error naming the package
when numba is missing), ``"numpy"`` for the numpy code (the reference implementation; both give
bit-identical results), ``"auto"`` takes numba when it can be imported unless the job is small
(importing numba and loading the cached machine code, about 0.5-1 s of CPU, would cost more than it
saves); an environment variable per optimiser (``numpy`` | ``numba`` | ``auto``) overrides
``"auto"``, also for small jobs. numba is imported only here, and only when asked for.
"""

from __future__ import annotations

import importlib
import os

from ..errors import CornerTilesError

CHOICES = ("auto", "numba", "numpy")


def compiled(module: str, what: str, env: str, choice: str = "auto", small: bool = False):
    """The compiled module ``module`` (relative to this package) for ``choice``, or None for the
    numpy code. ``what`` names the optimiser in messages, ``env`` its environment variable,
    ``small``: the job is small enough that "auto" keeps numpy."""
    if choice not in CHOICES:
        raise CornerTilesError(f"unknown {what} kernel {choice!r}; use 'auto', 'numba' or 'numpy' "
                               f"(also in {env}).")
    if choice == "auto":
        asked = os.environ.get(env, "").strip().lower()
        if asked not in ("",) + CHOICES:
            raise CornerTilesError(f"unknown {what} kernel {asked!r} in {env}; use 'auto', 'numba' or "
                                   "'numpy'.")
        if asked in ("numba", "numpy"):
            choice = asked
        elif small:
            return None
    if choice == "numpy":
        return None
    try:
        return importlib.import_module(module, __package__)
    except ImportError:
        if choice == "numba":
            raise CornerTilesError(f"the numba {what} kernel needs numba: pip install 'numba>=0.61' "
                                   "(or kernel='numpy').") from None
        return None
