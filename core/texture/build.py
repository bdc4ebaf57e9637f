# SPDX-License-Identifier: GPL-3.0-or-later
"""Build a corner-tile texture set from example images (thesis ch. 3.1; details designed here).

Construction (the thesis gives the idea, not the details; everything below is our design, measured
in bench/texture.py):

1. **Corner patches.** Every corner color c gets one square patch P_c of S = T + ov pixels from an
   example (T = tile size, ov = overlap). Wherever a lattice point has color c, the texture around it
   is P_c, centred on the point. Colors are spread over the examples (color c -> example c mod E).
2. **Edge seams.** Along an edge between lattice points of colors a and b the patches P_a and P_b
   overlap in a band ov pixels wide around the edge's midpoint. A minimum-error boundary cut
   (Efros & Freeman's dynamic programme, :func:`core.texture.quilt.min_cut_path`) through that band
   decides which pixels come from P_a and which from P_b, from the centre of one tile across the
   edge to the centre of the next. The cut depends only on (a, b) and on the edge direction, so
   both tiles that share an edge use the same cut: every tile border and every corner is continuous
   by construction, whatever the neighbours are.
3. **Edge patches.** One patch per edge color pair and direction covers the border strip between
   the corners (margin + cut band on both sides of the edge), cut into the two corner patches with
   two short minimum-error cuts; it depends only on the edge's colors, so borders stay continuous,
   and the strip varies with C^2 color pairs instead of C colors.
4. **Centre patch.** One patch per tile covers [m, T-m)^2 and is cut in with four minimum-error cuts
   inside a band along its border. Candidates are the best masked-SSD fits on that band (FFT, all
   positions of all examples) that keep a distance from every centre already used (set from the
   example's room, so every tile gets its own content at every in-tile position). Each candidate
   is cut in and scored: cut error (in units of the example's neighbour differences), the share
   shared content still covers, and the growth of the low-frequency imbalance of the mean tile
   (the part of a tiling periodic with the lattice, whose lowest harmonics are the lattice seen
   from afar; greedy vector balancing keeps their running sum small).
5. **Balance.** With several examples each gets an equal quota of centre patches (``assign =
   "balanced"``); with ``assign = "by-color"`` color c stands for example c mod E and a tile's centre
   patch comes from one of its corners' examples: uniform tiles show one example, mixed tiles are
   transition tiles (for semi-stochastic tilings of a globally varying texture).
6. **All channels alike.** The build computes a *source map* (example, y, x) for every atlas pixel;
   every channel (color, normal, roughness, ...) is read through the same map, so all channels share
   the same cuts and offsets exactly (no blending anywhere: pixel copies, plus a smooth per-channel
   healing offset over each centre patch that takes up the mismatch along its cut; ``heal=0``: none).
7. **Atlas.** Tiles are laid out in the packing (core.tiling.packing); the gutter copies the real
   neighbouring content of the toroidal packing.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from ..errors import CornerTilesError
from ..tiling.packing import get_packing
from ..tiling.tiles import check_colors, tile_corners
from . import quilt
from .imageio import read_image, to_float
from .tileset_io import FORMAT, VERSION, TileSet, check_output, colorspace_for, write_tileset


def _version() -> str:
    """The add-on version from blender_manifest.toml (for "created_by")."""
    try:
        text = (Path(__file__).resolve().parents[2] / "blender_manifest.toml").read_text()
        for line in text.splitlines():
            if line.strip().startswith("version") and "=" in line:
                return line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    return "unknown"


MIN_TILE = 16
# corner colors a texture tile set may have (tilings and packings: core.tiling.tiles.MAX_COLORS = 8)
MAX_TEXTURE_COLORS = 4


@dataclass
class Example:
    """One example texture: its color image and optional extra channels of the same size."""

    color: np.ndarray
    channels: dict = field(default_factory=dict)
    name: str = "example"
    sha256: str = ""

    @property
    def size(self):
        return self.color.shape[1], self.color.shape[0]


def _sha(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


BUNDLED = ("brick", "grass", "gravel")  # scikit-image's textures, shipped with it (no download)


def _as_image(x, what: str) -> tuple[np.ndarray, str, str]:
    if isinstance(x, str) and x.startswith("skimage:"):
        name = x.split(":", 1)[1]
        if name not in BUNDLED:
            raise CornerTilesError(f"{x}: unknown bundled texture; use one of "
                                   + ", ".join(f"skimage:{n}" for n in BUNDLED))
        import skimage.data

        a = np.ascontiguousarray(getattr(skimage.data, name)())[:, :, None]
        return a, f"{name}.png", hashlib.sha256(a.tobytes()).hexdigest()
    if isinstance(x, (str, os.PathLike)):
        p = Path(x)
        img = read_image(p)
        return img, p.name, _sha(p)
    a = np.asarray(x)
    if a.dtype == bool:
        a = a.astype(np.uint8) * 255
    if a.dtype not in (np.uint8, np.uint16):
        raise CornerTilesError(f"{what}: image arrays must be uint8 or uint16, not {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise CornerTilesError(f"{what}: image arrays must be (H, W), (H, W, 3) or (H, W, 4), not {a.shape}")
    return np.ascontiguousarray(a), what, hashlib.sha256(a.tobytes()).hexdigest()


def load_example(color, channels=None, name=None) -> Example:
    """An :class:`Example` from a path or array, plus ``channels`` {name: path or array}."""
    img, nm, sha = _as_image(color, name or "example")
    ex = Example(color=img, name=name or nm, sha256=sha)
    for ch_name, src in (channels or {}).items():
        if ch_name == "color":
            raise CornerTilesError('"color" is the example itself; give extra channels other names')
        if not str(ch_name).replace("_", "").isalnum():
            raise CornerTilesError(f"channel name {ch_name!r} must be letters, digits or _")
        ch, ch_nm, _ = _as_image(src, f"{ex.name} {ch_name}")
        if ch.shape[:2] != img.shape[:2]:
            raise CornerTilesError(
                f"{ch_nm}: channel {ch_name!r} is {ch.shape[1]}x{ch.shape[0]} px but its color image "
                f"{ex.name} is {img.shape[1]}x{img.shape[0]} px; they must be the same size")
        ex.channels[ch_name] = ch
    return ex


def _work(img: np.ndarray) -> np.ndarray:
    """Float image used for error measurement (all components, alpha included)."""
    return to_float(img).astype(np.float64)


def default_overlap(tile: int) -> int:
    return max(4, 2 * round(tile / 8))  # even, ~T/4


def default_margin(tile: int) -> int:
    return max(2, tile // 64)


DEFAULT_COLORS = 4       # C^4 = 256 tiles: the periodic share of a tiling falls with the number of
                         # distinct tiles (C = 2 cannot go below about 1/16 of the variance); docs/texture.md
AUTO_TILE_MAX = 128      # automatic tile sizes stay at or below this (build time, texture memory)


def default_tile_size(examples) -> int:
    """The tile size a build picks when none is given: the largest multiple of 16 px up to
    ``AUTO_TILE_MAX`` whose corner patch (tile + overlap) fits three times into the smallest example
    side, so that the example has room for distinct centre patches (measured in docs/texture.md).
    A single example with a structure period (:func:`structure_periods`) gets the largest multiple
    of it (and of 2) that fits instead."""
    sides = []
    for e in examples:
        a = e.color if isinstance(e, Example) else np.asarray(e)
        sides.append(min(a.shape[:2]))
    side = min(sides) if sides else 0
    if len(examples) == 1 and side > 3 * PERIOD_MIN:
        # a structured example (courses of bricks, planks, tiles): a multiple of its period, so
        # the courses run on across tile borders
        py, px = structure_periods(examples[0])
        step = math.lcm(*(p for p in (py, px, 2) if p))
        if step > 2:
            for t in range(AUTO_TILE_MAX // step * step, 0, -step):
                if t >= MIN_TILE and 3 * (t + default_overlap(t)) <= side:
                    return t
    return tile_size_for_side(side)


def tile_size_for_side(side: int) -> int:
    """The size rule of :func:`default_tile_size` alone: the largest multiple of 16 px up to
    ``AUTO_TILE_MAX`` whose corner patch fits three times into ``side`` px (else ``MIN_TILE``)."""
    for t in range(AUTO_TILE_MAX, MIN_TILE - 1, -16):
        if 3 * (t + default_overlap(t)) <= side:
            return t
    return MIN_TILE


def default_cut_band(tile: int) -> int:
    return max(4, tile // 8)


PERIOD_MIN = 8            # shortest structure period looked for (px)
PERIOD_WINDOW = 768       # structure is looked for in a central crop this large
PERIOD_STRENGTH = 0.5     # autocorrelation of the edge map at the period
PERIOD_PROMINENCE = 0.3   # ... above its lowest value between half the period and the period


def _edge_autocorrelation(g: np.ndarray, axis: int) -> np.ndarray:
    """Normalised autocorrelation along ``axis`` of the gradient magnitude across it (lines such as
    mortar or plank gaps), averaged over the other axis; lags 0 .. n-1, unbiased."""
    d = np.abs(np.diff(g, axis=axis))
    d = d - d.mean(axis=axis, keepdims=True)
    n = d.shape[axis]
    f = np.fft.rfft(d, 2 * n, axis=axis)
    a = np.fft.irfft(np.abs(f) ** 2, axis=axis).take(np.arange(n), axis=axis).mean(axis=1 - axis)
    a = a / np.arange(n, 0, -1)
    return a / (a[0] + 1e-30)


def structure_periods(example) -> tuple[int, int]:
    """The example's structure period (rows, columns) in px, 0 where it has none: the shortest lag
    whose edge-map autocorrelation is a local maximum of at least ``PERIOD_STRENGTH`` and stands
    ``PERIOD_PROMINENCE`` above the lowest value since half that lag (courses of bricks, planks or
    floor tiles; random textures and perspective photos have none)."""
    a = example.color if isinstance(example, Example) else np.asarray(example)
    # a central crop of at most PERIOD_WINDOW px a side holds every period looked for (< 1/3 of it)
    y0 = max(0, (a.shape[0] - PERIOD_WINDOW) // 2)
    x0 = max(0, (a.shape[1] - PERIOD_WINDOW) // 2)
    g = a[y0 : y0 + PERIOD_WINDOW, x0 : x0 + PERIOD_WINDOW].astype(np.float64)
    if g.ndim == 3:
        g = g[..., : min(3, g.shape[2])].mean(axis=2)
    out = []
    for axis in (0, 1):
        n = g.shape[axis]
        ac = _edge_autocorrelation(g, axis) if n > 3 * PERIOD_MIN else np.zeros(1)
        found = 0
        for lag in range(PERIOD_MIN, n // 3):
            v = ac[lag]
            if v >= PERIOD_STRENGTH and v >= ac[lag - 1] and v >= ac[lag + 1] \
                    and v - ac[lag // 2 : lag].min() >= PERIOD_PROMINENCE:
                # thin lines (a 2 px gap) give side peaks next to the period: take the strongest
                # lag close after the first one found
                found = lag + int(np.argmax(ac[lag : lag + lag // 4 + 1]))
                break
        out.append(found)
    return out[0], out[1]


def _snap_to_phase(v: int, centre: int, phase: int, period: int, last: int) -> int:
    """The patch start at or before ``v`` (else the first one after 0) whose centre ``v + centre``
    is congruent to ``phase`` modulo ``period``, at most ``last``; ``v`` itself when period is 0."""
    if not period:
        return v
    v -= (v + centre - phase) % period
    return min(v + period if v < 0 else v, last)


def _on_phase(n_rows: int, n_cols: int, period: tuple[int, int], target: tuple[int, int]) -> np.ndarray:
    """Positions (row, column) of a placement map whose row and column are congruent to ``target``
    modulo the structure period (no constraint on an axis whose period is 0)."""
    ok = np.ones((n_rows, n_cols), bool)
    if period[0]:
        ok &= ((np.arange(n_rows) - target[0]) % period[0] == 0)[:, None]
    if period[1]:
        ok &= ((np.arange(n_cols) - target[1]) % period[1] == 0)[None, :]
    return ok


HEAL_SIGMA = 3.0          # px: seam healing's Gaussian (0: pure pixel copies)
BALANCE_HARMONICS = 4    # lattice harmonics (cycles per tile) the balance evens out, weighted 1/order


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 << 30


def estimate_memory(colors: int, tile: int, gutter: int, examples: list[Example]) -> int:
    """Rough peak bytes of a build: per-tile and packed source maps (int32 x 3, twice), the atlas
    source map and up to 8 bytes per atlas pixel and channel, float64 work copies of the examples
    and their FFTs (about 4x the work copy)."""
    n_channels = 1 + len(examples[0].channels) if examples else 1
    packed = (colors * colors * tile) ** 2
    side = colors * colors * (tile + 2 * gutter)
    work = sum(e.color.shape[0] * e.color.shape[1] * e.color.shape[2] * 8 for e in examples)
    return int(packed * 12 * 2 + side * side * (12 + 8 * n_channels) + work * 5)


def build_tileset(examples, colors: int | None = None, tile_size: int | None = None, gutter: int = 0, seed: int = 0,
                  out=None, progress=None, assign: str = "balanced", overlap: int | None = None,
                  margin: int | None = None,
                  coverage_bias: float = 1.5, structure_weight: float = 0.0, cut_band: int | None = None,
                  candidates: int = 24, balance: float = 1.0, cover_weight: float = 0.5,
                  edge_patches: bool = True, structure: bool = True, corner_square: int | None = 4,
                  heal: float = HEAL_SIGMA, no_clobber: bool = False) -> TileSet:
    """Build a texture tile set; write it to ``out`` (atomically) if given. Returns the :class:`TileSet`.

    ``colors`` None: ``DEFAULT_COLORS``; ``tile_size`` None: :func:`default_tile_size` of the examples.

    ``examples``: list of :class:`Example`, paths or arrays. ``progress(stage, fraction)`` is called
    with stages "read", "corners", "edges", "tiles", "atlas", "write" and fractions in [0, 1].
    ``no_clobber``: refuse an existing ``out`` (checked before the build and again when writing).
    """
    started = time.perf_counter()
    report = progress or (lambda stage, fraction: None)
    n_colors = check_colors(DEFAULT_COLORS if colors is None else colors, 2, MAX_TEXTURE_COLORS)
    if tile_size is None:
        examples = _as_examples(examples)
        tile_size = default_tile_size(examples)
    plan = _check_parameters(n_colors, tile_size, gutter, seed, assign, overlap, margin, cut_band, candidates,
                             corner_square, (("balance", balance), ("cover_weight", cover_weight),
                                             ("coverage_bias", coverage_bias), ("structure_weight", structure_weight),
                                             ("heal", heal)))
    if out is not None:
        check_output(out, no_clobber=no_clobber)

    report("read", 0.0)
    exs = _as_examples(examples)
    names = _check_examples(exs, plan)
    rng = np.random.default_rng(int(seed))
    work, n_color = _work_images(exs, structure_weight)
    report("read", 1.0)

    # structure: with one example whose courses repeat every p px, and a tile size that is a
    # multiple of p, every patch is taken at the same phase, so the courses continue across cuts
    # and tile borders (the first corner patch sets the phase)
    periods = structure_periods(exs[0]) if (len(exs) == 1 and structure) else (0, 0)
    period = tuple(p if p and plan.tile % p == 0 else 0 for p in periods)   # the ones patches align to (0: none)

    corner_src, phase = _choose_corner_patches(work, n_color, plan, rng, period, report)
    seam_h, seam_v = _edge_seams(work, corner_src, plan, report)
    example_of_color = np.arange(plan.colors) % len(exs)
    layout = _edge_layout(plan, edge_patches, corner_square)
    edge_src, edge_cut = _choose_edge_patches(work, corner_src, plan, layout, period, phase, example_of_color, report)
    search = _centre_search(work, n_color, plan, corner_src, example_of_color, period, phase, coverage_bias,
                            cover_weight, balance)
    tile_maps, centre_src, base_region, centre_inside = _build_tiles(search, (seam_h, seam_v), corner_src, layout,
                                                                     edge_src, edge_cut, rng, report)

    packing, source_map, images, channels = _atlas(exs, names, tile_maps, base_region, centre_inside, plan, heal,
                                                   report)
    n_cells = plan.colors * plan.colors
    cell = plan.tile + 2 * plan.gutter
    meta = {
        "format": FORMAT, "version": VERSION, "colors": plan.colors, "tile_size": plan.tile, "gutter": plan.gutter,
        "cell_size": cell, "packing": packing.tolist(), "atlas_size": [n_cells * cell, n_cells * cell],
        "channels": channels,
        "sources": [{"file": Path(e.name).name, "size": [int(e.size[0]), int(e.size[1])], "sha256": e.sha256}
                    for e in exs],
        "seed": int(seed),
        "method": {
            "name": "corner-patch quilting (Efros-Freeman min-error cuts)",
            "overlap": plan.overlap, "margin": plan.margin, "corner_patch_size": plan.corner_size,
            "centre_patch_size": plan.centre_size,
            "coverage_bias": coverage_bias,
            "structure_weight": structure_weight, "assign": assign,
            "corner_patches": [{"color": k, "example": int(corner_src[k, 0]), "x": int(corner_src[k, 2]),
                                "y": int(corner_src[k, 1])} for k in range(plan.colors)],
            "centre_patches_per_example": search.counts.tolist(),
            "cut_band": int(plan.cut_band), "candidates": plan.candidates, "balance": balance,
            "cover_weight": cover_weight,
            "edge_patches": ({"strip": layout.half_width, "corner": layout.corner, "overlap": layout.overlap}
                             if layout.enabled else None),
            "heal": float(heal),
            "structure_period": [int(p) for p in periods], "structure_aligned": bool(any(period)),
            "build_seconds": round(time.perf_counter() - started, 3),
        },
        "created_by": f"corner-tiles {_version()}",
    }
    ts = TileSet(meta=meta, images=images, source_map=source_map)
    ts.tile_maps = tile_maps            # (C^4, T, T, 3) source map per tile (for tests / analysis)
    ts.seams = {"h": seam_h, "v": seam_v, "corner_src": corner_src, "centre_src": centre_src,
                "edge_src": edge_src if layout.enabled else None, "edge_cut": edge_cut if layout.enabled else None}
    if out is not None:
        report("write", 0.0)
        write_tileset(ts, out, no_clobber=no_clobber)
        report("write", 1.0)
    return ts


@dataclass(frozen=True)
class _Plan:
    """The checked build parameters and the tile geometry derived from them (all sizes in px)."""

    colors: int
    tile: int
    gutter: int
    overlap: int          # width of the band where two corner patches meet across a tile edge
    margin: int           # border strip of the tile that the centre patch leaves alone
    seam_band_start: int  # first column/row of the edge-seam band: tile / 2 - overlap / 2
    corner_size: int      # side of a corner patch: tile + overlap
    centre_size: int      # side of the centre patch: tile - 2 * margin
    cut_band: int         # the centre patch's cuts run in a band this wide along its border
    candidates: int
    assign: str

    @property
    def centre(self) -> slice:
        """The rows (and columns) of a tile that the centre patch covers."""
        return slice(self.margin, self.tile - self.margin)


def _check_parameters(colors, tile_size, gutter, seed, assign, overlap, margin, cut_band, candidates,
                      corner_square, numbers) -> _Plan:
    """The :class:`_Plan` of a build, or the :class:`CornerTilesError` that names the first bad
    parameter (``colors`` already checked; ``numbers``: (name, value) pairs that must be >= 0)."""
    try:
        tile = int(tile_size)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the tile size must be a whole number of pixels, not {tile_size!r}") from None
    if tile != tile_size or tile < MIN_TILE or tile % 2:
        raise CornerTilesError(f"the tile size must be an even number of pixels, at least {MIN_TILE}, not {tile_size}")
    gutter_px = int(gutter)
    if gutter_px != gutter or gutter_px < 0 or gutter_px > tile:
        raise CornerTilesError(f"the gutter must be between 0 and the tile size ({tile} px), not {gutter}")
    if not 0 <= int(seed) < 2 ** 32:
        raise CornerTilesError(f"the seed must be a 32-bit unsigned integer, not {seed}")
    if assign not in ("balanced", "by-color"):
        raise CornerTilesError(f'assign must be "balanced" or "by-color", not {assign!r}')
    overlap = default_overlap(tile) if overlap is None else int(overlap)
    margin = default_margin(tile) if margin is None else int(margin)
    if overlap < 2 or overlap % 2 or overlap > tile // 2:
        raise CornerTilesError(f"the overlap must be even and between 2 and {tile // 2} px, not {overlap}")
    seam_band_start = tile // 2 - overlap // 2
    ring_width = seam_band_start - margin     # room for the centre patch's cuts inside the margin
    if margin < 1 or ring_width < 2:
        raise CornerTilesError(f"the margin {margin} px leaves no room for the centre patch cut in a {tile} px tile")
    cut_band = default_cut_band(tile) if cut_band is None else int(cut_band)
    if cut_band < 2:
        raise CornerTilesError(f"the cut band must be at least 2 px, not {cut_band}")
    n_candidates = int(candidates)
    if n_candidates != candidates or n_candidates < 1:
        raise CornerTilesError(f"candidates must be a whole number of at least 1, not {candidates}")
    if corner_square is not None and (int(corner_square) != corner_square or corner_square < 0):
        raise CornerTilesError(f"the corner square must be a whole number of pixels >= 0, not {corner_square}")
    for name, value in numbers:
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise CornerTilesError(f"{name} must be a number >= 0, not {value!r}")
    return _Plan(colors=colors, tile=tile, gutter=gutter_px, overlap=overlap, margin=margin,
                 seam_band_start=seam_band_start, corner_size=tile + overlap, centre_size=tile - 2 * margin,
                 cut_band=min(ring_width, cut_band), candidates=n_candidates, assign=assign)


def _as_examples(examples) -> list[Example]:
    """The examples as :class:`Example` objects (loaded where given as paths or arrays)."""
    if not examples:
        raise CornerTilesError("at least one example image is needed")
    return [e if isinstance(e, Example) else load_example(e) for e in examples]


def _check_examples(exs: list[Example], plan: _Plan) -> list[str]:
    """Refuse examples too small for the corner patches, with differing extra channels, or too
    large for the memory available; returns the extra channels' names (sorted)."""
    side = plan.corner_size
    for e in exs:
        h, wd = e.color.shape[:2]
        if h < side or wd < side:
            raise CornerTilesError(
                f"{e.name}: the example is {wd}x{h} px, too small for {plan.tile} px tiles "
                f"(needs at least {side}x{side} px: tile size + overlap {plan.overlap}); use a smaller --tile-size")
    names = sorted(exs[0].channels)
    for e in exs[1:]:
        if sorted(e.channels) != names:
            raise CornerTilesError(
                f"{e.name}: has channels {sorted(e.channels) or 'none'} but {exs[0].name} has "
                f"{names or 'none'}; every example needs the same extra channels")
    need = estimate_memory(plan.colors, plan.tile, plan.gutter, exs)
    avail = _available_memory()
    if need > avail * 0.6:
        raise CornerTilesError(
            f"{plan.colors} colors with {plan.tile} px tiles need about {need / 2**30:.1f} GiB of memory, "
            f"only {avail / 2**30:.1f} GiB are available; use a smaller tile size")
    return names


def _work_images(exs: list[Example], structure_weight: float) -> tuple[list[np.ndarray], int]:
    """The float images the errors are measured on, and how many of their components are color
    (the rest: the luminance gradient, weighted by ``structure_weight``, when it is > 0)."""
    work = [_work(e.color) for e in exs]
    if any(wk.shape[2] != work[0].shape[2] for wk in work):  # mixed gray/RGB/RGBA: compare in RGBA
        work = [_promote(wk, 4) for wk in work]
    n_color = work[0].shape[2]
    if structure_weight > 0:
        # add the luminance gradient as extra components of the error: cuts and patch choices then
        # also have to agree on edges (mortar lines, stone outlines), not just on intensities
        work = [np.concatenate([wk, structure_weight * np.stack(np.gradient(wk.mean(axis=2)), axis=-1)], axis=2)
                for wk in work]
    return work, n_color


# 1. corner patches ------------------------------------------------------------------------------


def _plainness(work: list[np.ndarray], n_color: int, tile: int) -> list[np.ndarray]:
    """Per example and pixel: how far the local mean and contrast around it (a window of a quarter
    tile) are from the example's own, in units of its standard deviation (0: unremarkable)."""
    window = max(8, tile // 4)
    plain = []
    for wk in work:
        gray = wk[..., :n_color].mean(axis=2)
        local_mean = ndimage.uniform_filter(gray, window, mode="nearest")
        local_sd = np.sqrt(np.maximum(ndimage.uniform_filter(gray * gray, window, mode="nearest")
                                      - local_mean * local_mean, 0))
        sd = gray.std() + 1e-9
        plain.append(np.abs(local_mean - gray.mean()) / sd + np.abs(local_sd - sd) / sd)
    return plain


def _seam_misfit(patch_a: np.ndarray, patch_b: np.ndarray, plan: _Plan) -> float:
    """Squared difference in the four overlap bands where P_a and P_b meet (a west of / north of b
    and the other way round), in units of the bands' variance: how hard the seams will be."""
    tile, overlap = plan.tile, plan.overlap
    band = slice(overlap // 2, overlap // 2 + tile)
    total = 0.0
    for x, y in ((patch_a[band, tile:], patch_b[band, :overlap]), (patch_b[band, tile:], patch_a[band, :overlap]),
                 (patch_a[tile:, band], patch_b[:overlap, band]), (patch_b[tile:, band], patch_a[:overlap, band])):
        # relative to the bands' own variance: a flat, detail-poor region must not win just
        # because everything matches there (it would show as a blurry spot at every corner)
        total += float(((x - y) ** 2).mean() / (x.var() + y.var() + 1e-6))
    return total


def _corner_patch(work: list[np.ndarray], corner_src: np.ndarray, color: int, size: int) -> np.ndarray:
    e, y, x = corner_src[color]
    return work[e][y : y + size, x : x + size]


def _choose_corner_patches(work, n_color, plan: _Plan, rng, period, report):
    """One corner patch per color: (example, y0, x0) of its top-left pixel per color, and the
    structure phase (row, column) that the first patch's centre sets for all later patches.

    Content around a corner repeats wherever that color occurs, so a corner patch should be
    unremarkable: among random candidates (spread out in the example) take the one whose centre
    region has the example's own mean and contrast (no dark blotch or bright stone that would be
    seen repeating on the lattice), and whose overlap bands fit its own and the earlier patches'."""
    n_examples = len(work)
    size = plan.corner_size
    half = size // 2
    plain = _plainness(work, n_color, plan.tile)
    corner_src = np.zeros((plan.colors, 3), np.int64)
    used = {e: [] for e in range(n_examples)}
    phase = None
    for color in range(plan.colors):
        e = color % n_examples
        h, wd = work[e].shape[:2]
        cands = []   # (distance from the patches used, plainness, seam misfit, y, x)
        for _ in range(64):
            y, x = int(rng.integers(0, h - size + 1)), int(rng.integers(0, wd - size + 1))
            if phase is not None:   # the lattice point (patch centre) on the structure's phase
                y = _snap_to_phase(y, half, phase[0], period[0], h - size)
                x = _snap_to_phase(x, half, phase[1], period[1], wd - size)
            distance = min((max(abs(y - py), abs(x - px)) for py, px in used[e]), default=1e9)
            patch = work[e][y : y + size, x : x + size]
            misfit = _seam_misfit(patch, patch, plan) + sum(
                _seam_misfit(patch, _corner_patch(work, corner_src, earlier, size), plan) for earlier in range(color))
            cands.append((distance, float(plain[e][y + half, x + half]), misfit / (color + 1), y, x))
        far = [cd for cd in cands if cd[0] >= half] or [max(cands)]
        # plainness and seam fit, each in units of its median over the candidates
        median_plain = np.median([cd[1] for cd in far]) + 1e-12
        median_misfit = np.median([cd[2] for cd in far]) + 1e-12
        _, _, _, y, x = min(far, key=lambda cd: cd[1] / median_plain + cd[2] / median_misfit)
        used[e].append((y, x))
        corner_src[color] = (e, y, x)
        if phase is None:
            phase = ((y + half) % period[0] if period[0] else 0, (x + half) % period[1] if period[1] else 0)
        report("corners", (color + 1) / plan.colors)
    return corner_src, phase


# 2. edge seams ----------------------------------------------------------------------------------


def _edge_seams(work, corner_src, plan: _Plan, report):
    """The minimum-error cuts between every two corner patches across a tile edge.

    seam_h[a, b]: cut between P_a (west) and P_b (east) across a horizontal tile edge; index
    k = row + T/2 for rows in [-T/2, T/2) relative to the edge (positive = south of it); value =
    last column (within the band) taken from P_a.
    seam_v[a, b]: cut between P_a (north) and P_b (south) across a vertical edge; index k = column + T/2
    for columns relative to the edge (positive = east of it); value = last band row from P_a."""
    colors, tile, overlap = plan.colors, plan.tile, plan.overlap
    seam_h = np.zeros((colors, colors, tile), np.int64)
    seam_v = np.zeros((colors, colors, tile), np.int64)
    along = slice(overlap // 2, overlap // 2 + tile)
    n_seams = 2 * colors * colors
    done = 0
    for a in range(colors):
        for b in range(colors):
            pa = _corner_patch(work, corner_src, a, plan.corner_size)
            pb = _corner_patch(work, corner_src, b, plan.corner_size)
            seam_h[a, b] = quilt.min_cut_path(quilt.seam_cost(pa[along, tile : tile + overlap],
                                                              pb[along, 0:overlap]))   # (T, overlap)
            seam_v[a, b] = quilt.min_cut_path(quilt.seam_cost(pa[tile : tile + overlap, along].transpose(1, 0, 2),
                                                              pb[0:overlap, along].transpose(1, 0, 2)))
            done += 2
            report("edges", 0.5 * done / n_seams)
    return seam_h, seam_v


# 2b. edge patches -------------------------------------------------------------------------------
# Along each edge the border strip (the margin and the centre patch's cut band, on both sides of
# the edge) would otherwise show the two corner patches, one of only C contents at every in-tile
# position. An edge patch per edge color pair and direction (2 C^2 of them) covers the strip
# between the corners instead, cut into the two corner patches at its ends with two short
# minimum-error cuts. It depends only on the edge's two colors, so both tiles that share the edge
# show the same strip: borders stay continuous, and the strip content now varies with the pair of
# colors (C^2 contents) instead of with one color.


@dataclass(frozen=True)
class _EdgeLayout:
    """Where the edge patches go in a tile (px). An edge patch of direction 0 (a horizontal edge,
    west color a, east color b) is ``2 * half_width`` rows across the edge by ``length`` columns
    along it, starting ``corner`` px from the tile's west side; direction 1 is the same transposed."""

    half_width: int   # strip half-width: margin + cut band, so the centre covers the rest
    corner: int       # side of the corner squares left to the corner patches
    overlap: int      # overlap of an edge patch with a corner patch at each end
    length: int       # edge patch length: tile - 2 * corner
    enabled: bool

    @property
    def square(self) -> int:
        """Side of the squares where a horizontal and a vertical strip overlap (near the corners)."""
        return self.half_width - self.corner


def _edge_layout(plan: _Plan, edge_patches: bool, corner_square) -> _EdgeLayout:
    """The edge patches' layout; not ``enabled`` when asked not to or when the tile leaves no room."""
    half_width = plan.margin + plan.cut_band
    corner = min(half_width, max(plan.margin + 2, int(corner_square))) if corner_square else half_width
    overlap = max(2, plan.overlap // 2)
    length = plan.tile - 2 * corner
    enabled = bool(edge_patches) and corner + overlap <= plan.seam_band_start and length >= 2 * overlap + 4
    return _EdgeLayout(half_width=half_width, corner=corner, overlap=overlap, length=length, enabled=enabled)


def _edge_template(work, corner_src, plan: _Plan, layout: _EdgeLayout, direction: int, a: int, b: int):
    """The corner patches' content at both ends of the edge patch between colors a and b (zero
    in between), in the edge patch's frame (rows across the edge, columns along it)."""
    half, overlap, length = layout.half_width, layout.overlap, layout.length
    across = np.arange(-half, half)[:, None]
    ends = np.concatenate([np.arange(layout.corner, layout.corner + overlap),
                           np.arange(plan.tile - layout.corner - overlap, plan.tile - layout.corner)])[None, :]

    def corner_content(color, dy, dx):
        e, y, x = corner_src[color]
        return work[e][y + plan.corner_size // 2 + dy, x + plan.corner_size // 2 + dx]

    template = np.zeros((2 * half, length, work[0].shape[2]))
    across_a, along_a = np.broadcast_arrays(across, ends[:, :overlap])
    across_b, along_b = np.broadcast_arrays(across, ends[:, overlap:] - plan.tile)
    if direction == 0:   # a west, b east of a horizontal edge; rows across, columns along
        content_a, content_b = corner_content(a, across_a, along_a), corner_content(b, across_b, along_b)
    else:                # a north, b south of a vertical edge; across = columns, along rows
        content_a, content_b = corner_content(a, along_a, across_a), corner_content(b, along_b, across_b)
    template[:, :overlap] = content_a
    template[:, length - overlap :] = content_b
    return template


def _rule_out(fits: np.ndarray, py: int, px: int, radius: int) -> None:
    """Rule out (in place) the positions of a placement map within ``radius`` (Chebyshev) of (py, px)."""
    fits[max(0, py - radius) : py + radius + 1, max(0, px - radius) : px + radius + 1] = np.inf


def _away_from(fits: np.ndarray, places, radius: int) -> np.ndarray:
    """A placement map with every position within ``radius`` of ``places`` ruled out, unless that
    rules out all of them (an example too small to keep the distance: then ``fits`` as it was)."""
    free = fits.copy()
    for py, px in places:
        _rule_out(free, py, px, radius)
    return free if np.isfinite(free).any() else fits


def _edge_source(work, e: int, direction: int) -> np.ndarray:
    """The example as the edge patches of ``direction`` see it (transposed for vertical edges)."""
    return work[e] if direction == 0 else work[e].transpose(1, 0, 2)


def _edge_phase(direction: int, period, phase, layout: _EdgeLayout):
    """The structure period and target phase (row, column) of an edge patch's placement map.
    Example row/column of strip position (k, t): direction 0 (ey + k + h, ex + t), tile (k, corner + t);
    direction 1 transposed: (px + t, py + k + h), tile (corner + t, k)."""
    if direction == 0:
        return period, (phase[0] - layout.half_width, phase[1] + layout.corner)
    return period[::-1], (phase[1] - layout.half_width, phase[0] + layout.corner)


def _choose_edge_patches(work, corner_src, plan: _Plan, layout: _EdgeLayout, period, phase, example_of_color,
                         report):
    """Per direction and edge color pair: the edge patch's source (example, y0, x0; x0/y0 swapped
    for direction 1, whose source is the transposed example) and its two end cuts (last column
    from the corner patch at each end, per row across the edge). Each is the best masked-SSD fit
    on the corner patches' content at its ends that keeps a distance from the edge patches used."""
    colors, n_examples = plan.colors, len(work)
    overlap, length = layout.overlap, layout.length
    height = 2 * layout.half_width
    edge_src = np.zeros((2, colors, colors, 3), np.int64)
    edge_cut = np.zeros((2, colors, colors, 2, height), np.int64)
    if not layout.enabled:
        return edge_src, edge_cut
    ends_mask = np.zeros((height, length), bool)
    ends_mask[:, :overlap] = True
    ends_mask[:, length - overlap :] = True
    correlators = {}
    n_edges = 2 * colors * colors
    # distinct edge patches: each keeps this (Chebyshev) distance from those used before
    exclusion = [int(max(1, min(length // 2, 0.35 * math.sqrt((wk.shape[0] - height + 1) * (wk.shape[1] - length + 1)
                                                                / (n_edges + colors))))) for wk in work]
    used = {(e, d): [] for e in range(n_examples) for d in (0, 1)}
    for done, (direction, a, b) in enumerate(itertools.product((0, 1), range(colors), range(colors)), 1):
        template = _edge_template(work, corner_src, plan, layout, direction, a, b)
        allowed = (range(n_examples) if plan.assign == "balanced"
                   else sorted({int(example_of_color[a]), int(example_of_color[b])}))
        best = None     # (fit, example, y0, x0)
        for e in allowed:
            if (e, direction) not in correlators:
                correlators[(e, direction)] = quilt.Correlator(_edge_source(work, e, direction), ends_mask)
            fits = correlators[(e, direction)].relative_ssd(template)
            if any(period):
                fits = np.where(_on_phase(*fits.shape, *_edge_phase(direction, period, phase, layout)), fits, np.inf)
            fits = _away_from(fits, used[(e, direction)], exclusion[e])
            f = int(np.argmin(fits))
            if best is None or fits.flat[f] < best[0]:
                best = (float(fits.flat[f]), e, *divmod(f, fits.shape[1]))
        _, e, py, px = best
        used[(e, direction)].append((py, px))
        edge_src[direction, a, b] = (e, py, px)
        window = _edge_source(work, e, direction)[py : py + height, px : px + length]
        # corner patch kept before the cut, edge patch after it (at each end)
        edge_cut[direction, a, b, 0] = quilt.min_cut_path(quilt.seam_cost(template[:, :overlap], window[:, :overlap]))
        edge_cut[direction, a, b, 1] = quilt.min_cut_path(
            quilt.seam_cost(template[:, ::-1][:, :overlap], window[:, ::-1][:, :overlap]))
        report("edges", 0.5 + 0.5 * done / n_edges)
    return edge_src, edge_cut


# 3. tiles ---------------------------------------------------------------------------------------


def _corner_source_map(corners, plan: _Plan, seam_h, seam_v, corner_src):
    """A tile's source map (example, y, x arrays, T x T) from its four corner patches alone, split
    by the edge seams: which corner patch each pixel shows, and where in the example."""
    nw, sw, se, ne = corners
    tile = plan.tile
    rows = np.arange(tile)[:, None]
    cols = np.arange(tile)[None, :]
    seam_index = (np.arange(tile) + tile // 2) % tile     # seam index of a row / column of the tile
    north_half = np.arange(tile) < tile // 2
    cut_west_east = np.where(north_half, seam_h[nw, ne][seam_index], seam_h[sw, se][seam_index])[:, None]  # per row
    cut_north_south = np.where(north_half, seam_v[nw, sw][seam_index], seam_v[ne, se][seam_index])[None, :]  # per col
    west = cols <= plan.seam_band_start + cut_west_east
    north = rows <= plan.seam_band_start + cut_north_south
    corner = np.where(north, np.where(west, nw, ne), np.where(west, sw, se))
    row0 = np.where(north, 0, tile)     # the tile row / column of the corner patch's centre
    col0 = np.where(west, 0, tile)
    src = corner_src[corner]                                        # (T, T, 3)
    map_e = src[..., 0].copy()
    map_y = src[..., 1] + rows - row0 + plan.corner_size // 2
    map_x = src[..., 2] + cols - col0 + plan.corner_size // 2
    return map_e, map_y, map_x


def _edge_strip(edge_src, edge_cut, layout: _EdgeLayout, direction, a, b, across, start):
    """Where one edge patch covers the tile, and its source there: (slices, take, e, ys, xs).
    ``across``: the strip's rows (direction 0) or columns (1) in the edge patch's frame; ``start``:
    the first of them in the tile."""
    half, corner, length = layout.half_width, layout.corner, layout.length
    along = np.arange(length)
    e, py, px = edge_src[direction, a, b]
    cut_start = edge_cut[direction, a, b, 0][across][:, None]
    cut_end = edge_cut[direction, a, b, 1][across][:, None]
    take = (along[None, :] > cut_start) & ((length - 1 - along)[None, :] > cut_end)   # (half, length)
    ys = py + across[:, None] + 0 * along[None, :]
    xs = px + along[None, :] + 0 * across[:, None]
    if direction == 0:
        return (slice(start, start + half), slice(corner, corner + length)), take, e, ys, xs
    # transposed source: example row = along, column = across
    return (slice(corner, corner + length), slice(start, start + half)), take.T, e, xs.T, ys.T


def _paint_strip(maps, strip):
    """Write an :func:`_edge_strip` into the source map arrays ``maps`` (example, y, x), in place."""
    where, take, e, ys, xs = strip
    for arr, value in zip(maps, (e, ys, xs)):
        sub = arr[where]
        sub[take] = value if np.isscalar(value) or np.ndim(value) == 0 else value[take]


# the four corners in the frame of the NW one: (top strip index, side strip index, flip rows, flip cols)
_CORNER_FRAMES = ((0, 2, False, False), (0, 3, False, True), (1, 2, True, False), (1, 3, True, True))


def _overlay_edge_patches(maps, corners, work, tile: int, layout: _EdgeLayout, edge_src, edge_cut):
    """Put the four edge patches of a tile over its corner-patch source map ``maps`` (in place).
    Where a horizontal and a vertical strip overlap (near the corners) a staircase cut between
    them decides, so each edge's pixels stay its own strip's."""
    nw, sw, se, ne = corners
    half = layout.half_width
    north_rows = np.arange(0, half) + half
    south_rows = np.arange(tile - half, tile) - tile + half
    strips = [_edge_strip(edge_src, edge_cut, layout, 0, nw, ne, north_rows, 0),
              _edge_strip(edge_src, edge_cut, layout, 0, sw, se, south_rows, tile - half),
              _edge_strip(edge_src, edge_cut, layout, 1, nw, sw, north_rows, 0),
              _edge_strip(edge_src, edge_cut, layout, 1, ne, se, south_rows, tile - half)]
    square = layout.square
    if square <= 0:
        for strip in strips:
            _paint_strip(maps, strip)
        return
    layers = []     # each strip alone over the corner patches
    for strip in strips:
        layer = tuple(arr.copy() for arr in maps)
        _paint_strip(layer, strip)
        layers.append(layer)
    for strip in strips:
        _paint_strip(maps, strip)          # horizontal first, vertical over them
    span = np.arange(layout.corner - 1, half + 1)          # the square and one pixel around it, NW frame
    for top_i, side_i, flip_rows, flip_cols in _CORNER_FRAMES:
        rows = tile - 1 - span if flip_rows else span
        cols = tile - 1 - span if flip_cols else span
        side_px, top_px = (_gather(work, *(arr[np.ix_(rows, cols)] for arr in layer))
                           for layer in (layers[side_i], layers[top_i]))
        cut = quilt.staircase_cut(side_px[1:-1, 1:-1], top_px[1:-1, 1:-1], side_px[1:-1, 0], top_px[0, 1:-1],
                                  side_px[-1, 1:-1], top_px[1:-1, -1])
        pick_side = np.arange(square)[None, :] < cut[:, None]                  # (square, square), NW frame
        in_square = np.ix_(rows[1:-1], cols[1:-1])
        for arr, side_arr, top_arr in zip(maps, layers[side_i], layers[top_i]):
            arr[in_square] = np.where(pick_side, side_arr[in_square], top_arr[in_square])


@dataclass
class _CentreSearch:
    """What choosing the centre patches needs: the settings, fixed measures of the examples, and
    the running state that each choice updates (patches used, per-example counts, balance)."""

    plan: _Plan
    work: list
    n_color: int
    example_of_color: np.ndarray
    period: tuple               # structure period (rows, columns), 0: none
    phase: tuple                # structure phase that the first corner patch set
    coverage_bias: float
    cover_weight: float
    balance: float
    ring: np.ndarray            # (L, L): the cut band along the centre patch's border
    correlators: list           # masked SSD on the ring, per example
    exclusion: list             # per example: (Chebyshev) distance a centre keeps from used ones
    spread: int                 # distance between the candidates of one tile
    corner_places: dict         # per example: centre-patch positions the corner patches cover
    neighbour_err: float        # what a cut is measured against: the example's neighbour differences
    mean_color: np.ndarray
    harmonics: np.ndarray       # (2 * BALANCE_HARMONICS + 1, T): lattice harmonics along one axis
    harm_keep: np.ndarray       # one of each conjugate pair, per color component
    harm_weight: np.ndarray
    quota: np.ndarray
    counts: np.ndarray
    used: dict
    balance_sum: np.ndarray
    tile_energy: list


def _centre_search(work, n_color, plan: _Plan, corner_src, example_of_color, period, phase, coverage_bias: float,
                   cover_weight: float, balance: float) -> _CentreSearch:
    """The centre patch search before the first tile: its measures of the examples, no patch used."""
    tile, size = plan.tile, plan.centre_size
    n_examples, n_tiles = len(work), plan.colors ** 4
    ring = np.ones((size, size), bool)
    ring[plan.cut_band : size - plan.cut_band, plan.cut_band : size - plan.cut_band] = False
    # distinct centres: every centre keeps this (Chebyshev) distance from the centres used before
    # and from the corner patches, chosen so that all tiles' centres fit into the example
    per_example = n_tiles / n_examples if plan.assign == "balanced" else n_tiles
    exclusion = []
    for wk in work:
        room = (wk.shape[0] - size + 1) * (wk.shape[1] - size + 1)
        exclusion.append(int(max(1, min(size // 2, 0.35 * math.sqrt(room / (per_example + plan.colors))))))
    corner_places = {e: [tuple(corner_src[color, 1:] + (plan.corner_size - size) // 2)
                         for color in range(plan.colors) if corner_src[color, 0] == e]
                     for e in range(n_examples)}
    neighbour_err = float(np.mean([0.5 * (((wk[1:] - wk[:-1]) ** 2).sum(axis=2).mean()
                                          + ((wk[:, 1:] - wk[:, :-1]) ** 2).sum(axis=2).mean())
                                   for wk in work])) + 1e-12
    mean_color = np.mean([wk[..., :n_color].reshape(-1, n_color).mean(axis=0) for wk in work], axis=0)
    orders = np.arange(-BALANCE_HARMONICS, BALANCE_HARMONICS + 1)
    harmonics = np.exp(-2j * np.pi * orders[:, None] * (np.arange(tile)[None, :] + 0.5) / tile) / tile
    fy, fx = np.meshgrid(orders, orders, indexing="ij")
    harm_keep = np.tile(((fy > 0) | ((fy == 0) & (fx > 0))).ravel(), n_color)   # one of each conjugate pair
    # lower harmonics weigh more (1 / order): they are what shows from farther away
    harm_weight = np.tile((1.0 / np.maximum(np.maximum(abs(fy), abs(fx)), 1)).ravel(), n_color)[harm_keep]
    quota = np.full(n_examples, math.ceil(n_tiles / n_examples) if plan.assign == "balanced" else n_tiles)
    return _CentreSearch(
        plan=plan, work=work, n_color=n_color, example_of_color=example_of_color, period=period, phase=phase,
        coverage_bias=coverage_bias, cover_weight=cover_weight, balance=balance,
        ring=ring, correlators=[quilt.Correlator(wk, ring) for wk in work],
        exclusion=exclusion, spread=max(2, size // 16), corner_places=corner_places, neighbour_err=neighbour_err,
        mean_color=mean_color, harmonics=harmonics, harm_keep=harm_keep, harm_weight=harm_weight, quota=quota,
        counts=np.zeros(n_examples, np.int64), used={e: [] for e in range(n_examples)},
        balance_sum=np.zeros(int(harm_keep.sum()), complex), tile_energy=[])


def _centre_candidates(search: _CentreSearch, template, corners) -> list:
    """The best masked-SSD fits (ssd, example, y0, x0) of a tile's centre ``template`` on the cut
    band, at most ``candidates`` of them: among positions that keep a distance from every centre
    already used (so each in-tile position shows different content in different tiles) and from
    the corner patches, each a local minimum at least ``spread`` px from the others (the best
    positions of a smooth texture come in clusters of near-identical patches)."""
    plan, period, phase = search.plan, search.period, search.phase
    allowed = [e for e in range(len(search.work)) if search.counts[e] < search.quota[e]]
    if plan.assign == "by-color":
        allowed = sorted({int(search.example_of_color[color]) for color in corners})
    cands = []
    for e in allowed:
        fits = search.correlators[e].relative_ssd(template)
        if any(period):     # tile row m <-> centre row 0: py - m on the phase
            fits = np.where(_on_phase(*fits.shape, period, (phase[0] + plan.margin, phase[1] + plan.margin)),
                            fits, np.inf)
        fits = _away_from(fits, search.used[e] + search.corner_places[e], search.exclusion[e])
        for _ in range(plan.candidates):
            f = int(np.argmin(fits))
            value = float(fits.flat[f])
            if not np.isfinite(value):
                break
            py, px = divmod(f, fits.shape[1])
            cands.append((value, e, py, px))
            _rule_out(fits, py, px, search.spread)
    cands.sort()
    return cands[: plan.candidates]


def _side_cut_cost(err, outside, inside, norm, coverage_bias: float, band: int):
    """Cut cost along one side of the centre patch. ``err`` (n, along, depth): per-pixel error;
    ``outside``, ``inside`` (n, along, depth + 1, K): the base and candidate content. A cut after
    depth p shows the pixel pair (outside[p], inside[p + 1]): its own squared difference counts,
    plus both pixels' errors (Kwatra et al. 2003's seam cost), plus the bias outwards."""
    shown = ((outside[:, :, :-1] - inside[:, :, 1:]) ** 2).sum(axis=3) / norm
    return quilt.pair_cost(err) + shown + coverage_bias * np.arange(err.shape[-1]) / band


def _cut_in_centres(search: _CentreSearch, base, template, cands):
    """Every candidate cut into the tile with four minimum-error cuts in the cut band: the
    candidates' masks (n, L, L) of where they show, the composed tiles (n, T, T, K) and the masks
    of where they show in the tile (n, T, T)."""
    plan = search.plan
    size, band, centre = plan.centre_size, plan.cut_band, plan.centre
    n = len(cands)
    patches = np.stack([search.work[e][py : py + size, px : px + size] for _, e, py, px in cands])   # (n, L, L, K)
    err = ((template[None] - patches) ** 2).sum(axis=3)                                                # (n, L, L)
    norm = err[:, search.ring].mean(axis=1)[:, None, None] + 1e-12
    err = err / norm
    outside = np.broadcast_to(template[None], patches.shape)
    swap = (0, 2, 1, 3)

    def cost(e, o, i):
        return _side_cut_cost(e, o, i, norm, search.coverage_bias, band)

    # the four sides' cuts in one batched DP: north and south (a row per column), west and east
    # (a column per row), each side's depth counted from the centre patch's border
    paths = quilt.min_cut_paths(np.concatenate([
        cost(err[:, :band, :].transpose(0, 2, 1), outside[:, :band + 1].transpose(swap),
             patches[:, :band + 1].transpose(swap)),
        cost(err[:, ::-1][:, :band, :].transpose(0, 2, 1), outside[:, ::-1][:, :band + 1].transpose(swap),
             patches[:, ::-1][:, :band + 1].transpose(swap)),
        cost(err[:, :, :band], outside[:, :, :band + 1], patches[:, :, :band + 1]),
        cost(err[:, :, ::-1][:, :, :band], outside[:, :, ::-1][:, :, :band + 1],
             patches[:, :, ::-1][:, :, :band + 1])]))
    cut_n, cut_s, cut_w, cut_e = paths.reshape(4, n, size)
    depth = np.arange(size)
    inside = np.ones((n, size, size), bool)
    inside &= depth[None, :, None] > cut_n[:, None, :]
    inside &= (size - 1 - depth)[None, :, None] > cut_s[:, None, :]
    inside &= depth[None, None, :] > cut_w[:, :, None]
    inside &= (size - 1 - depth)[None, None, :] > cut_e[:, :, None]
    composed = np.repeat(base[None], n, axis=0)                                          # (n, T, T, K)
    sub = composed[:, centre, centre]
    sub[inside] = patches[inside]
    own = np.zeros((n, plan.tile, plan.tile), bool)
    own[:, centre, centre] = inside
    return inside, composed, own


def _cut_error(composed, own, neighbour_err: float) -> np.ndarray:
    """Per candidate: the mean squared difference of the pixel pairs across its cuts, in units of
    the example's own neighbour differences."""
    n = len(composed)
    total = np.zeros(n)
    n_cross = np.zeros(n)
    for axis in (1, 2):
        before = [slice(None)] * 3
        after = [slice(None)] * 3
        before[axis], after[axis] = slice(None, -1), slice(1, None)
        cross = own[tuple(before)] != own[tuple(after)]
        diff = ((composed[tuple(before)] - composed[tuple(after)]) ** 2).sum(axis=3)
        total += (diff * cross).sum(axis=(1, 2))
        n_cross += cross.sum(axis=(1, 2))
    return total / np.maximum(n_cross, 1) / neighbour_err


def _lattice_harmonics(search: _CentreSearch, composed) -> np.ndarray:
    """Per candidate: the weighted Fourier coefficients of its tile at the lowest lattice harmonics
    (the mean tile of a tiling is the periodic part of the texture, and its low harmonics are the
    lattice seen from afar)."""
    deviation = composed[..., : search.n_color] - search.mean_color                   # (n, T, T, colors)
    coefficients = search.harmonics @ deviation.transpose(0, 3, 1, 2) @ search.harmonics.T
    return coefficients.reshape(len(composed), -1)[:, search.harm_keep] * search.harm_weight


def _pick_centre(search: _CentreSearch, composed, own, rng):
    """The candidate a tile takes, scored by its cut error, the share of the tile the shared
    corner/edge content still covers, and the growth of the low-frequency imbalance (greedy vector
    balancing keeps the running sum of the harmonics small); returns (index, its harmonics)."""
    cut_err = _cut_error(composed, own, search.neighbour_err)
    cover = own.mean(axis=(1, 2))
    harmonics = _lattice_harmonics(search, composed)
    running = search.balance_sum
    grow = (np.abs(running[None] + harmonics) ** 2).sum(axis=1) - float((np.abs(running) ** 2).sum())
    energy = float(np.median((np.abs(harmonics) ** 2).sum(axis=1))) + 1e-12
    search.tile_energy.append(energy)
    score = cut_err + search.cover_weight * (1 - cover) + search.balance * grow / np.median(search.tile_energy)
    score = score + 1e-9 * rng.random(len(composed))
    best = int(np.argmin(score))
    return best, harmonics[best]


def _take_centre(search: _CentreSearch, tile_map, shown, e: int, py: int, px: int, harmonics) -> None:
    """Show the centre patch at (py, px) of example ``e`` where ``shown`` (L, L) in a tile's source
    map (T, T, 3; in place), and count it in the search state."""
    search.balance_sum += harmonics
    search.counts[e] += 1
    search.used[e].append((py, px))
    offsets = np.arange(search.plan.centre_size)
    sub = tile_map[search.plan.centre, search.plan.centre]
    sub[shown, 0] = e
    ys, xs = np.broadcast_arrays(py + offsets[:, None], px + offsets[None, :])
    sub[shown, 1] = ys[shown]
    sub[shown, 2] = xs[shown]


def _build_tiles(search: _CentreSearch, seams, corner_src, layout: _EdgeLayout, edge_src, edge_cut, rng, report):
    """Every tile's source map, in a random order: its corner patches split by the edge seams, its
    edge patches, and the centre patch it picks (cut in, scored by what the tile then looks like).
    Returns the tile maps (C^4, T, T, 3), the centre patches' sources (C^4, 3), and per tile the
    base map under the centre patch (C^4, L, L, 3) and where the centre patch shows (C^4, L, L)."""
    plan, work = search.plan, search.work
    tile, size, centre = plan.tile, plan.centre_size, plan.centre
    n_tiles = plan.colors ** 4
    tile_maps = np.zeros((n_tiles, tile, tile, 3), np.int32)
    centre_src = np.zeros((n_tiles, 3), np.int64)
    order = rng.permutation(n_tiles)
    base_region = np.zeros((n_tiles, size, size, 3), np.int32)
    centre_inside = np.zeros((n_tiles, size, size), bool)
    for done, t in enumerate(order):
        corners = tuple(int(v) for v in tile_corners(t, plan.colors))
        maps = _corner_source_map(corners, plan, *seams, corner_src)
        if layout.enabled:
            _overlay_edge_patches(maps, corners, work, tile, layout, edge_src, edge_cut)
        base = _gather(work, *maps)
        template = base[centre, centre]
        cands = _centre_candidates(search, template, corners)
        inside, composed, own = _cut_in_centres(search, base, template, cands)
        k, harmonics = _pick_centre(search, composed, own, rng)
        _, e, py, px = cands[k]
        centre_src[t] = (e, py, px)
        tile_map = np.stack(maps, axis=-1).astype(np.int32)
        base_region[t] = tile_map[centre, centre]
        centre_inside[t] = inside[k]
        _take_centre(search, tile_map, inside[k], e, py, px, harmonics)
        tile_maps[t] = tile_map
        report("tiles", (done + 1) / n_tiles)
    return tile_maps, centre_src, base_region, centre_inside


# 4. atlas ---------------------------------------------------------------------------------------


def _lay_out(per_tile: np.ndarray, packing: np.ndarray, gutter: int) -> np.ndarray:
    """Per-tile arrays (tiles, T, T, K) laid out as the atlas: tiles in the packing's cells, each
    with a gutter of the neighbouring content of the toroidal packing."""
    n, tile = len(packing), per_tile.shape[1]
    full = per_tile[packing].transpose(0, 2, 1, 3, 4).reshape(n * tile, n * tile, per_tile.shape[3])
    idx = (np.arange(n)[:, None] * tile + np.arange(-gutter, tile + gutter)[None, :]).ravel() % (n * tile)
    return full[np.ix_(idx, idx)]


def _atlas(exs, names, tile_maps, base_region, centre_inside, plan: _Plan, heal: float, report):
    """The atlas: the packing, its source map, and per channel its image and its tileset.json entry."""
    packing = np.asarray(get_packing(plan.colors))
    source_map = _lay_out(tile_maps, packing, plan.gutter)
    report("atlas", 0.3)
    images, channels = {}, []
    heal_geo = _heal_geometry(centre_inside, heal) if heal > 0 else None
    for k, name in enumerate(["color"] + names):
        images[name], entry = _channel_image(name, exs, source_map, tile_maps, base_region, heal_geo, plan, packing,
                                             heal)
        channels.append(entry)
        report("atlas", 0.3 + 0.7 * (k + 1) / (len(names) + 1))
    return packing, source_map, images, channels


def _channel_image(name, exs, source_map, tile_maps, base_region, heal_geo, plan: _Plan, packing, heal: float):
    """One channel's atlas image, read through the source map (and healed), and its channel entry."""
    srcs = [e.color if name == "color" else e.channels[name] for e in exs]
    depth = 16 if any(s.dtype == np.uint16 for s in srcs) else 8
    comps = max(s.shape[2] for s in srcs)
    if comps == 2:
        comps = 4
    dtype = np.uint16 if depth == 16 else np.uint8
    srcs = [_promote_int(s, comps, depth) for s in srcs]
    img = _gather(srcs, source_map[..., 0], source_map[..., 1], source_map[..., 2], dtype)
    if heal > 0:
        offsets = _heal_offsets(srcs, tile_maps, base_region, heal_geo, plan.margin, heal)   # (tiles, T, T, comps)
        top = 65535 if depth == 16 else 255
        img = np.clip(np.rint(img + _lay_out(offsets, packing, plan.gutter)), 0, top).astype(dtype)
    entry = {"name": name, "file": f"{name}.png", "colorspace": colorspace_for(name),
             "bit_depth": depth, "components": int(comps)}
    return img, entry


def _gather(sources, e, y, x, dtype=np.float64) -> np.ndarray:
    """Pixels named by a source map: ``sources[e][y, x]`` per element of the (same-shaped) index
    arrays, for several examples at once; result shape ``e.shape + (components,)``."""
    out = np.empty(np.shape(e) + (sources[0].shape[2],), dtype)
    for k in np.unique(e):
        sel = e == k
        out[sel] = sources[k][y[sel], x[sel]]
    return out


def _heal_geometry(centre_inside, sigma: float) -> list:
    """Per tile, what seam healing needs of the centre patch's shape alone (shared by every
    channel): its cut pixels, their Gaussian weight and the fade with the distance from the cut."""
    geo = []
    for inside in centre_inside:
        if not inside.any():
            geo.append(None)
            continue
        cut = inside & ~ndimage.binary_erosion(inside)
        w = np.maximum(ndimage.gaussian_filter(cut.astype(np.float64), sigma), 1e-9)
        fade = np.where(inside, np.exp(-(ndimage.distance_transform_edt(inside) / (2 * sigma)) ** 2), 0.0)
        geo.append((cut, w, fade))
    return geo


def _heal_offsets(srcs, tile_maps, base_region, geometry, m: int, sigma: float) -> np.ndarray:
    """Seam healing: a smooth additive offset over each tile's centre patch that takes up the
    mismatch along its cut, so no brightness or color step shows there (after Perez et al. 2003's
    seamless cloning, with a normalised Gaussian instead of a Poisson solve).

    At the centre's own pixels next to its cut the mismatch is (base content - centre content),
    both known there. It is spread by a Gaussian of ``sigma`` px normalised by the cut's weight
    (``G*(delta * cut) / G*cut``) and faded out with the distance from the cut, exp(-(d/2 sigma)^2),
    so only the patch's low-frequency mismatch is corrected and its detail stays as it was. The
    border strips (margin) are never touched: borders stay identical for all tiles.
    ``geometry``: :func:`_heal_geometry` of the centre patches.
    Returns float offsets (tiles, T, T, components) in the channel's integer units."""
    n, T = tile_maps.shape[:2]
    comps = srcs[0].shape[2]
    out = np.zeros((n, T, T, comps), np.float32)
    for t, geo in enumerate(geometry):
        if geo is None:
            continue
        cut, w, fade = geo
        cand = _gather(srcs, *np.moveaxis(tile_maps[t, m : T - m, m : T - m], -1, 0))
        base = _gather(srcs, *np.moveaxis(base_region[t], -1, 0))
        for k in range(comps):
            o = ndimage.gaussian_filter((base[..., k] - cand[..., k]) * cut, sigma) / w
            out[t, m : T - m, m : T - m, k] = o * fade
    return out


def _promote(wk: np.ndarray, comps: int) -> np.ndarray:
    k = wk.shape[2]
    if k == comps:
        return wk
    if k == 1:
        wk = np.repeat(wk, 3, axis=2)
    if wk.shape[2] == 3 and comps == 4:
        wk = np.concatenate([wk, np.ones(wk.shape[:2] + (1,))], axis=2)
    return wk


def _promote_int(s: np.ndarray, comps: int, depth: int) -> np.ndarray:
    if depth == 16 and s.dtype == np.uint8:
        s = s.astype(np.uint16) * 257
    k = s.shape[2]
    if k == comps:
        return s
    if k == 1:
        s = np.repeat(s, 3, axis=2)
    if s.shape[2] == 3 and comps == 4:
        top = 65535 if s.dtype == np.uint16 else 255
        s = np.concatenate([s, np.full(s.shape[:2] + (1,), top, s.dtype)], axis=2)
    return s
