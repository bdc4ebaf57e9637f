# SPDX-License-Identifier: GPL-3.0-or-later
"""Corner Tiles: non-repeating textures and blue-noise scatters from corner tilings.

Blender extension entry point. Importing this package does not import bpy; ``register`` does.
The Blender-facing code lives in ``addon/`` (UI, operators, scripting API) and ``shader_nodes/``
(node-tree builders); ``core/`` is pure Python and also works without Blender (``python -m core``).
"""


def _check_bundled_libraries():
    """Refuse to start, with a message, in a Blender the bundled wheels cannot serve.

    The zip bundles scipy and scikit-image built for Python 3.11 (Blender 4.2 to 5.0) against numpy
    >= 1.24; a Blender with another Python, or an older numpy, cannot import them.
    """
    import sys

    try:
        import scipy.spatial  # noqa: F401
        import skimage  # noqa: F401
    except Exception as exc:  # ImportError, or numpy's own errors for an incompatible build
        import numpy

        py = ".".join(map(str, sys.version_info[:3]))
        raise RuntimeError(
            f"Corner Tiles cannot start: its bundled scipy / scikit-image do not import in this Blender "
            f"(Python {py}, numpy {numpy.__version__}): {type(exc).__name__}: {exc}. This zip supports "
            "Blender 4.2 to 5.0 (Python 3.11, numpy 1.24 or newer); install the zip made for your "
            "Blender version.") from None


def register():
    _check_bundled_libraries()
    from .addon import register as _register

    _register()


def unregister():
    from .addon import unregister as _unregister

    _unregister()
