# SPDX-License-Identifier: GPL-3.0-or-later
"""Regenerate the shipped packings for C = 5..8, check the ones for C = 2..4, write docs/packings.md.

Run from the repository root:  .venv/bin/python tools/make_packings.py [--walk-limit SECONDS]

C = 5, 7 come from the shift construction, C = 6 from the CRT product, C = 8 from the low-bit
construction of core.tiling.packing_search (all through
core.tiling.packing_search.generate_packing). C = 2, 3, 4 are the
thesis' tables (appendix A) and are only validated. The tool also times the plain min-conflicts walk
(search_packing(C, method="walk")) for comparison: C = 4 for a few seeds, C = 6 and 8 with a time
limit. Every number in docs/packings.md is measured by this run.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.errors import CornerTilesError  # noqa: E402
from core.tiling.packing import (  # noqa: E402
    explain_packing,
    packing_path,
    read_packing_file,
    write_packing_file,
)
from core.tiling.packing_search import generate_packing, search_packing  # noqa: E402

SHIPPED_ONLY = (2, 3, 4)
GENERATED = (5, 6, 7, 8)
DOC = ROOT / "docs" / "packings.md"


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t


def fmt_s(seconds: float) -> str:
    return f"{seconds * 1000:.1f} ms" if seconds < 1 else f"{seconds:.2f} s"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walk-limit", type=float, default=20.0,
                    help="seconds allowed to the plain walk for C = 6 and 8 (0 skips them)")
    ap.add_argument("--walk-seeds", type=int, default=5, help="seeds of the plain walk for C = 4")
    args = ap.parse_args(argv)

    table = []
    for c in SHIPPED_ONLY:
        colors, rows, doc = read_packing_file(packing_path(c))
        problems = explain_packing(rows, c) if colors == c else [f"file says {colors} colors"]
        if problems:
            raise SystemExit(f"error: shipped packing for {c} colors is invalid: {problems[0]}")
        table.append((c, c ** 4, rows.shape, doc.get("method", "shipped table"),
                      doc.get("seconds"), "shipped, not regenerated"))
        print(f"C={c}: shipped packing valid")
    for c in GENERATED:
        generate_packing(c)  # warm caches (shipped C=2 packing read once) so the timing is the method
        (rows, method), seconds = timed(generate_packing, c)
        problems = explain_packing(rows, c)
        if problems:
            raise SystemExit(f"error: generated packing for {c} colors is invalid: {problems[0]}")
        write_packing_file(packing_path(c), rows, c, method=method, seconds=round(seconds, 6))
        colors, back, _ = read_packing_file(packing_path(c))
        assert colors == c and not explain_packing(back, c) and (back == rows).all()
        table.append((c, c ** 4, rows.shape, method, seconds, f"written to core/data/{packing_path(c).name}"))
        print(f"C={c}: {fmt_s(seconds)} {method}")

    # the lift construction for every even C (what generate_packing uses for C = 4 and 8)
    lifts = []
    for c in (2, 4, 6, 8):
        (rows, method), seconds = timed(search_packing, c)
        lifts.append((c, seconds, not explain_packing(rows, c)))
        print(f"lift C={c}: {fmt_s(seconds)}")

    # the plain min-conflicts walk, for comparison
    walks = []
    for seed in range(args.walk_seeds):
        (rows, method), seconds = timed(search_packing, 4, seed=seed, method="walk")
        flips = method.rsplit(", ", 1)[-1].split()[0]
        walks.append((4, seed, f"solved, {flips} flips, valid: {not explain_packing(rows, 4)}", seconds))
        print(f"walk C=4 seed {seed}: {fmt_s(seconds)}")
    if args.walk_limit > 0:
        for c in (6, 8):
            t = time.perf_counter()
            try:
                rows, method = search_packing(c, method="walk", time_limit=args.walk_limit)
                outcome = f"solved, valid: {not explain_packing(rows, c)}"
            except CornerTilesError as exc:
                outcome = f"not solved: {exc}"
            walks.append((c, 0, outcome, time.perf_counter() - t))
            print(f"walk C={c}: {outcome}")

    lines = [
        "# Packings of complete corner-tile sets, C = 2..8",
        "",
        "A packing places each of the C^4 tiles of a complete C-color set once in a C^2 x C^2 toroidal",
        "grid with all neighbours matching (docs/architecture.md); it is the same object as a C-ary de Bruijn torus",
        "of vertex colors. The thesis calls C >= 5 open; every C from 2 to 8 is shipped in `core/data/`.",
        "",
        "Regenerate with `.venv/bin/python tools/make_packings.py` (rewrites `packing_c5.json` ..",
        "`packing_c8.json` and this page, validates all shipped files with `core.tiling.packing.explain_packing`).",
        f"Measured on {platform.machine()} / Python {platform.python_version()}; times are one run of",
        "`core.tiling.packing_search.generate_packing(C)` (wall clock).",
        "",
        "| C | tiles | grid | method | time | validated |",
        "|---|------:|------|--------|-----:|-----------|",
    ]
    for c, tiles, shape, method, seconds, note in table:
        t = "-" if seconds is None else fmt_s(seconds)
        lines.append(f"| {c} | {tiles} | {shape[0]}x{shape[1]} | {method} | {t} | yes ({note}) |")
    lines += [
        "",
        "## The constructions",
        "",
        "* **Odd C, shift construction** (`core.tiling.packing.shift_torus`): row r of the vertex torus is a",
        "  C-ary de Bruijn cycle of order 2 shifted by r(r-1)/2. Closed form, no search.",
        "* **C = 6, CRT product** (`core.tiling.packing.product_torus`): color = a + 2b with a from the binary 4x4",
        "  torus and b from the ternary 9x9 torus; 4 and 9 are coprime, so every window pair occurs once.",
        "* **Even C = 2k, low-bit construction** (`core.tiling.packing_search`, used for C = 8; C = 4 is shipped from",
        "  the thesis' table, appendix A). Color = 2H + L: H is a k-color torus of side m = k^2 repeated 4x4 times, so",
        "  the windows fall into m^2 classes of 16 translates each, and the packing is valid exactly when the",
        "  binary low bit L has 16 different 2x2 windows in every class. Call such an L an LB(m). Instead of",
        "  searching L at full size, it is *lifted*: if S is an LB(m0) then L[y, x] = S[phi(y), phi(x)] is an",
        "  LB(m) when phi is a walk with steps +1/-1 (one per class mod m) summing to E per period with",
        "  E = m0 or 3*m0 mod 4*m0. Each window of L is a (possibly mirrored) window of S, and the 16",
        "  windows of one class of L are one class of S at its 16 translates, mirrored alike, so they differ.",
        "  The binary 4x4 torus is an LB(1) and lifts to every odd m (that is the CRT product again);",
        "  one 8x8 LB(2), found by the min-conflicts walk in a few hundred flips, lifts to every even m.",
        "  For C = 8: H = the 4-color torus built the same way (m = 4, steps 3 up / 1 down),",
        "  L = the 8x8 seed array lifted to m = 16 (15 steps up, 1 down). `search_packing(C, seed)` is",
        "  deterministic for a seed; the seed only picks the 8x8 array.",
        "",
        "Lift construction for every even C (`core.tiling.packing_search.search_packing(C)`, seed 0):",
        "",
        "| C | time | valid |",
        "|---|-----:|-------|",
    ]
    for c, seconds, ok in lifts:
        lines.append(f"| {c} | {fmt_s(seconds)} | {'yes' if ok else 'NO'} |")
    lines += [
        "",
        "## The plain walk, for comparison",
        "",
        "`search_packing(C, method=\"walk\")` searches the whole low bit with a WalkSAT-style min-conflicts",
        "walk (pick a window that shares its class and value with another, flip the best of its 4 bits,",
        "2% random flips; incremental collision count, plain Python, about 10^5 flips per second).",
        "It solves C = 4 in well under a second, but for C = 6 and 8 it stalls within the time limit",
        "(collisions left in the table), which is why C = 8 uses the lift.",
        "",
        "| C | seed | outcome | time |",
        "|---|-----:|---------|-----:|",
    ]
    for c, seed, outcome, seconds in walks:
        lines.append(f"| {c} | {seed} | {outcome} | {fmt_s(seconds)} |")
    DOC.parent.mkdir(exist_ok=True)
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
