# SPDX-License-Identifier: GPL-3.0-or-later
"""Shipped packings C = 2..8, the even-C packing search/construction, and the validator's messages."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import CornerTilesError
from core.tiling.packing import (
    explain_packing,
    get_packing,
    packing_lut,
    packing_path,
    packing_to_torus,
    read_packing_file,
)
from core.tiling.packing_search import (
    binary_torus,
    generate_packing,
    is_low_bit_array,
    lift_low_bit,
    lift_steps,
    low_bit_array,
    search_low_bit,
    search_packing,
)
from core.tiling.tiles import tile_corners


def windows_all_distinct(torus: np.ndarray, colors: int) -> bool:
    """Independent check: every C-ary 2x2 window of the vertex torus occurs once."""
    v = np.asarray(torus, np.int64)
    east = np.roll(v, -1, axis=1)
    key = v + colors * east + colors ** 2 * np.roll(v, -1, axis=0) + colors ** 3 * np.roll(east, -1, axis=0)
    return v.shape == (colors ** 2, colors ** 2) and len(np.unique(key)) == colors ** 4


@pytest.mark.parametrize("colors", range(2, 9))
def test_shipped_packing_validates(colors):
    c, rows, doc = read_packing_file(packing_path(colors))
    assert c == colors
    assert rows.shape == (colors ** 2, colors ** 2)
    assert explain_packing(rows, colors) == []
    assert sorted(rows.ravel().tolist()) == list(range(colors ** 4))
    assert windows_all_distinct(packing_to_torus(rows, colors), colors)
    # east and south neighbours match, wrap-around included (checked here without explain_packing)
    nw, sw, se, ne = tile_corners(rows, colors)
    e_nw, e_sw, _, _ = tile_corners(np.roll(rows, -1, axis=1), colors)
    s_nw, _, _, s_ne = tile_corners(np.roll(rows, -1, axis=0), colors)
    assert (ne == e_nw).all() and (se == e_sw).all() and (sw == s_nw).all() and (se == s_ne).all()
    lut = packing_lut(colors)
    assert (get_packing(colors)[lut[:, 0], lut[:, 1]] == np.arange(colors ** 4)).all()


@pytest.mark.parametrize("colors", range(5, 9))
def test_generated_files_record_method_and_time_and_are_reproducible(colors):
    _, rows, doc = read_packing_file(packing_path(colors))
    assert isinstance(doc.get("method"), str) and doc["method"]
    assert isinstance(doc.get("seconds"), (int, float)) and doc["seconds"] >= 0
    again, method = generate_packing(colors)
    assert method == doc["method"]
    assert (np.asarray(again) == rows).all()


def test_search_packing_4_is_valid_and_deterministic():
    rows, method = search_packing(4, seed=0)
    assert rows.shape == (16, 16) and explain_packing(rows, 4) == []
    assert "seed 0" in method
    again, _ = search_packing(4, seed=0)
    other, _ = search_packing(4, seed=1)
    assert (again == rows).all()
    assert explain_packing(other, 4) == [] and (other != rows).any()


def test_search_packing_4_plain_walk_is_valid():
    rows, method = search_packing(4, seed=1, method="walk", time_limit=25)
    assert explain_packing(rows, 4) == []
    assert "min-conflicts walk on the 16x16" in method


@pytest.mark.parametrize("colors", [2, 4, 6, 8])
def test_search_packing_even_colors(colors):
    rows, _ = search_packing(colors, seed=3)
    assert explain_packing(rows, colors) == []
    torus = packing_to_torus(rows, colors)
    assert windows_all_distinct(torus, colors)
    if colors >= 4:  # the high digit is a (C/2)-color torus repeated 4x4
        high = torus // 2
        side = (colors // 2) ** 2
        assert (high == np.tile(high[:side, :side], (4, 4))).all()
        assert windows_all_distinct(high[:side, :side], colors // 2)


def test_search_packing_rejects_odd_and_unknown_method():
    with pytest.raises(CornerTilesError, match="even number of colors"):
        search_packing(5)
    with pytest.raises(CornerTilesError, match="method"):
        search_packing(4, method="magic")
    with pytest.raises(CornerTilesError, match="between 2 and 8"):
        search_packing(10)


def test_walk_gives_up_with_a_message():
    with pytest.raises(CornerTilesError, match="no packing found within 2000 flips"):
        search_low_bit(16, seed=0, max_flips=2000)


def test_low_bit_arrays_and_lift():
    t2 = binary_torus()
    assert is_low_bit_array(t2, 1)
    assert not is_low_bit_array(np.tile(t2, (2, 2)), 2)  # plain tiling fails for even m
    seed_array, _ = search_low_bit(2, seed=5)
    assert is_low_bit_array(seed_array, 2)
    for m in range(2, 21, 2):
        assert is_low_bit_array(lift_low_bit(seed_array, 2, m), m), m
        steps = lift_steps(2, m)
        assert len(steps) == m and set(steps) <= {1, -1} and sum(steps) % 8 in (2, 6)
    for m in range(1, 20, 2):
        assert is_low_bit_array(lift_low_bit(t2, 1, m), m), m
        assert is_low_bit_array(low_bit_array(m)[0], m)
    with pytest.raises(CornerTilesError, match="cannot be lifted"):
        lift_steps(1, 4)


# ---------------------------------------------------------------------------- validator messages

def test_explain_swapped_pair():
    rows = get_packing(3).copy()
    rows[2, 3], rows[5, 7] = rows[5, 7], rows[2, 3]
    problems = explain_packing(rows, 3)
    assert problems  # every tile still occurs once, so only neighbour mismatches are reported
    assert not any("more than once" in p or "missing" in p for p in problems)
    text = "\n".join(problems)
    assert "row 2, column 3" in text and "neighbour" in text
    assert f"tile {rows[2, 3]}" in text


def test_explain_duplicate_tile():
    rows = get_packing(2).copy()
    lost = int(rows[1, 1])
    rows[1, 1] = rows[0, 0]
    problems = explain_packing(rows, 2)
    assert any("1 tiles occur more than once" in p and str(rows[0, 0]) in p for p in problems)
    assert any("1 tiles are missing" in p and str(lost) in p for p in problems)


def test_explain_wrong_shape_and_range():
    problems = explain_packing(np.zeros((15, 16), int), 4)
    assert len(problems) == 1 and "16x16" in problems[0] and "(15, 16)" in problems[0]
    rows = get_packing(2).copy()
    rows[3, 2] = 16
    problems = explain_packing(rows, 2)
    assert any("row 3, column 2" in p and "16" in p and "0..15" in p for p in problems)
    assert explain_packing([[1, 2], [3]], 2)  # ragged rows
