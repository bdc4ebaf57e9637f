# SPDX-License-Identifier: GPL-3.0-or-later
"""An ops backend for :mod:`core.tiling.formula` that *builds* Blender Math nodes instead of computing.

``core.tiling.formula`` writes every color function, the tile index and the packing lookup once, over the
primitives ``const, add, sub, mul, mod, floordiv, greater``. :class:`NodeOps` has the same methods; a
value is either a Python number (a constant, folded at build time) or a :class:`NodeValue` (an output
socket of a node in the tree). Calling ``formula.stochastic_color(NodeOps(tree), i, j, C, seed)``
with socket values for ``i, j, seed`` therefore emits exactly the node math of the numpy reference.
It works in any tree that has ``ShaderNodeMath`` (shader trees and geometry-node trees).

Exactness. Each value carries an integer interval ``[lo, hi]`` that is propagated through every
operation, so the backend *checks* the float32 contract of ``core.tiling.formula`` while it builds: every
intermediate magnitude must stay below 2**24 (interval arithmetic is conservative: where it cannot
show that, :attr:`NodeOps.notes` says so and the safest node variant is used). The implementations
of the Blender operations it relies on (checked in Blender's source, Cycles SVM
``svm_math_util.h``, GPU ``gpu_shader_math_base_lib.glsl``, geometry nodes ``BLI_math_base``):

* ``FLOORED_MODULO(a, b) = a - floor(a / b) * b`` (all three; 0 when b == 0).
* ``WRAP(a, max, min) = a - (max-min) * floor((a - min) / (max-min))`` (all three; the GLSL version
  special-cases ``a == max``, which never happens below because ``max`` is a half-integer).
* ``ADD/SUBTRACT/MULTIPLY`` are plain float ops, exact on integers below 2**24.
* ``DIVIDE`` is ``b != 0 ? a / b : 0``; ``FLOOR`` is ``floorf``; ``GREATER_THAN`` is ``a > b``.

How each primitive is emitted (m a positive integer constant):

* ``mod(a, m)``: ``WRAP(a, m - 0.5, -0.5) = a - m*floor((a + 0.5)/m)``. For an integer ``a`` the
  quotient ``(a + 0.5)/m`` is at least ``0.5/m`` away from an integer, so even a GPU division with a
  few ulp of error (fast math, GLSL's 2.5 ulp) floors correctly while ``|a| < 2**21``; with a
  correctly rounded division (Cycles CPU) it is exact while ``a + 0.5`` is representable
  (``|a| < 2**23``). Above that the backend falls back to ``FLOORED_MODULO`` (exact with correctly
  rounded division up to 2**24; recorded in :attr:`NodeOps.notes`).
* ``floordiv(a, m)``: powers of two ``FLOOR(a * 2**-k)`` (exact everywhere); otherwise
  ``FLOOR(MULTIPLY_ADD(a, 1/m, 0.5/m))`` while ``|a| < 2**21`` (the rounding of ``1/m`` and of the
  product stays far below the ``0.5/m`` margin), else ``FLOOR(DIVIDE(a, m))``.
* ``greater(a, b)``: ``GREATER_THAN``.

Constant folding: constant op constant gives a Python number; ``x*1``, ``x+0``, ``x-0`` give ``x``;
``x*0`` gives 0; a constant added to ``x + c`` folds into one addition, ``(x + c1) + c2 = x + (c1+c2)``
(exact: every value is an integer below 2**24), so ``(i + 1) - 1`` is ``i`` itself. Identical
operations on identical operands are built once (common subexpressions, e.g. the corners of
neighbouring cells share ``i mod P`` and the lattice hashes of shared points). Nodes are laid out in
columns by depth.

Shared node groups (:meth:`NodeOps.group`). Blender's ``nodes.new`` / ``links.new`` and every
property write update the whole tree, so building a tree of n nodes costs ~n**2 (measured: 0.3 ms
per node at 200 nodes, 4 ms at 1000). A sub-formula used many times (the deterministic field of a
lattice point, the color from a field stencil) is therefore built once into a small node group of
its own, by this same backend from the same core.tiling.formula functions, and placed as Group nodes:
the same exact integer operations, so the same float32 values (Cycles, EEVEE and geometry nodes
inline groups). The groups are stored in the .blend with the trees that use them and reused by
every later build (looked up by a signature of their inputs and the :func:`code_digest` of their
builders).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import CornerTilesError
from .builders import NodeBuilder
from .schema import SUBGROUP_INFO, SUBGROUP_KEY  # custom properties of the shared sub-formula groups

EXACT_LIMIT = 2 ** 24  # float32 holds every integer below this
HALF_EXACT = 2 ** 23  # a + 0.5 is exact below this
GPU_SAFE = 2 ** 21  # divisions with a few ulp of error still floor correctly below this
GROUP_NODE = {"ShaderNodeTree": "ShaderNodeGroup", "GeometryNodeTree": "GeometryNodeGroup"}
TREE_KIND = {"ShaderNodeTree": "shader", "GeometryNodeTree": "geometry"}


@dataclass(frozen=True)
class NodeValue:
    """An integer-valued node output: the socket, its integer range and its layout column."""

    socket: object
    lo: int
    hi: int
    depth: int
    key: int  # unique id for common-subexpression elimination

    @property
    def bound(self) -> int:
        return max(abs(self.lo), abs(self.hi))


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _as_int(v):
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


class NodeOps:
    """Emit ``ShaderNodeMath`` nodes into ``tree`` (a ShaderNodeTree or GeometryNodeTree).

    ``location`` is where column 0 starts; every new node goes ``column_width`` further right per
    depth level. ``parent`` (a Frame node) groups the emitted nodes. ``label`` prefixes node labels.
    """

    def __init__(self, tree, location=(0.0, 0.0), column_width=170.0, row_height=36.0,
                 parent=None, label: str = ""):
        self.tree = tree
        self.x0, self.y0 = location
        self.column_width = column_width
        self.row_height = row_height
        self.parent = parent
        self.label = label
        self.nodes: list = []
        self.notes: list[str] = []
        self.max_magnitude = 0
        self._rows: dict[int, int] = {}
        self._builder = NodeBuilder(tree)
        self._cse: dict[tuple, NodeValue] = {}
        self._offsets: dict[int, tuple] = {}  # key of x + c -> (x, c), for folding constants
        self.groups: list = []  # Group nodes placed by group()
        self._next_key = 0

    # ------------------------------------------------------------------ values

    def input(self, socket, lo: int, hi: int, depth: int = 0) -> NodeValue:
        """Wrap an existing integer-valued socket with its value range ``[lo, hi]``."""
        if max(abs(lo), abs(hi)) >= EXACT_LIMIT:
            raise CornerTilesError(
                f"an input range [{lo}, {hi}] exceeds 2**24, which float32 node math cannot hold exactly")
        return self._wrap(socket, int(lo), int(hi), depth)

    def _wrap(self, socket, lo, hi, depth) -> NodeValue:
        self._next_key += 1
        return NodeValue(socket, lo, hi, depth, self._next_key)

    def socket(self, v):
        """An output socket carrying ``v`` (builds a constant node for Python numbers)."""
        if isinstance(v, NodeValue):
            return v.socket
        node = self._node("ADD", [float(v), 0.0], 0, f"{v:g}")
        return node.outputs[0]

    def value_range(self, v) -> tuple[int, int]:
        return (v, v) if _is_num(v) else (v.lo, v.hi)

    # ------------------------------------------------------------------ node emission

    def _node(self, op: str, inputs: list, depth: int, text: str):
        # the builder writes only what differs from a new node (see shader_nodes.builders)
        values = [v.socket if isinstance(v, NodeValue) else float(v) for v in inputs]
        node = self._builder.node("ShaderNodeMath", *values, location=self._next_location(depth),
                                  label=f"{self.label}{text}" if self.label else text, parent=self.parent,
                                  hide=True, operation=op)
        self.nodes.append(node)
        return node

    def _next_location(self, depth: int) -> tuple:
        row = self._rows.get(depth, 0)
        self._rows[depth] = row + 1
        return (self.x0 + depth * self.column_width, self.y0 - row * self.row_height)

    def finish(self):
        """Write the emitted nodes' locations (and frame) in one batch; call once after building."""
        self._builder.finish()

    def _emit(self, op: str, inputs: list, lo: int, hi: int, text: str) -> NodeValue:
        bound = max(abs(lo), abs(hi))
        if bound >= EXACT_LIMIT:
            # Interval arithmetic ignores correlations (x - d with d depending on x), so this is a
            # worst case, not a proof of overflow; core.tiling.formula documents the true bounds and the
            # tests compare against numpy. Keep the conservative choices downstream.
            self._note(f"interval bound {bound} of '{text}' exceeds 2**24 (conservative estimate)")
            lo, hi = max(lo, -EXACT_LIMIT + 1), min(hi, EXACT_LIMIT - 1)
        key = (op,) + tuple(("n", v.key) if isinstance(v, NodeValue) else ("c", float(v)) for v in inputs)
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        for v in inputs:
            if isinstance(v, NodeValue):
                self.max_magnitude = max(self.max_magnitude, v.bound)
        self.max_magnitude = max(self.max_magnitude, bound)
        depth = 1 + max((v.depth for v in inputs if isinstance(v, NodeValue)), default=0)
        node = self._node(op, inputs, depth, text)
        out = self._wrap(node.outputs[0], int(lo), int(hi), depth)
        self._cse[key] = out
        return out

    # ------------------------------------------------------------------ primitives

    def const(self, v):
        return _as_int(v)

    def add(self, a, b):
        a, b = _as_int(a), _as_int(b)
        if _is_num(a) and _is_num(b):
            return a + b
        if _is_num(a):
            a, b = b, a
        if _is_num(b) and b == 0:
            return a
        if _is_num(b) and a.key in self._offsets:  # (x + c) + b = x + (c + b)
            x, c = self._offsets[a.key]
            return self.add(x, c + b)
        (alo, ahi), (blo, bhi) = self.value_range(a), self.value_range(b)
        out = self._emit("ADD", [a, b], alo + blo, ahi + bhi, "+")
        if _is_num(b) and isinstance(b, int):
            self._offsets[out.key] = (a, b)
        return out

    def sub(self, a, b):
        a, b = _as_int(a), _as_int(b)
        if _is_num(a) and _is_num(b):
            return a - b
        if _is_num(b) and b == 0:
            return a
        if _is_num(b) and a.key in self._offsets:  # (x + c) - b = x + (c - b)
            x, c = self._offsets[a.key]
            return self.add(x, c - b)
        (alo, ahi), (blo, bhi) = self.value_range(a), self.value_range(b)
        out = self._emit("SUBTRACT", [a, b], alo - bhi, ahi - blo, "-")
        if _is_num(b) and isinstance(b, int):
            self._offsets[out.key] = (a, -b)
        return out

    def mul(self, a, b):
        a, b = _as_int(a), _as_int(b)
        if _is_num(a) and _is_num(b):
            return a * b
        if _is_num(a):
            a, b = b, a
        if _is_num(b):
            if b == 1:
                return a
            if b == 0:
                return 0
        (alo, ahi), (blo, bhi) = self.value_range(a), self.value_range(b)
        prods = [alo * blo, alo * bhi, ahi * blo, ahi * bhi]
        return self._emit("MULTIPLY", [a, b], min(prods), max(prods), "*")

    def mod(self, a, m):
        a, m = _as_int(a), _as_int(m)
        if _is_num(a) and _is_num(m):
            return a - m * math.floor(a / m) if isinstance(a, float) or isinstance(m, float) else a % m
        if not (_is_num(m) and isinstance(m, int) and m > 0):
            raise CornerTilesError(f"node math only takes a modulo by a positive whole constant, not {m!r}")
        if m == 1:
            return 0
        if 0 <= a.lo and a.hi < m:
            return a  # already reduced
        if a.bound < HALF_EXACT:
            return self._emit("WRAP", [a, m - 0.5, -0.5], 0, m - 1, f"mod {m}")
        self._note(
            f"mod {m} of values up to {a.bound} uses Floored Modulo: exact with correctly rounded "
            "division (Cycles CPU), not guaranteed under GPU fast math")
        return self._emit("FLOORED_MODULO", [a, m], 0, m - 1, f"mod {m}")

    def floordiv(self, a, m):
        a, m = _as_int(a), _as_int(m)
        if _is_num(a) and _is_num(m):
            return math.floor(a / m) if isinstance(a, float) or isinstance(m, float) else a // m
        if not (_is_num(m) and isinstance(m, int) and m > 0):
            raise CornerTilesError(f"node math only divides by a positive whole constant, not {m!r}")
        if m == 1:
            return a
        lo, hi = a.lo // m, a.hi // m
        if lo == hi:
            return lo
        if m & (m - 1) == 0:  # power of two: scaling is exact
            q = self._emit("MULTIPLY", [a, 1.0 / m], a.lo, a.hi, f"/{m}")
        elif a.bound < GPU_SAFE:
            q = self._emit("MULTIPLY_ADD", [a, 1.0 / m, 0.5 / m], a.lo, a.hi, f"/{m}")
        else:
            self._note(f"floor division by {m} of values up to {a.bound} needs correctly rounded division")
            q = self._emit("DIVIDE", [a, m], a.lo, a.hi, f"/{m}")
        return self._emit("FLOOR", [q, 0.0], lo, hi, "floor")

    def greater(self, a, b):
        a, b = _as_int(a), _as_int(b)
        if _is_num(a) and _is_num(b):
            return int(a > b)
        (alo, ahi), (blo, bhi) = self.value_range(a), self.value_range(b)
        if alo > bhi:
            return 1
        if ahi <= blo:
            return 0
        return self._emit("GREATER_THAN", [a, b], 0, 1, ">")

    def _note(self, text: str):
        if text not in self.notes:
            self.notes.append(text)

    # ------------------------------------------------------------------ shared node groups

    def group(self, name: str, fn, inputs: list, outputs: list) -> list:
        """``fn(ops, *values)`` built once into the shared node group ``name``; one Group node here.

        ``inputs``: ``[(socket name, value, lo, hi)]``, the group's integer inputs with the range the
        group is built for (every value passed must lie in it; Python numbers become the Group
        node's input values). ``fn`` returns one backend value per name in ``outputs``. Returns the
        output values (ranges as built). The same call with the same operands is placed once.
        """
        for sock_name, v, lo, hi in inputs:
            vlo, vhi = self.value_range(v)
            if not lo <= vlo <= vhi <= hi:
                raise CornerTilesError(f"input {sock_name!r} of {name!r} ranges over [{vlo}, {vhi}], "
                                       f"outside the [{lo}, {hi}] the group is built for")
        key = ("group", name) + tuple(("n", v.key) if isinstance(v, NodeValue) else ("c", float(v))
                                      for _, v, _, _ in inputs)
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        sub, info = shared_group(self.tree.bl_idname, name, fn, [(n, lo, hi) for n, _, lo, hi in inputs],
                                 outputs)
        for text in info["notes"]:
            self._note(text)
        self.max_magnitude = max(self.max_magnitude, info["max_magnitude"])
        depth = 1 + max((v.depth for _, v, _, _ in inputs if isinstance(v, NodeValue)), default=0)
        values = [v.socket if isinstance(v, NodeValue) else float(v) for _, v, _, _ in inputs]
        node = self._builder.node(GROUP_NODE[self.tree.bl_idname], location=self._next_location(depth),
                                  parent=self.parent, node_tree=sub)
        for sock, value in zip(node.inputs, values):  # after node_tree: the group's inputs exist now
            self._builder.set(sock, value)
        node.hide = True
        self.groups.append(node)
        out = [self._wrap(node.outputs[k], lo, hi, depth) for k, (lo, hi) in enumerate(info["ranges"])]
        self._cse[key] = out
        return out

    # ------------------------------------------------------------------ layout helpers

    @property
    def width(self) -> float:
        """Horizontal extent of the emitted columns (for placing what follows)."""
        return (max(self._rows, default=0) + 1) * self.column_width


# ----------------------------------------------------------------------------- shared groups

_CODE_DIGESTS: dict[str, str] = {}


def _source_file(source) -> Path:
    """The file defining ``source``: a function (or functools.partial of one), a class or a module."""
    source = getattr(source, "func", source)  # functools.partial
    code = getattr(source, "__code__", None)
    if code is not None:
        return Path(code.co_filename).resolve()
    module = source if hasattr(source, "__file__") else sys.modules[source.__module__]
    return Path(module.__file__).resolve()


def code_digest(*sources) -> str:
    """The builder key: a digest of the code that decides what a built node group holds.

    Hashes ``core/tiling/formula.py``, this file, ``builders.py`` and the files defining ``sources``
    (the functions, classes or modules that build the group). Every group the add-on builds once
    and reuses (the shared sub-formula groups here, the scatter and tile-index groups of
    ``addon.scatter_nodes``) stores it; a group whose stored key differs, from another version of
    the code or with an older kind of key, is built again. Nothing to bump by hand.
    """
    here = Path(__file__).resolve()
    files = [here.parent.parent / "core" / "tiling" / "formula.py", here, here.parent / "builders.py"]
    for path in map(_source_file, sources):
        if path not in files:
            files.append(path)
    key = "|".join(map(str, files))
    if key not in _CODE_DIGESTS:
        h = hashlib.sha1()
        for path in files:
            h.update(path.read_bytes())
        _CODE_DIGESTS[key] = h.hexdigest()[:12]
    return _CODE_DIGESTS[key]


def shared_group(tree_type: str, name: str, fn, inputs: list, outputs: list):
    """The node group ``fn`` builds for ``inputs`` ``[(name, lo, hi)]``: reused or built; (group, info).

    Groups are found by their signature (``name``, tree type, input names and ranges, outputs and
    the digest of the formula code), not by name alone: a group of that name made by someone else,
    or by another version of this code, is left alone and a new one is made next to it.
    """
    import bpy

    signature = json.dumps([name, tree_type, inputs, outputs, code_digest(fn)])
    full_name = f"{name} ({TREE_KIND[tree_type]})"
    found = [ng for ng in bpy.data.node_groups if ng.get(SUBGROUP_KEY) == signature and ng.bl_idname == tree_type]
    if found:  # the one of the plain name first (a user's duplicate carries the signature too)
        ng = min(found, key=lambda g: g.name != full_name)
        return ng, json.loads(ng[SUBGROUP_INFO])
    ng = bpy.data.node_groups.new(full_name, tree_type)
    try:
        for sock_name, _, _ in inputs:
            ng.interface.new_socket(name=sock_name, in_out="INPUT", socket_type="NodeSocketFloat")
        for sock_name in outputs:
            ng.interface.new_socket(name=sock_name, in_out="OUTPUT", socket_type="NodeSocketFloat")
        gin = ng.nodes.new("NodeGroupInput")
        gin.location = (-200.0, 0.0)
        ops = NodeOps(ng)
        values = [ops.input(gin.outputs[k], lo, hi) for k, (_, lo, hi) in enumerate(inputs)]
        result = list(fn(ops, *values))
        if len(result) != len(outputs):
            raise CornerTilesError(f"{name!r} gives {len(result)} values for {len(outputs)} outputs")
        sockets = [ops.socket(v) for v in result]
        gout = ng.nodes.new("NodeGroupOutput")
        gout.location = (ops.width + 100.0, 0.0)
        for k, sock in enumerate(sockets):
            ng.links.new(sock, gout.inputs[k])
        ops.finish()
    except BaseException:
        bpy.data.node_groups.remove(ng)
        raise
    info = {"ranges": [list(ops.value_range(v)) for v in result], "notes": ops.notes,
            "max_magnitude": ops.max_magnitude}
    ng[SUBGROUP_KEY] = signature
    ng[SUBGROUP_INFO] = json.dumps(info)
    return ng, info


def nested_groups(tree) -> list:
    """The shared sub-formula groups that ``tree``'s Group nodes show, directly or further down."""
    out, todo = [], [tree]
    while todo:
        t = todo.pop()
        for n in t.nodes:
            sub = getattr(n, "node_tree", None)
            if sub is not None and SUBGROUP_KEY in sub and sub not in out:
                out.append(sub)
                todo.append(sub)
    return out


def remove_unused_groups(groups) -> None:
    """Remove those of ``groups`` (shared sub-formula groups) that nothing uses any more."""
    import bpy

    groups = list(groups)
    removed = True
    while removed:
        removed = False
        for ng in list(groups):
            if ng.users == 0 and not ng.use_fake_user:
                groups.remove(ng)
                bpy.data.node_groups.remove(ng)
                removed = True
