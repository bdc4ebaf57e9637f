"""An ops backend for :mod:`core.formula` that *builds* Blender Math nodes instead of computing.

``core.formula`` writes every color function, the tile index and the packing lookup once, over the
primitives ``const, add, sub, mul, mod, floordiv, greater``. :class:`NodeOps` has the same methods; a
value is either a Python number (a constant, folded at build time) or a :class:`NodeValue` (an output
socket of a node in the tree). Calling ``formula.stochastic_color(NodeOps(tree), i, j, C, seed)``
with socket values for ``i, j, seed`` therefore emits exactly the node math of the numpy reference.
It works in any tree that has ``ShaderNodeMath`` (shader trees and geometry-node trees).

Exactness. Each value carries an integer interval ``[lo, hi]`` that is propagated through every
operation, so the backend *checks* the float32 contract of ``core.formula`` while it builds: every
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
``x*0`` gives 0. Identical operations on identical operands are built once (common subexpressions,
e.g. the corners of neighbouring cells share ``i mod P``). Nodes are laid out in columns by depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.errors import CornerTilesError

EXACT_LIMIT = 2 ** 24  # float32 holds every integer below this
HALF_EXACT = 2 ** 23  # a + 0.5 is exact below this
GPU_SAFE = 2 ** 21  # divisions with a few ulp of error still floor correctly below this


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
        self._locations: dict[str, tuple] = {}
        self._cse: dict[tuple, NodeValue] = {}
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
        # Every RNA update of a node costs time proportional to the tree's size, so set only what
        # differs from the defaults here; locations are written in one batch by finish().
        node = self.tree.nodes.new("ShaderNodeMath")
        if op != "ADD":
            node.operation = op
        for k, value in enumerate(inputs):
            if isinstance(value, NodeValue):
                self.tree.links.new(value.socket, node.inputs[k])
            elif float(value) != 0.5:  # the Math node's default input value
                node.inputs[k].default_value = float(value)
        row = self._rows.get(depth, 0)
        self._rows[depth] = row + 1
        self._locations[node.name] = (self.x0 + depth * self.column_width, self.y0 - row * self.row_height)
        node.hide = True
        node.label = f"{self.label}{text}" if self.label else text
        self.nodes.append(node)
        return node

    def finish(self):
        """Write the emitted nodes' locations (and frame) in one batch; call once after building."""
        if not self._locations:
            return
        import numpy as np

        nodes = self.tree.nodes
        loc = np.zeros(2 * len(nodes), np.float32)
        nodes.foreach_get("location", loc)
        loc = loc.reshape(-1, 2)
        for k, n in enumerate(nodes):
            xy = self._locations.get(n.name)
            if xy is not None:
                loc[k] = xy
        nodes.foreach_set("location", loc.ravel())
        if self.parent is not None:
            for n in self.nodes:
                n.parent = self.parent
        self._locations.clear()

    def _emit(self, op: str, inputs: list, lo: int, hi: int, text: str) -> NodeValue:
        bound = max(abs(lo), abs(hi))
        if bound >= EXACT_LIMIT:
            # Interval arithmetic ignores correlations (x - d with d depending on x), so this is a
            # worst case, not a proof of overflow; core.formula documents the true bounds and the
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
        (alo, ahi), (blo, bhi) = self.value_range(a), self.value_range(b)
        return self._emit("ADD", [a, b], alo + blo, ahi + bhi, "+")

    def sub(self, a, b):
        a, b = _as_int(a), _as_int(b)
        if _is_num(a) and _is_num(b):
            return a - b
        if _is_num(b) and b == 0:
            return a
        (alo, ahi), (blo, bhi) = self.value_range(a), self.value_range(b)
        return self._emit("SUBTRACT", [a, b], alo - bhi, ahi - blo, "-")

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

    # ------------------------------------------------------------------ layout helpers

    @property
    def width(self) -> float:
        """Horizontal extent of the emitted columns (for placing what follows)."""
        return (max(self._rows, default=0) + 1) * self.column_width
