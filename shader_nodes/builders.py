# SPDX-License-Identifier: GPL-3.0-or-later
"""Small node-building helpers and the first idea of the tiling: the lattice cell of a UV point.

A UV point (u, v) at scale s lies in cell (i, j) = (floor(s*u), floor(s*v)) (docs/architecture.md) with
tile-local coordinates (fx, fy) = (s*u - i, s*v - j) in [0, 1)^2, fy growing north.
"""

from __future__ import annotations

# Vector input default that no UV map produces: marks "not connected" (use the active UV map).
UNLINKED_Z = -7919.0


def node(tree, idname: str, location=(0.0, 0.0), label: str = "", parent=None, hide=False, **props):
    """Create a node, set RNA properties by keyword, place it."""
    n = tree.nodes.new(idname)
    for key, value in props.items():
        setattr(n, key, value)
    n.location = location
    if label:
        n.label = label
    if parent is not None:
        n.parent = parent
    n.hide = hide
    return n


def by_id(sockets, identifier: str):
    """A socket by identifier (ShaderNodeMix repeats names per data type)."""
    for s in sockets:
        if s.identifier == identifier:
            return s
    raise KeyError(identifier)


def link(tree, out_socket, in_socket):
    tree.links.new(out_socket, in_socket)
    return in_socket


def math(tree, op: str, a, b=0.0, c=0.0, location=(0.0, 0.0), label: str = "", parent=None):
    """A ShaderNodeMath; ``a, b, c`` are sockets or numbers. Returns the output socket."""
    n = node(tree, "ShaderNodeMath", location, label or op.lower(), parent, hide=True, operation=op)
    for k, v in enumerate((a, b, c)):
        if hasattr(v, "is_linked"):  # a socket
            tree.links.new(v, n.inputs[k])
        else:
            n.inputs[k].default_value = float(v)
    return n.outputs[0]


def uv_or_default(tree, vector_socket, location=(0.0, 0.0), parent=None):
    """The group's Vector input, or the active UV map when the input is left unconnected.

    Shader groups cannot detect an unconnected input, so the interface default carries the marker
    z = :data:`UNLINKED_Z` (the value is hidden in the UI); where z equals it, the Texture
    Coordinate node's UV is used instead.
    """
    x, y = location
    sep = node(tree, "ShaderNodeSeparateXYZ", (x, y - 120), parent=parent, hide=True)
    link(tree, vector_socket, sep.inputs[0])
    is_default = math(tree, "COMPARE", sep.outputs[2], UNLINKED_Z, 0.5, (x + 160, y - 120), "unconnected?", parent)
    tex = node(tree, "ShaderNodeTexCoord", (x, y - 180), parent=parent)
    mix = node(tree, "ShaderNodeMix", (x + 330, y - 60), "UV", parent, data_type="VECTOR")
    link(tree, is_default, by_id(mix.inputs, "Factor_Float"))
    link(tree, vector_socket, by_id(mix.inputs, "A_Vector"))
    link(tree, tex.outputs["UV"], by_id(mix.inputs, "B_Vector"))
    return by_id(mix.outputs, "Result_Vector")


def build_lattice_cell(tree, vector_socket, scale_socket, location=(0.0, 0.0), parent=None):
    """(i, j, fx, fy) sockets: the cell of ``Scale * UV`` and the position inside it."""
    x, y = location
    p = node(tree, "ShaderNodeVectorMath", (x, y), "Scale x UV", parent, hide=True, operation="SCALE")
    link(tree, vector_socket, p.inputs[0])
    if hasattr(scale_socket, "is_linked"):
        link(tree, scale_socket, p.inputs["Scale"])
    else:
        p.inputs["Scale"].default_value = float(scale_socket)
    fl = node(tree, "ShaderNodeVectorMath", (x + 170, y), "cell", parent, hide=True, operation="FLOOR")
    link(tree, p.outputs[0], fl.inputs[0])
    fr = node(tree, "ShaderNodeVectorMath", (x + 170, y - 50), "in cell", parent, hide=True, operation="FRACTION")
    link(tree, p.outputs[0], fr.inputs[0])
    ij = node(tree, "ShaderNodeSeparateXYZ", (x + 340, y), "i, j", parent, hide=True)
    link(tree, fl.outputs[0], ij.inputs[0])
    f = node(tree, "ShaderNodeSeparateXYZ", (x + 340, y - 50), "fx, fy", parent, hide=True)
    link(tree, fr.outputs[0], f.inputs[0])
    return ij.outputs[0], ij.outputs[1], f.outputs[0], f.outputs[1], fr.outputs[0]
