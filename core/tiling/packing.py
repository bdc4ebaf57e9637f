# SPDX-License-Identifier: GPL-3.0-or-later
"""Tile packings: every tile of a complete C-color set once in a C^2 x C^2 toroidal grid.

A packing is stored as ``rows`` (north to south) of tile indices. It is valid when every tile occurs
exactly once and all neighbours match, wrap-around included: a tile's (NE, SE) equal its east
neighbour's (NW, SW), and its (SW, SE) equal its south neighbour's (NW, NE). Such a packing is the
same object as a C-ary (C^2, C^2; 2, 2) de Bruijn torus of corner colors, each tile a 2x2 window.

Shipped packings (``core/data/packing_cN.json``) and how they were made:

* C = 2: the thesis' packing (Lagae & Dutre, thesis Fig. 3.3a).
* C = 3, 5, 7 (every odd C): the *shift construction* (:func:`shift_torus`): rows of the vertex
  torus are a C-ary de Bruijn cycle shifted by triangular numbers; closed form, no search.
* C = 4: the thesis' table (appendix A; found by annealing with the high bit a copy of the binary torus).
* C = 6: the *CRT product* (:func:`product_torus`) of the binary 4x4 and ternary 9x9 tori.
* C = 8: a search (:mod:`core.tiling.packing_search`), see docs/packings.md.

This module reads, checks and writes packings; the constructions that make them for any C
(``generate_packing``, the even-C search) live in :mod:`core.tiling.packing_search`, which imports this
one (never the other way).
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import CornerTilesError, FormatError
from .tiles import check_colors, tile_corners, tile_index

DATA = Path(__file__).resolve().parents[1] / "data"
FORMAT = "corner-tiles-packing"
VERSION = 1


# ----------------------------------------------------------------------------- vertex tori

def torus_to_packing(vertex: np.ndarray, colors: int) -> np.ndarray:
    """Tile grid of a vertex-color torus (rows north to south; tile (r, c) has NW = V[r, c])."""
    v = np.asarray(vertex, np.int64)
    nw = v
    ne = np.roll(v, -1, axis=1)
    sw = np.roll(v, -1, axis=0)
    se = np.roll(ne, -1, axis=0)
    return tile_index(nw, sw, se, ne, colors)


def packing_to_torus(rows: np.ndarray, colors: int) -> np.ndarray:
    """The vertex torus of a packing (NW corner of every tile)."""
    return tile_corners(np.asarray(rows), colors)[0]


def de_bruijn_cycle(colors: int) -> np.ndarray:
    """A C-ary de Bruijn cycle of order 2: every ordered pair of colors once, cyclically.

    Built with the standard Lyndon-word (FKM) algorithm; for C = 3 it is ``0 0 1 0 2 1 1 2 2``.
    """
    k, n = colors, 2
    a = [0] * (k * n)
    seq: list[int] = []

    def db(t, p):
        if t > n:
            if n % p == 0:
                seq.extend(a[1 : p + 1])
        else:
            a[t] = a[t - p]
            db(t + 1, p)
            for j in range(a[t - p] + 1, k):
                a[t] = j
                db(t + 1, t)

    db(1, 1)
    return np.array(seq, np.int64)


def shift_torus(colors: int) -> np.ndarray:
    """Vertex torus for odd C: row r is the de Bruijn cycle shifted by s_r = r(r-1)/2 (mod C^2).

    Row-to-row shifts 0, 1, ..., C^2-1 are all distinct and sum to C^2(C^2-1)/2, which is 0 mod C^2
    exactly when C is odd, so the rows close up into a torus whose 2x2 windows are all distinct.
    """
    c = check_colors(colors)
    if c % 2 == 0:
        raise CornerTilesError(f"the shift construction needs an odd number of colors, not {c}")
    d = de_bruijn_cycle(c)
    m = c * c
    shifts = np.array([(r * (r - 1) // 2) % m for r in range(m)])
    return np.stack([np.roll(d, -s) for s in shifts])


def product_torus(a: np.ndarray, ca: int, b: np.ndarray, cb: int) -> np.ndarray:
    """Combine a ca-ary and a cb-ary de Bruijn torus of coprime sides into a (ca*cb)-ary one.

    Vertex (x, y) of the product takes ``a[y mod ha, x mod wa] + ca * b[y mod hb, x mod wb]``; by the
    Chinese remainder theorem every pair (window of a, window of b) occurs exactly once.
    """
    ha, wa = a.shape
    hb, wb = b.shape
    if np.gcd(ha, hb) != 1 or np.gcd(wa, wb) != 1:
        raise CornerTilesError("product_torus needs tori with coprime sides")
    h, w = ha * hb, wa * wb
    y, x = np.mgrid[0:h, 0:w]
    return a[y % ha, x % wa] + ca * b[y % hb, x % wb]


# ----------------------------------------------------------------------------- validation

def explain_packing(rows, colors: int) -> list[str]:
    """Everything that is wrong with a packing, as sentences; an empty list means it is valid."""
    c = check_colors(colors)
    try:
        p = np.asarray(rows, dtype=np.int64)
    except (TypeError, ValueError):
        return ["the rows are not a rectangular grid of whole numbers"]
    problems: list[str] = []
    m = c * c
    if p.ndim != 2 or p.shape != (m, m):
        return [f"a packing of {c} colors has {m}x{m} tiles, this one has shape {p.shape}"]
    bad = (p < 0) | (p >= c ** 4)
    for r, col in np.argwhere(bad)[:10]:
        problems.append(f"row {r}, column {col}: index {p[r, col]} is not a tile of {c} colors (0..{c**4 - 1})")
    if problems:
        return problems
    counts = np.bincount(p.ravel(), minlength=c ** 4)
    missing = np.flatnonzero(counts == 0)
    twice = np.flatnonzero(counts > 1)
    if len(twice):
        problems.append(f"{len(twice)} tiles occur more than once (e.g. {', '.join(map(str, twice[:8]))})")
    if len(missing):
        problems.append(f"{len(missing)} tiles are missing (e.g. {', '.join(map(str, missing[:8]))})")
    nw, sw, se, ne = tile_corners(p, c)
    east = np.roll(p, -1, axis=1)
    e_nw, e_sw, _, _ = tile_corners(east, c)
    south = np.roll(p, -1, axis=0)
    s_nw, _, _, s_ne = tile_corners(south, c)
    for r, col in np.argwhere((ne != e_nw) | (se != e_sw))[:10]:
        problems.append(
            f"row {r}, column {col}: tile {p[r, col]} has east corners (NE, SE) = ({ne[r, col]}, {se[r, col]}) "
            f"but its east neighbour {east[r, col]} has west corners (NW, SW) = ({e_nw[r, col]}, {e_sw[r, col]})"
        )
    for r, col in np.argwhere((sw != s_nw) | (se != s_ne))[:10]:
        problems.append(
            f"row {r}, column {col}: tile {p[r, col]} has south corners (SW, SE) = ({sw[r, col]}, {se[r, col]}) "
            f"but its south neighbour {south[r, col]} has north corners (NW, NE) = ({s_nw[r, col]}, {s_ne[r, col]})"
        )
    return problems


# ----------------------------------------------------------------------------- I/O

def packing_path(colors: int) -> Path:
    return DATA / f"packing_c{colors}.json"


def read_packing_file(path) -> tuple[int, np.ndarray, dict]:
    """Read ``{"colors": C, "rows": [[...]]}``; raise :class:`FormatError` with the reason if broken."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise FormatError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: not a readable JSON file ({exc})") from None
    if not isinstance(doc, dict) or "colors" not in doc or "rows" not in doc:
        raise FormatError(f'{path}: expected an object with "colors" and "rows"')
    colors = doc["colors"]
    if not isinstance(colors, int) or isinstance(colors, bool):
        raise FormatError(f'{path}: "colors" must be a whole number')
    rows = doc["rows"]
    if not isinstance(rows, list) or not rows or not all(isinstance(r, list) for r in rows):
        raise FormatError(f'{path}: "rows" must be a list of rows')
    if len({len(r) for r in rows}) != 1:
        raise FormatError(f'{path}: the rows have different lengths')
    try:
        arr = np.array(rows, dtype=np.int64)
    except (TypeError, ValueError):
        raise FormatError(f"{path}: the rows must hold whole numbers") from None
    return colors, arr, doc


def write_packing_file(path, rows: np.ndarray, colors: int, **meta) -> None:
    """Write a packing as JSON (atomically, :mod:`core.atomic`; ``path`` may be a checked target)."""
    from ..atomic import write_text

    doc = {"format": FORMAT, "version": VERSION, "colors": int(colors), **meta,
           "rows": np.asarray(rows).astype(int).tolist()}
    write_text(path, json.dumps(doc, indent=None) + "\n", option=None)


@lru_cache(maxsize=None)
def _shipped(colors: int) -> np.ndarray:
    path = packing_path(colors)
    if not path.exists():
        raise CornerTilesError(f"no packing is shipped for {colors} colors")
    c, rows, _ = read_packing_file(path)
    problems = explain_packing(rows, colors)
    if c != colors or problems:
        raise FormatError(f"{path}: shipped packing is invalid: {problems[:1]}")
    rows.setflags(write=False)
    return rows


def get_packing(colors: int) -> np.ndarray:
    """The shipped, validated packing for C colors (read-only array, rows north to south)."""
    return _shipped(check_colors(colors))


@lru_cache(maxsize=None)
def _lut(colors: int) -> np.ndarray:
    rows = get_packing(colors)
    lut = np.empty((colors ** 4, 2), np.int64)
    r, c = np.mgrid[0 : rows.shape[0], 0 : rows.shape[1]]
    lut[rows.ravel(), 0] = r.ravel()
    lut[rows.ravel(), 1] = c.ravel()
    lut.setflags(write=False)
    return lut


def packing_lut(colors: int) -> np.ndarray:
    """(C^4, 2) array: for tile index t, its (row counted from the north, column) in the packing."""
    return _lut(check_colors(colors))
