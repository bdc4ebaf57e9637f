# SPDX-License-Identifier: GPL-3.0-or-later
"""The one node-building helper, :class:`NodeBuilder`, and the first idea of the tiling: the lattice
cell of a UV point.

:class:`NodeBuilder` creates the nodes of every tree Corner Tiles writes: the shader tiling group
(``tiling_group``, ``atlas_nodes``, ``lattice_nodes``), the Math nodes that :class:`~.ops.NodeOps`
emits, and the geometry-nodes scatter (``addon.scatter_nodes``). Blender updates the whole tree on
every RNA write, so a build costs about (nodes x writes); the builder therefore writes only what
matters: a property or an input value only where it differs from what the node already holds, no
value into an input the node does not use (``enabled`` is False: the second value of a Floor
node...), and the locations of all nodes in one batch (:meth:`NodeBuilder.finish`).

A UV point (u, v) at scale s lies in cell (i, j) = (floor(s*u), floor(s*v)) (docs/architecture.md) with
tile-local coordinates (fx, fy) = (s*u - i, s*v - j) in [0, 1)^2, fy growing north.
"""

from __future__ import annotations

# Vector input default that no UV map produces: marks "not connected" (use the active UV map).
UNLINKED_Z = -7919.0


def by_id(sockets, identifier: str):
    """A socket by identifier (ShaderNodeMix, Random Value... repeat names per data type)."""
    for s in sockets:
        if s.identifier == identifier:
            return s
    raise KeyError(identifier)


def is_socket(value) -> bool:
    """Whether ``value`` is a node socket (to link) rather than a value (to write)."""
    return hasattr(value, "is_linked") or hasattr(value, "links")


def _same_value(current, value) -> bool:
    if isinstance(value, (tuple, list)):
        return tuple(current) == tuple(value)
    return current == value


def write_locations(nodes, locations: dict) -> None:
    """Set the locations of ``nodes`` named in ``locations`` ({name: (x, y)}) in one batch: every
    single RNA write would update the whole tree."""
    import numpy as np

    loc = np.zeros(2 * len(nodes), np.float32)
    nodes.foreach_get("location", loc)
    loc = loc.reshape(-1, 2)
    for k, n in enumerate(nodes):
        xy = locations.get(n.name)
        if xy is not None:
            loc[k] = xy
    nodes.foreach_set("location", loc.ravel())


class NodeBuilder:
    """Creates nodes in ``tree`` (any node tree), writing only what matters (see the module doc).

    A node goes where ``location`` says, or, without one, into the current layout column: one
    column every ``column_width``, one row every ``row_height`` down (:meth:`column` starts a new
    column). Values given for inputs are linked when they are sockets and written when they are
    values. Call :meth:`finish` when the nodes are made: it writes their locations, then their
    frames (a frame takes a node where it is; Blender 4.2 stores the location relative to it).
    """

    def __init__(self, tree, column_width: float = 220.0, row_height: float = 160.0):
        self.tree = tree
        self.column_width = column_width
        self.row_height = row_height
        self.col = 0
        self.row = 0
        self._locations: dict[str, tuple] = {}
        self._parents: list[tuple] = []

    # ------------------------------------------------------------------ nodes, values, links

    def node(self, idname: str, *inputs, col: int | None = None, location=None, label: str = "",
             parent=None, hide: bool = False, **props):
        """A new node: RNA properties ``props`` set, ``inputs`` (by position; None skips) linked or
        written. Placed at ``location``, else in column ``col`` (a new column) or the current one."""
        n = self.tree.nodes.new(idname)
        for key, value in props.items():
            if getattr(n, key) != value:
                setattr(n, key, value)
        if location is None:
            if col is not None:
                self.column(col)
            location = (self.col * self.column_width, -self.row * self.row_height)
            self.row += 1
        self._locations[n.name] = location
        if label:
            n.label = label
        if parent is not None:
            self._parents.append((n, parent))
        if hide:
            n.hide = True
        for k, value in enumerate(inputs):
            self.set(n.inputs[k], value)
        return n

    def place(self, node, location) -> None:
        """Move ``node`` (made by this builder) to ``location`` (written by :meth:`finish`)."""
        self._locations[node.name] = location

    def column(self, index: int | None = None) -> None:
        """Start a new layout column: the next one, or column ``index``."""
        self.col = self.col + 1 if index is None else index
        self.row = 0

    def set(self, socket, value) -> None:
        """Link ``value`` into ``socket`` if it is a socket, else write it as the socket's value
        (only into a used input that does not hold it already). None does nothing."""
        if value is None:
            return
        if is_socket(value):
            self.tree.links.new(value, socket)
        elif socket.enabled and not _same_value(socket.default_value, value):
            socket.default_value = value

    def link(self, from_socket, to_socket):
        self.tree.links.new(from_socket, to_socket)
        return to_socket

    def finish(self) -> None:
        """Write the locations of the nodes made so far (one batch), then attach them to their frames."""
        if self._locations:
            write_locations(self.tree.nodes, self._locations)
            self._locations.clear()
        for n, parent in self._parents:
            n.parent = parent
        self._parents.clear()

    # ------------------------------------------------------------------ common nodes (output sockets)

    def math(self, op: str, a, b=0.0, c=0.0, location=None, label: str = "", parent=None):
        """A Math node (hidden) of ``a, b, c`` (sockets or numbers); its output socket."""
        n = self.node("ShaderNodeMath", a, b, c, location=location, label=label, parent=parent, hide=True,
                      operation=op)
        return n.outputs[0]

    def vmath(self, op: str, a, b=None, out: int = 0, location=None, label: str = "", parent=None):
        """A Vector Math node (hidden) of ``a`` and ``b`` (the Scale input for SCALE); output ``out``."""
        n = self.node("ShaderNodeVectorMath", location=location, label=label, parent=parent, hide=True,
                      operation=op)
        self.set(n.inputs[0], a)
        if b is not None:
            self.set(n.inputs[1 if op != "SCALE" else 3], b)
        return n.outputs[out]

    def boolean(self, op: str, a, b=None):
        n = self.node("FunctionNodeBooleanMath", operation=op)
        self.set(n.inputs[0], a)
        if b is not None:
            self.set(n.inputs[1], b)
        return n.outputs[0]

    def compare(self, op: str, a, b, data_type: str = "FLOAT"):
        n = self.node("FunctionNodeCompare", data_type=data_type, operation=op)
        ia, ib = {"FLOAT": ("A", "B"), "INT": ("A_INT", "B_INT")}[data_type]
        self.set(by_id(n.inputs, ia), a)
        self.set(by_id(n.inputs, ib), b)
        return n.outputs[0]

    def named(self, name: str, data_type: str = "FLOAT"):
        """A Named Attribute node's output."""
        n = self.node("GeometryNodeInputNamedAttribute", data_type=data_type)
        n.inputs["Name"].default_value = name
        return n.outputs["Attribute"]

    def xyz(self, vector):
        """The x, y, z sockets of a Separate XYZ of ``vector``."""
        n = self.node("ShaderNodeSeparateXYZ", vector)
        return n.outputs[0], n.outputs[1], n.outputs[2]

    def combine(self, x=0.0, y=0.0, z=0.0):
        return self.node("ShaderNodeCombineXYZ", x, y, z).outputs[0]

    def store(self, geometry, name: str, value, data_type: str = "FLOAT", domain: str = "POINT"):
        n = self.node("GeometryNodeStoreNamedAttribute", data_type=data_type, domain=domain)
        self.set(n.inputs["Geometry"], geometry)
        n.inputs["Name"].default_value = name
        self.set(n.inputs["Value"], value)
        return n.outputs[0]

    def sample_index(self, geometry, value, index, data_type: str = "FLOAT"):
        n = self.node("GeometryNodeSampleIndex", data_type=data_type, domain="POINT")
        self.set(n.inputs["Geometry"], geometry)
        self.set(n.inputs["Value"], value)
        self.set(n.inputs["Index"], index)
        return n.outputs[0]

    def switch(self, input_type: str, condition, false, true):
        n = self.node("GeometryNodeSwitch", input_type=input_type)
        self.set(n.inputs["Switch"], condition)
        self.set(n.inputs["False"], false)
        self.set(n.inputs["True"], true)
        return n.outputs[0]


# ----------------------------------------------------------------------------- the lattice cell

def uv_or_default(b: NodeBuilder, vector_socket, location=(0.0, 0.0), parent=None):
    """The group's Vector input, or the active UV map when the input is left unconnected.

    Shader groups cannot detect an unconnected input, so the interface default carries the marker
    z = :data:`UNLINKED_Z` (the value is hidden in the UI); where z equals it, the Texture
    Coordinate node's UV is used instead.
    """
    x, y = location
    sep = b.node("ShaderNodeSeparateXYZ", vector_socket, location=(x, y - 120), parent=parent, hide=True)
    is_default = b.math("COMPARE", sep.outputs[2], UNLINKED_Z, 0.5, (x + 160, y - 120), "unconnected?", parent)
    tex = b.node("ShaderNodeTexCoord", location=(x, y - 180), parent=parent)
    mix = b.node("ShaderNodeMix", location=(x + 330, y - 60), label="UV", parent=parent, data_type="VECTOR")
    b.link(is_default, by_id(mix.inputs, "Factor_Float"))
    b.link(vector_socket, by_id(mix.inputs, "A_Vector"))
    b.link(tex.outputs["UV"], by_id(mix.inputs, "B_Vector"))
    return by_id(mix.outputs, "Result_Vector")


def build_lattice_cell(b: NodeBuilder, vector_socket, scale, location=(0.0, 0.0), parent=None):
    """(i, j, fx, fy, (fx, fy, 0)) sockets: the cell of ``Scale * UV`` and the position inside it."""
    x, y = location
    scaled = b.vmath("SCALE", vector_socket, scale, location=(x, y), label="Scale x UV", parent=parent)
    cell = b.vmath("FLOOR", scaled, location=(x + 170, y), label="cell", parent=parent)
    in_cell = b.vmath("FRACTION", scaled, location=(x + 170, y - 50), label="in cell", parent=parent)
    ij = b.node("ShaderNodeSeparateXYZ", cell, location=(x + 340, y), label="i, j", parent=parent, hide=True)
    f = b.node("ShaderNodeSeparateXYZ", in_cell, location=(x + 340, y - 50), label="fx, fy", parent=parent,
               hide=True)
    return ij.outputs[0], ij.outputs[1], f.outputs[0], f.outputs[1], in_cell
