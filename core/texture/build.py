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
7. **Atlas.** Tiles are laid out in the packing (core.packing); the gutter copies the real
   neighbouring content of the toroidal packing.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from ..errors import CornerTilesError
from ..packing import get_packing
from ..tiles import check_colors, tile_corners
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
MAX_TEXTURE_COLORS = 4  # corner colors a texture tile set may have (tilings and packings: core.tiles.MAX_COLORS = 8)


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
    t0 = time.perf_counter()
    report = progress or (lambda stage, fraction: None)
    c = check_colors(DEFAULT_COLORS if colors is None else colors, 2, MAX_TEXTURE_COLORS)
    if tile_size is None:
        if not examples:
            raise CornerTilesError("at least one example image is needed")
        examples = [e if isinstance(e, Example) else load_example(e) for e in examples]
        tile_size = default_tile_size(examples)
    try:
        T = int(tile_size)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the tile size must be a whole number of pixels, not {tile_size!r}") from None
    if T != tile_size or T < MIN_TILE or T % 2:
        raise CornerTilesError(f"the tile size must be an even number of pixels, at least {MIN_TILE}, not {tile_size}")
    G = int(gutter)
    if G != gutter or G < 0 or G > T:
        raise CornerTilesError(f"the gutter must be between 0 and the tile size ({T} px), not {gutter}")
    if not 0 <= int(seed) < 2 ** 32:
        raise CornerTilesError(f"the seed must be a 32-bit unsigned integer, not {seed}")
    if assign not in ("balanced", "by-color"):
        raise CornerTilesError(f'assign must be "balanced" or "by-color", not {assign!r}')
    ov = default_overlap(T) if overlap is None else int(overlap)
    m = default_margin(T) if margin is None else int(margin)
    if ov < 2 or ov % 2 or ov > T // 2:
        raise CornerTilesError(f"the overlap must be even and between 2 and {T // 2} px, not {ov}")
    b0 = T // 2 - ov // 2           # first column/row of the edge-seam band
    w = b0 - m                      # width of the centre patch's cut ring
    if m < 1 or w < 2:
        raise CornerTilesError(f"the margin {m} px leaves no room for the centre patch cut in a {T} px tile")
    S = T + ov                      # corner patch size
    cut_band = default_cut_band(T) if cut_band is None else int(cut_band)
    if cut_band < 2:
        raise CornerTilesError(f"the cut band must be at least 2 px, not {cut_band}")
    n_cand = int(candidates)
    if n_cand != candidates or n_cand < 1:
        raise CornerTilesError(f"candidates must be a whole number of at least 1, not {candidates}")
    if corner_square is not None and (int(corner_square) != corner_square or corner_square < 0):
        raise CornerTilesError(f"the corner square must be a whole number of pixels >= 0, not {corner_square}")
    for name, v in (("balance", balance), ("cover_weight", cover_weight), ("coverage_bias", coverage_bias),
                    ("structure_weight", structure_weight), ("heal", heal)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise CornerTilesError(f"{name} must be a number >= 0, not {v!r}")
    L = T - 2 * m                   # centre patch size

    if out is not None:
        check_output(out, no_clobber=no_clobber)
    report("read", 0.0)
    if not examples:
        raise CornerTilesError("at least one example image is needed")
    exs = [e if isinstance(e, Example) else load_example(e) for e in examples]
    for e in exs:
        h, wd = e.color.shape[:2]
        if h < S or wd < S:
            raise CornerTilesError(
                f"{e.name}: the example is {wd}x{h} px, too small for {T} px tiles "
                f"(needs at least {S}x{S} px: tile size + overlap {ov}); use a smaller --tile-size")
    names = sorted(exs[0].channels)
    for e in exs[1:]:
        if sorted(e.channels) != names:
            raise CornerTilesError(
                f"{e.name}: has channels {sorted(e.channels) or 'none'} but {exs[0].name} has "
                f"{names or 'none'}; every example needs the same extra channels")
    need = estimate_memory(c, T, G, exs)
    avail = _available_memory()
    if need > avail * 0.6:
        raise CornerTilesError(
            f"{c} colors with {T} px tiles need about {need / 2**30:.1f} GiB of memory, "
            f"only {avail / 2**30:.1f} GiB are available; use a smaller tile size")
    E = len(exs)
    rng = np.random.default_rng(int(seed))
    work = [_work(e.color) for e in exs]
    K = work[0].shape[2]
    if any(wk.shape[2] != K for wk in work):  # mixed gray/RGB/RGBA: compare in RGBA
        work = [_promote(wk, 4) for wk in work]
    k_color = work[0].shape[2]
    if structure_weight > 0:
        # add the luminance gradient as extra components of the error: cuts and patch choices then
        # also have to agree on edges (mortar lines, stone outlines), not just on intensities
        work = [np.concatenate([wk, structure_weight * np.stack(np.gradient(wk.mean(axis=2)), axis=-1)], axis=2)
                for wk in work]
    K = work[0].shape[2]
    report("read", 1.0)

    # structure: with one example whose courses repeat every p px, and a tile size that is a
    # multiple of p, every patch is taken at the same phase, so the courses continue across cuts
    # and tile borders (the first corner patch sets the phase)
    periods = structure_periods(exs[0]) if (E == 1 and structure) else (0, 0)
    period = tuple(p if p and T % p == 0 else 0 for p in periods)
    phase = None

    # 1. corner patches -------------------------------------------------------------------------
    corner_src = np.zeros((c, 3), np.int64)  # example, y0, x0 (top-left of the S x S patch)
    # Content around a corner repeats wherever that color occurs, so a corner patch should be
    # unremarkable: among random candidates (spread out in the example) take the one whose centre
    # region has the example's own mean and contrast (no dark blotch or bright stone that would be
    # seen repeating on the lattice).
    used = {k: [] for k in range(E)}
    q = max(8, T // 4)
    plain = []
    for wk in work:
        g = wk[..., :k_color].mean(axis=2)
        mu = ndimage.uniform_filter(g, q, mode="nearest")
        sd = np.sqrt(np.maximum(ndimage.uniform_filter(g * g, q, mode="nearest") - mu * mu, 0))
        gs = g.std() + 1e-9
        plain.append(np.abs(mu - g.mean()) / gs + np.abs(sd - gs) / gs)
    band = slice(ov // 2, ov // 2 + T)

    def fit(pa, pb):
        """Squared difference in the four overlap bands where P_a and P_b meet (a west of / north
        of b and the other way round), in units of the bands' variance: how hard the seams will be."""
        total = 0.0
        for x, y in ((pa[band, T:], pb[band, :ov]), (pb[band, T:], pa[band, :ov]),
                     (pa[T:, band], pb[:ov, band]), (pb[T:, band], pa[:ov, band])):
            # relative to the bands' own variance: a flat, detail-poor region must not win just
            # because everything matches there (it would show as a blurry spot at every corner)
            total += float(((x - y) ** 2).mean() / (x.var() + y.var() + 1e-6))
        return total

    for col in range(c):
        e = col % E
        h, wd = exs[e].color.shape[:2]
        cands = []
        for _ in range(64):
            y, x = int(rng.integers(0, h - S + 1)), int(rng.integers(0, wd - S + 1))
            if phase is not None:   # the lattice point (patch centre) on the structure's phase
                y = _snap_to_phase(y, S // 2, phase[0], period[0], h - S)
                x = _snap_to_phase(x, S // 2, phase[1], period[1], wd - S)
            d = min((max(abs(y - py), abs(x - px)) for py, px in used[e]), default=1e9)
            pc = work[e][y : y + S, x : x + S]
            seam = fit(pc, pc) + sum(fit(pc, work[k_e][k_y : k_y + S, k_x : k_x + S])
                                     for k_e, k_y, k_x in corner_src[:col])
            cands.append((d, float(plain[e][y + S // 2, x + S // 2]), seam / (col + 1), y, x))
        far = [cd for cd in cands if cd[0] >= S // 2] or [max(cands)]
        # plainness and seam fit, each in units of its median over the candidates
        mp = np.median([cd[1] for cd in far]) + 1e-12
        ms = np.median([cd[2] for cd in far]) + 1e-12
        _, _, _, y, x = min(far, key=lambda cd: cd[1] / mp + cd[2] / ms)
        used[e].append((y, x))
        corner_src[col] = (e, y, x)
        if phase is None:
            phase = ((y + S // 2) % period[0] if period[0] else 0, (x + S // 2) % period[1] if period[1] else 0)
        report("corners", (col + 1) / c)

    def patch(col):
        e, y, x = corner_src[col]
        return work[e][y : y + S, x : x + S]

    # 2. edge seams ----------------------------------------------------------------------------
    # seam_h[a, b]: cut between P_a (west) and P_b (east) across a horizontal tile edge; index
    # k = rr + T/2 for rows rr in [-T/2, T/2) relative to the edge (positive = south of it); value =
    # last column (within the band) taken from P_a.
    # seam_v[a, b]: cut between P_a (north) and P_b (south) across a vertical edge; index k = qq + T/2
    # for columns qq relative to the edge (positive = east of it); value = last band row from P_a.
    seam_h = np.zeros((c, c, T), np.int64)
    seam_v = np.zeros((c, c, T), np.int64)
    rows = slice(ov // 2, ov // 2 + T)
    n_pairs = 2 * c * c
    done = 0
    for a in range(c):
        for b in range(c):
            pa, pb = patch(a), patch(b)
            seam_h[a, b] = quilt.min_cut_path(quilt.seam_cost(pa[rows, T : T + ov], pb[rows, 0:ov]))   # (T, ov)
            seam_v[a, b] = quilt.min_cut_path(quilt.seam_cost(pa[T : T + ov, rows].transpose(1, 0, 2),
                                                              pb[0:ov, rows].transpose(1, 0, 2)))
            done += 2
            report("edges", 0.5 * done / n_pairs)

    example_of_color = np.arange(c) % E
    # 2b. edge patches -------------------------------------------------------------------------
    # Along each edge the border strip (the margin and the centre patch's cut band, on both sides
    # of the edge) would otherwise show the two corner patches, one of only C contents at every
    # in-tile position. An edge patch per edge color pair and direction (2 C^2 of them) covers the
    # strip between the corners instead, cut into the two corner patches at its ends with two
    # short minimum-error cuts. It depends only on the edge's two colors, so both tiles that share
    # the edge show the same strip: borders stay continuous, and the strip content now varies
    # with the pair of colors (C^2 contents) instead of with one color.
    h_e = m + min(w, cut_band)      # strip half-width: margin + cut band, so the centre covers the rest
    # corner squares left to the corner patches
    q_e = min(h_e, max(m + 2, int(corner_square))) if corner_square else h_e
    oe = max(2, ov // 2)            # overlap of an edge patch with a corner patch at each end
    Lx = T - 2 * q_e                # edge patch length
    use_edges = bool(edge_patches) and q_e + oe <= b0 and Lx >= 2 * oe + 4
    Hh = 2 * h_e
    edge_src = np.zeros((2, c, c, 3), np.int64)        # example, y0, x0 (x0/y0 swapped for d = 1)
    edge_cut = np.zeros((2, c, c, 2, Hh), np.int64)     # last column from the corner patch, each end
    if use_edges:
        emask = np.zeros((Hh, Lx), bool)
        emask[:, :oe] = True
        emask[:, Lx - oe :] = True
        ecorr = {}
        kk = np.arange(-h_e, h_e)[:, None]
        ends = np.concatenate([np.arange(q_e, q_e + oe), np.arange(T - q_e - oe, T - q_e)])[None, :]

        def corner_content(col, dy, dx):
            e, y, x = corner_src[col]
            return work[e][y + S // 2 + dy, x + S // 2 + dx]

        n_edges = 2 * c * c
        edge_excl = [int(max(1, min(Lx // 2, 0.35 * math.sqrt((wk.shape[0] - Hh + 1) * (wk.shape[1] - Lx + 1)
                                                                 / (n_edges + c))))) for wk in work]
        edge_used = {(k, d): [] for k in range(E) for d in (0, 1)}
        done_e = 0
        for d in (0, 1):
            for a in range(c):
                for b in range(c):
                    tmpl = np.zeros((Hh, Lx, K))
                    ka, ta = np.broadcast_arrays(kk, ends[:, :oe])
                    kb, tb = np.broadcast_arrays(kk, ends[:, oe:] - T)
                    if d == 0:   # a west, b east of a horizontal edge; rows k across, columns along
                        va, vb = corner_content(a, ka, ta), corner_content(b, kb, tb)
                    else:        # a north, b south of a vertical edge; k across (columns), along rows
                        va, vb = corner_content(a, ta, ka), corner_content(b, tb, kb)
                    tmpl[:, :oe] = va
                    tmpl[:, Lx - oe :] = vb
                    allowed_e = (range(E) if assign == "balanced"
                                 else sorted({int(example_of_color[a]), int(example_of_color[b])}))
                    best = None
                    for e in allowed_e:
                        if (e, d) not in ecorr:
                            ecorr[(e, d)] = quilt.Correlator(work[e] if d == 0 else work[e].transpose(1, 0, 2), emask)
                        dmap = ecorr[(e, d)].relative_ssd(tmpl)
                        if any(period):
                            # example row/column of strip position (k, t): d = 0 (ey + k + h, ex + t),
                            # tile (k, q_e + t); d = 1 transposed: (px + t, py + k + h), tile (q_e + t, k)
                            want = ((phase[0] - h_e, phase[1] + q_e) if d == 0 else (phase[1] - h_e, phase[0] + q_e))
                            per = period if d == 0 else period[::-1]
                            dmap = np.where(_on_phase(*dmap.shape, per, want), dmap, np.inf)
                        r = edge_excl[e]
                        free = dmap.copy()
                        for py, px in edge_used[(e, d)]:
                            free[max(0, py - r) : py + r + 1, max(0, px - r) : px + r + 1] = np.inf
                        if np.isfinite(free).any():
                            dmap = free
                        f = int(np.argmin(dmap))
                        if best is None or dmap.flat[f] < best[0]:
                            best = (float(dmap.flat[f]), e, *divmod(f, dmap.shape[1]))
                    _, e, py, px = best
                    edge_used[(e, d)].append((py, px))
                    edge_src[d, a, b] = (e, py, px)
                    src_img = work[e] if d == 0 else work[e].transpose(1, 0, 2)
                    win = src_img[py : py + Hh, px : px + Lx]
                    # corner patch kept before the cut, edge patch after it (at each end)
                    edge_cut[d, a, b, 0] = quilt.min_cut_path(quilt.seam_cost(tmpl[:, :oe], win[:, :oe]))
                    edge_cut[d, a, b, 1] = quilt.min_cut_path(
                        quilt.seam_cost(tmpl[:, ::-1][:, :oe], win[:, ::-1][:, :oe]))
                    done_e += 1
                    report("edges", 0.5 + 0.5 * done_e / n_edges)
    t_along = np.arange(Lx)
    n_q = h_e - q_e                 # side of the squares where a horizontal and a vertical strip overlap

    def strip_take(d, a, b, k_idx, lo):
        """Where one edge patch covers the tile, and its source there: (slices, take, e, ys, xs)."""
        e, py, px = edge_src[d, a, b]
        pl = edge_cut[d, a, b, 0][k_idx][:, None]
        pr = edge_cut[d, a, b, 1][k_idx][:, None]
        take = (t_along[None, :] > pl) & ((Lx - 1 - t_along)[None, :] > pr)   # (h_e, Lx): k, along
        ys = py + k_idx[:, None] + 0 * t_along[None, :]
        xs = px + t_along[None, :] + 0 * k_idx[:, None]
        if d == 0:
            return (slice(lo, lo + h_e), slice(q_e, q_e + Lx)), take, e, ys, xs
        # transposed source: example row = along, column = across
        return (slice(q_e, q_e + Lx), slice(lo, lo + h_e)), take.T, e, xs.T, ys.T

    def apply(layer, st):
        sl, tk, e, yy, xx = st
        for arr, v in zip(layer, (e, yy, xx)):
            sub = arr[sl]
            sub[tk] = v if np.isscalar(v) or np.ndim(v) == 0 else v[tk]

    # the four corners in the frame of the NW one: (top strip index, side strip index, flip rows, flip cols)
    corner_frames = ((0, 2, False, False), (0, 3, False, True), (1, 2, True, False), (1, 3, True, True))

    def overlay_edges(m_e, m_y, m_x, nw, sw, se, ne):
        """Put the four edge patches of a tile over its corner-patch source map (in place). Where
        a horizontal and a vertical strip overlap (near the corners) a staircase cut between
        them decides, so each edge's pixels stay its own strip's."""
        takes = [strip_take(0, nw, ne, np.arange(0, h_e) + h_e, 0),
                 strip_take(0, sw, se, np.arange(T - h_e, T) - T + h_e, T - h_e),
                 strip_take(1, nw, sw, np.arange(0, h_e) + h_e, 0),
                 strip_take(1, ne, se, np.arange(T - h_e, T) - T + h_e, T - h_e)]
        if n_q <= 0:
            for st in takes:
                apply((m_e, m_y, m_x), st)
            return
        layers = []
        for st in takes:
            lay = (m_e.copy(), m_y.copy(), m_x.copy())
            apply(lay, st)
            layers.append(lay)
        for st in takes:
            apply((m_e, m_y, m_x), st)          # horizontal first, vertical over them
        ax = np.arange(q_e - 1, h_e + 1)          # the square and one pixel around it, NW frame
        for top_i, side_i, fr, fc in corner_frames:
            rows = T - 1 - ax if fr else ax
            cols = T - 1 - ax if fc else ax
            sv, tv = (_gather(work, *(arr[np.ix_(rows, cols)] for arr in lay))
                      for lay in (layers[side_i], layers[top_i]))
            b = quilt.staircase_cut(sv[1:-1, 1:-1], tv[1:-1, 1:-1], sv[1:-1, 0], tv[0, 1:-1],
                                    sv[-1, 1:-1], tv[1:-1, -1])
            pick_side = np.arange(n_q)[None, :] < b[:, None]                  # (n_q, n_q), NW frame
            rr_q, cc_q = rows[1:-1], cols[1:-1]
            for arr, s_arr, t_arr in zip((m_e, m_y, m_x), layers[side_i], layers[top_i]):
                blk_s = s_arr[np.ix_(rr_q, cc_q)]
                blk_t = t_arr[np.ix_(rr_q, cc_q)]
                arr[np.ix_(rr_q, cc_q)] = np.where(pick_side, blk_s, blk_t)

    # 3. tiles -----------------------------------------------------------------------------------
    n_tiles = c ** 4
    rr = np.arange(T)[:, None]
    qq = np.arange(T)[None, :]
    ridx = (np.arange(T) + T // 2) % T
    north_half = np.arange(T) < T // 2
    region = slice(m, T - m)
    li = np.arange(L)
    wb = min(w, cut_band)           # the centre patch's cuts run in a band this wide
    ring = np.ones((L, L), bool)
    ring[wb : L - wb, wb : L - wb] = False
    corr = [quilt.Correlator(wk, ring) for wk in work]
    # distinct centres: every centre keeps this (Chebyshev) distance from the centres used before
    # and from the corner patches, chosen so that all tiles' centres fit into the example
    per_example = n_tiles / E if assign == "balanced" else n_tiles
    excl = []
    for wk in work:
        room = (wk.shape[0] - L + 1) * (wk.shape[1] - L + 1)
        excl.append(int(max(1, min(L // 2, 0.35 * math.sqrt(room / (per_example + c))))))
    spread = max(2, L // 16)        # distance between the candidates of one tile
    corner_places = {k: [tuple(corner_src[col, 1:] + (S - L) // 2) for col in range(c) if corner_src[col, 0] == k]
                     for k in range(E)}
    # what a cut is measured against: the example's own neighbour differences
    neighbour_err = float(np.mean([0.5 * (((wk[1:] - wk[:-1]) ** 2).sum(axis=2).mean()
                                          + ((wk[:, 1:] - wk[:, :-1]) ** 2).sum(axis=2).mean())
                                   for wk in work])) + 1e-12
    mean_color = np.mean([wk[..., :k_color].reshape(-1, k_color).mean(axis=0) for wk in work], axis=0)
    fr = np.arange(-BALANCE_HARMONICS, BALANCE_HARMONICS + 1)
    harm_y = np.exp(-2j * np.pi * fr[:, None] * (np.arange(T)[None, :] + 0.5) / T) / T
    harm_x = harm_y
    fy, fx = np.meshgrid(fr, fr, indexing="ij")
    harm_keep = np.tile(((fy > 0) | ((fy == 0) & (fx > 0))).ravel(), k_color)   # one of each conjugate pair
    # lower harmonics weigh more (1 / order): they are what shows from farther away
    harm_weight = np.tile((1.0 / np.maximum(np.maximum(abs(fy), abs(fx)), 1)).ravel(), k_color)[harm_keep]
    balance_sum = np.zeros(int(harm_keep.sum()), complex)
    tile_energy = []
    if assign == "balanced":
        quota = np.full(E, math.ceil(n_tiles / E))
    else:
        quota = np.full(E, n_tiles)
    counts = np.zeros(E, np.int64)
    centre_used = {k: [] for k in range(E)}
    tile_maps = np.zeros((n_tiles, T, T, 3), np.int32)
    centre_src = np.zeros((n_tiles, 3), np.int64)
    order = rng.permutation(n_tiles)
    base_region = np.zeros((n_tiles, L, L, 3), np.int32)     # source map under each centre patch
    centre_inside = np.zeros((n_tiles, L, L), bool)           # where the centre patch shows
    for done, t in enumerate(order):
        nw, sw, se, ne = (int(v) for v in tile_corners(t, c))
        # base: which corner patch each pixel shows
        cut_lr = np.where(north_half, seam_h[nw, ne][ridx], seam_h[sw, se][ridx])[:, None]   # per row
        cut_tb = np.where(north_half, seam_v[nw, sw][ridx], seam_v[ne, se][ridx])[None, :]   # per column
        left = qq <= b0 + cut_lr
        top = rr <= b0 + cut_tb
        corner = np.where(top, np.where(left, nw, ne), np.where(left, sw, se))
        r0 = np.where(top, 0, T)
        q0 = np.where(left, 0, T)
        src = corner_src[corner]                                        # (T, T, 3)
        m_e = src[..., 0]
        m_y = src[..., 1] + rr - r0 + S // 2
        m_x = src[..., 2] + qq - q0 + S // 2
        m_e = m_e.copy()
        if use_edges:
            overlay_edges(m_e, m_y, m_x, nw, sw, se, ne)
        base = _gather(work, m_e, m_y, m_x)
        # centre patch -------------------------------------------------------------------------
        # Candidates: the best masked SSD fits on the cut band (where the cut will run), among
        # positions that keep a distance from every centre already used (so each in-tile position
        # shows different content in different tiles) and from the corner patches. Each candidate is
        # cut in, and the tile's choice weighs what the result looks like: the cut error across
        # the cut (in units of the example's own neighbour differences), the share of the tile the
        # shared corner/edge content still covers, and the low-frequency balance of the mean tile.
        tmpl = base[region, region]
        allowed = [e for e in range(E) if counts[e] < quota[e]]
        if assign == "by-color":
            allowed = sorted({int(example_of_color[k]) for k in (nw, sw, se, ne)})
        cands = []
        for e in allowed:
            d = corr[e].relative_ssd(tmpl)
            if any(period):     # tile row m <-> centre row 0: py - m on the phase
                d = np.where(_on_phase(*d.shape, period, (phase[0] + m, phase[1] + m)), d, np.inf)
            full_d = d.copy()
            r = excl[e]
            for py, px in centre_used[e] + corner_places[e]:
                d[max(0, py - r) : py + r + 1, max(0, px - r) : px + r + 1] = np.inf
            if not np.isfinite(d).any():  # example too small to keep the distance: allow it
                d = full_d
            # the best fits, each a local minimum at least `spread` px from the others (the best
            # positions of a smooth texture come in clusters of near-identical patches)
            d = d.copy()
            for _ in range(n_cand):
                f = int(np.argmin(d))
                v = float(d.flat[f])
                if not np.isfinite(v):
                    break
                py, px = divmod(f, d.shape[1])
                cands.append((v, e, py, px))
                d[max(0, py - spread) : py + spread + 1, max(0, px - spread) : px + spread + 1] = np.inf
        cands.sort()
        cands = cands[:n_cand]
        nk = len(cands)
        cand = np.stack([work[e][py : py + L, px : px + L] for _, e, py, px in cands])     # (nk, L, L, K)
        d2 = ((tmpl[None] - cand) ** 2).sum(axis=3)                                      # (nk, L, L)
        norm = d2[:, ring].mean(axis=1)[:, None, None] + 1e-12
        d2 = d2 / norm

        def side_cost(e, o, i):
            # e (nk, along, depth): per-pixel error; o, i (nk, along, depth + 1, K): the outside
            # (base) and inside (candidate) content. A cut after depth p shows the pixel pair
            # (o[p], i[p + 1]): its own squared difference counts, plus both pixels' errors
            # (Kwatra et al. 2003's seam cost), plus the bias outwards.
            shown = ((o[:, :, :-1] - i[:, :, 1:]) ** 2).sum(axis=3) / norm
            return quilt.pair_cost(e) + shown + coverage_bias * np.arange(e.shape[-1]) / wb

        tb = np.broadcast_to(tmpl[None], cand.shape)
        inside = np.ones((nk, L, L), bool)
        tr = (0, 2, 1, 3)
        # the four sides' cuts in one batched DP: north and south (a row per column), west and east
        # (a column per row), each side's depth counted from the centre patch's border
        paths = quilt.min_cut_paths(np.concatenate([
            side_cost(d2[:, :wb, :].transpose(0, 2, 1), tb[:, :wb + 1].transpose(tr), cand[:, :wb + 1].transpose(tr)),
            side_cost(d2[:, ::-1][:, :wb, :].transpose(0, 2, 1), tb[:, ::-1][:, :wb + 1].transpose(tr),
                      cand[:, ::-1][:, :wb + 1].transpose(tr)),
            side_cost(d2[:, :, :wb], tb[:, :, :wb + 1], cand[:, :, :wb + 1]),
            side_cost(d2[:, :, ::-1][:, :, :wb], tb[:, :, ::-1][:, :, :wb + 1], cand[:, :, ::-1][:, :, :wb + 1])]))
        p_n, p_s, p_w, p_e = paths.reshape(4, nk, L)
        inside &= li[None, :, None] > p_n[:, None, :]
        inside &= (L - 1 - li)[None, :, None] > p_s[:, None, :]
        inside &= li[None, None, :] > p_w[:, :, None]
        inside &= (L - 1 - li)[None, None, :] > p_e[:, :, None]
        comp = np.repeat(base[None], nk, axis=0)                                          # (nk, T, T, K)
        sub = comp[:, region, region]
        sub[inside] = cand[inside]
        own = np.zeros((nk, T, T), bool)
        own[:, region, region] = inside
        # cut error: squared differences of the pixel pairs across the new cuts
        cut_err = np.zeros(nk)
        n_cross = np.zeros(nk)
        for ax in (1, 2):
            a = [slice(None)] * 3
            b = [slice(None)] * 3
            a[ax], b[ax] = slice(None, -1), slice(1, None)
            cross = own[tuple(a)] != own[tuple(b)]
            dd = ((comp[tuple(a)] - comp[tuple(b)]) ** 2).sum(axis=3)
            cut_err += (dd * cross).sum(axis=(1, 2))
            n_cross += cross.sum(axis=(1, 2))
        cut_err = cut_err / np.maximum(n_cross, 1) / neighbour_err
        cover = own.mean(axis=(1, 2))
        # low-frequency balance: Fourier coefficients of the tile at the lowest lattice harmonics;
        # the mean tile of a tiling is the periodic part of the texture, and its low harmonics are
        # the lattice seen from afar. Greedy vector balancing keeps their running sum small.
        dev = comp[..., :k_color] - mean_color                                          # (nk, T, T, kc)
        F = (harm_y @ dev.transpose(0, 3, 1, 2) @ harm_x.T).reshape(nk, -1)[:, harm_keep] * harm_weight  # (nk, k*f*g)
        grow = (np.abs(balance_sum[None] + F) ** 2).sum(axis=1) - float((np.abs(balance_sum) ** 2).sum())
        energy = float(np.median((np.abs(F) ** 2).sum(axis=1))) + 1e-12
        tile_energy.append(energy)
        score = cut_err + cover_weight * (1 - cover) + balance * grow / np.median(tile_energy)
        score = score + 1e-9 * rng.random(nk)
        k = int(np.argmin(score))
        _, e, py, px = cands[k]
        balance_sum += F[k]
        counts[e] += 1
        centre_used[e].append((py, px))
        centre_src[t] = (e, py, px)
        tm = np.stack([m_e, m_y, m_x], axis=-1).astype(np.int32)
        base_region[t] = tm[region, region]
        centre_inside[t] = inside[k]
        sub = tm[region, region]
        ins = inside[k]
        sub[ins, 0] = e
        yy, xx = np.broadcast_arrays(py + li[:, None], px + li[None, :])
        sub[ins, 1] = yy[ins]
        sub[ins, 2] = xx[ins]
        tile_maps[t] = tm
        report("tiles", (done + 1) / n_tiles)

    # 4. atlas -----------------------------------------------------------------------------------
    packing = np.asarray(get_packing(c))
    M = c * c
    full = tile_maps[packing].transpose(0, 2, 1, 3, 4).reshape(M * T, M * T, 3)
    cell = T + 2 * G
    idx = (np.arange(M)[:, None] * T + np.arange(-G, T + G)[None, :]).ravel() % (M * T)
    amap = full[np.ix_(idx, idx)]
    report("atlas", 0.3)
    images, chans = {}, []
    heal_geo = _heal_geometry(centre_inside, heal) if heal > 0 else None
    for k, name in enumerate(["color"] + names):
        srcs = [e.color if name == "color" else e.channels[name] for e in exs]
        depth = 16 if any(s.dtype == np.uint16 for s in srcs) else 8
        comps = max(s.shape[2] for s in srcs)
        if comps == 2:
            comps = 4
        dt = np.uint16 if depth == 16 else np.uint8
        srcs = [_promote_int(s, comps, depth) for s in srcs]
        img = _gather(srcs, amap[..., 0], amap[..., 1], amap[..., 2], dt)
        if heal > 0:
            offs = _heal_offsets(srcs, tile_maps, base_region, heal_geo, m, heal)   # (tiles, T, T, comps)
            off_full = offs[packing].transpose(0, 2, 1, 3, 4).reshape(M * T, M * T, comps)[np.ix_(idx, idx)]
            top = 65535 if depth == 16 else 255
            img = np.clip(np.rint(img + off_full), 0, top).astype(dt)
        images[name] = img
        chans.append({"name": name, "file": f"{name}.png", "colorspace": colorspace_for(name),
                      "bit_depth": depth, "components": int(comps)})
        report("atlas", 0.3 + 0.7 * (k + 1) / (len(names) + 1))
    meta = {
        "format": FORMAT, "version": VERSION, "colors": c, "tile_size": T, "gutter": G,
        "cell_size": cell, "packing": packing.tolist(), "atlas_size": [M * cell, M * cell],
        "channels": chans,
        "sources": [{"file": Path(e.name).name, "size": [int(e.size[0]), int(e.size[1])], "sha256": e.sha256}
                    for e in exs],
        "seed": int(seed),
        "method": {
            "name": "corner-patch quilting (Efros-Freeman min-error cuts)",
            "overlap": ov, "margin": m, "corner_patch_size": S, "centre_patch_size": L,
            "coverage_bias": coverage_bias,
            "structure_weight": structure_weight, "assign": assign,
            "corner_patches": [{"color": k, "example": int(corner_src[k, 0]), "x": int(corner_src[k, 2]),
                                "y": int(corner_src[k, 1])} for k in range(c)],
            "centre_patches_per_example": counts.tolist(),
            "cut_band": int(min(w, cut_band)), "candidates": n_cand, "balance": balance,
            "cover_weight": cover_weight,
            "edge_patches": ({"strip": h_e, "corner": q_e, "overlap": oe} if use_edges else None),
            "heal": float(heal),
            "structure_period": [int(p) for p in periods], "structure_aligned": bool(any(period)),
            "build_seconds": round(time.perf_counter() - t0, 3),
        },
        "created_by": f"corner-tiles {_version()}",
    }
    ts = TileSet(meta=meta, images=images, source_map=amap)
    ts.tile_maps = tile_maps            # (C^4, T, T, 3) source map per tile (for tests / analysis)
    ts.seams = {"h": seam_h, "v": seam_v, "corner_src": corner_src, "centre_src": centre_src,
                "edge_src": edge_src if use_edges else None, "edge_cut": edge_cut if use_edges else None}
    if out is not None:
        report("write", 0.0)
        write_tileset(ts, out, no_clobber=no_clobber)
        report("write", 1.0)
    return ts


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
