# SPDX-License-Identifier: GPL-3.0-or-later
"""Lazy public names for a package ``__init__`` (PEP 562), so that importing one light module of a
package (the CLI's argument parser, say) does not load the heavy ones.

    __getattr__, __dir__ = lazy_exports(__name__, globals(), {"measure": "measures", ...})

A public name is imported from its module on first use and kept in the package's namespace;
submodules also resolve as attributes (``core.texture.preview``).
"""

from __future__ import annotations

import importlib
import importlib.util


def lazy_exports(package: str, namespace: dict, exports: dict):
    """``(__getattr__, __dir__)`` for ``package`` whose public ``name -> module`` table is ``exports``."""

    def __getattr__(name: str):
        if name in exports:
            value = getattr(importlib.import_module(f".{exports[name]}", package), name)
            namespace[name] = value
            return value
        if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f".{name}", package)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
