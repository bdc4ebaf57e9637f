# SPDX-License-Identifier: GPL-3.0-or-later
"""What ``scatter`` tells on stderr while it runs: the progress bar and the note about empty parts."""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """A one-line progress bar on stderr (redrawn at most 5 times a second)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = max(1, total), enabled
        self.t0 = self.last = time.perf_counter()

    def update(self, done: int, count: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not final and now - self.last < 0.2:
            return
        self.last = now
        f = done / self.total
        bar = "#" * int(30 * f) + "." * (30 - int(30 * f))
        rate = count / max(now - self.t0, 1e-9)
        sys.stderr.write(f"\rscatter [{bar}] {100 * f:5.1f}%  {count:,} instances  {rate:,.0f}/s")
        if final:
            sys.stderr.write("\n")
        sys.stderr.flush()


def note_empty(what: str, grid, n: int, this_empty: bool | None) -> None:
    """One ``note:`` line: the grid has fewer cells than parts, so some parts are empty; names a
    --band (one column) or --column (the same for every part) that gives every part rows."""
    from .parts import suggest_column
    cells = grid.slots
    if grid.column is None:
        def count(h):
            return math.ceil(grid.region[3] / h) - math.floor(grid.region[1] / h)
        finer = grid.band
        while count(finer) < n and finer > 1e-6:
            finer /= 2
        hint = f"--band {finer:g}"
        what_cells = f"{cells} band(s) of height {grid.band:g}"
    else:
        hint = f"--column {suggest_column(grid, n):g}"
        what_cells = f"{cells} cell(s) (band {grid.band:g}, column {grid.column:g})"
    this = " (this one is)" if this_empty else ""
    print(f"note: {what}: the region has {what_cells}, so {n - cells} of the {n} parts are "
          f"empty{this}; {hint} (same for every part) gives every part rows", file=sys.stderr)
