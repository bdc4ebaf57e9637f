"""Corner Tiles: non-repeating textures and blue-noise scatters from corner tilings.

Blender extension entry point. Importing this package does not import bpy; ``register`` does.
The Blender-facing code lives in ``addon/`` (UI, operators, scripting API) and ``shader_nodes/``
(node-tree builders); ``core/`` is pure Python and also works without Blender (``python -m core``).
"""


def register():
    from .addon import register as _register

    _register()


def unregister():
    from .addon import unregister as _unregister

    _unregister()
