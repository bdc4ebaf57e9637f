# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene distribution: instance transforms of several scatter layers for any region of an unbounded world.

A *layer* is one kind of object (trees, bushes, grass) with its own spacing (d_max of its tiled
blue-noise points, :mod:`core.points.region`; the closest pair is :func:`min_distance`, 0.8895 x
spacing with the bundled FPO set), seed and object radius. Layers interact in one way:
**smaller objects avoid larger ones**. Layers are ranked by spacing (largest first) and a point of
layer b is dropped when it lies closer than ``radius(a) + radius(b)`` to a *kept* point of any
larger layer a (radius defaults to spacing / 4: discs of that radius cover about 23 % of the
ground; with spacing / 2 they would touch and leave no room for anything smaller).

Layers of **equal spacing share one set of sites**: one region query with the seed of the first of
them (in the given order), each site given to member ``core.instances.picks(id, seed, k)`` (stream 2)
of the k members; members do not avoid each other, and each treats the other layers as above with
its own radius (and uses its own seed for rotation and scale).

Locality. Whether a point is kept depends only on the larger layers' points within a fixed
distance, so each layer is queried over the requested rectangle grown by a margin

    M(smallest) = 0,    M(a) = max over smaller b of  M(b) + radius(a) + radius(b),

and the result for any rectangle is exactly the part of the whole world's distribution inside it
(half-open rectangles, bit-identical coordinates: see :func:`core.points.region.points_in_region`).

Order and streaming. Output rows come in *bands*: horizontal strips ``[k H, (k+1) H)`` of a fixed
world height H (a power of two chosen from the region width so that a band holds about
``chunk_points`` instances, or given). Bands go south to north; inside a band, layers in their
given order; inside a layer, the region query's own global order. One band is computed and written
at a time (bounded memory), and splitting a region at band boundaries (what
:func:`core.distribution.parts.shard` does) and concatenating the parts gives exactly the rows of
the whole, in order. Bands may be cut into columns too (:mod:`core.distribution.parts`: the grid,
2-D parts, the row order of every output).

Per-instance values: one instance model (:mod:`core.instances`, docs/architecture.md "Instance
model"), the same numbers the geometry-nodes scatter and Blender's export give: ``rotation`` about
+Z in [0, 2 pi) and ``scale`` in ``scale_range`` from the instance hash of the point's stable id and
the layer's seed (streams 0 and 1), and the full orientation as a unit quaternion ``(qw, qx, qy,
qz)`` (Blender's order, ``w >= 0``): the rotation about +Z, tilted towards the terrain normal by the
layer's alignment factor (:func:`core.instances.orientation`, spin about the aligned up axis); none
of them depends on the region. ``id`` is :func:`core.points.region.point_ids` of the point in its
own layer: ``(layer, id)`` is unique in the world. The shared sites of equal-spacing layers go to
member :func:`core.instances.picks` (stream 2) of the first member's seed.

Terrain (:class:`core.terrain.Terrain`, optional): ``z`` is the terrain's height at the point (0
without terrain); a layer's ``slope`` (degrees, inclusive) and ``altitude`` (inclusive) limits drop
its points *before* the avoidance between layers, so a point a limit removes does not block
smaller layers (it is not there). The limits depend only on the point's own position, so the
margins above stay exact and any region is still the crop of the world.

Bounded world (``world=(x0, y0, x1, y1)``, optional; default unbounded): points of any layer
outside the half-open world rectangle ``[x0, x1) x [y0, y1)`` do not exist, so they neither appear
nor block smaller layers -- a scene with edges, what Blender's scatter of one target is (nothing
exists beyond the target's footprint). Each layer's query rectangle grown by its margin is
intersected with the world (a margin beyond the world is simply empty), so any sub-rectangle is
still exactly the crop of the whole world and parts, bands and columns concatenate as before.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from .. import instances, validate
from ..errors import CornerTilesError
from ..points.region import (_check_query, density_image_array, expected_count, points_in_region,
                            resolve_pointtiles, sample_image)

#: Fields of an instance row, in every format's column order (npy: a structured array with these
#: names): position, orientation quaternion (w, x, y, z; Blender's order), rotation about +Z,
#: scale, layer index, id -- :data:`core.instances.INSTANCE_DTYPE` with the layer before the id.
FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz", "rotation", "scale", "layer", "id")
DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("qw", "<f8"), ("qx", "<f8"), ("qy", "<f8"),
                  ("qz", "<f8"), ("rotation", "<f8"), ("scale", "<f8"), ("layer", "<i2"), ("id", "<i8")])
DEFAULT_CHUNK_POINTS = 500_000
MAX_LAYERS = 64
#: At most this many extra points per layer query from the avoidance margin (see Distribution._check_margins).
MAX_MARGIN_POINTS = 20_000_000
_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


@dataclass(frozen=True)
class Layer:
    """One kind of object: ``name``, ``spacing`` (d_max, world units), ``seed`` (uint32) and the
    object ``radius`` used for the distance to other layers (None: spacing / 4). With a terrain:
    ``slope`` (lo, hi) degrees and ``altitude`` (lo, hi) limits (inclusive; None: none) and the
    ``align`` factor in [0, 1] towards the terrain normal (None: the distribution's default)."""

    name: str
    spacing: float
    seed: int = 0
    radius: float | None = None
    slope: tuple[float, float] | None = None
    altitude: tuple[float, float] | None = None
    align: float | None = None

    @property
    def r(self) -> float:
        """The radius in effect."""
        return self.spacing / 4.0 if self.radius is None else float(self.radius)


LAYER_SYNTAX = "name:spacing[:seed[:radius]][:slope<=DEG][:slope=LO..HI][:alt=LO..HI][:align=F]"


def _range(text: str, key: str, where: str) -> tuple[float, float]:
    """``LO..HI`` (either side may be left out: ``..HI``, ``LO..``) -> (lo, hi) floats."""
    if ".." not in text:
        raise CornerTilesError(f"{where}: {key}= needs LO..HI (e.g. {key}=0..800; a side may be left out), "
                               f"not {text!r}")
    a, b = text.split("..", 1)
    try:
        lo = float(a) if a.strip() else -math.inf
        hi = float(b) if b.strip() else math.inf
    except ValueError:
        raise CornerTilesError(f"{where}: {key}={text!r} is not LO..HI numbers") from None
    if math.isnan(lo) or math.isnan(hi) or lo > hi:
        raise CornerTilesError(f"{where}: {key}={text!r} needs LO <= HI")
    return lo, hi


def parse_layer(text: str) -> Layer:
    """``"name:spacing[:seed[:radius]][:OPTION...]"`` -> :class:`Layer` (CornerTilesError naming the
    problem). Options (:data:`LAYER_SYNTAX`, any order, after the positional fields): ``slope<=DEG``
    or ``slope=LO..HI`` (degrees), ``alt=LO..HI`` (world units; a side may be left out) and
    ``align=F`` (0..1); they need a terrain."""
    where = f"--layer {text!r}"
    fields = str(text).split(":")
    pos, opts = [], []
    for f in fields:
        if opts or "=" in f or "<" in f or ">" in f:
            opts.append(f)
        else:
            pos.append(f)
    if not 2 <= len(pos) <= 4:
        raise CornerTilesError(f"{where}: expected {LAYER_SYNTAX}, e.g. trees:6:1 or trees:6:1:slope<=30:alt=0..800")
    name = pos[0]
    if not _NAME_RE.match(name):
        raise CornerTilesError(f"{where}: the name {name!r} must be 1-64 letters, digits, '_', '-' or '.'")
    try:
        spacing = float(pos[1])
    except ValueError:
        raise CornerTilesError(f"{where}: the spacing {pos[1]!r} is not a number") from None
    seed = 0
    if len(pos) > 2 and pos[2] != "":
        try:
            seed = int(pos[2])
        except ValueError:
            raise CornerTilesError(f"{where}: the seed {pos[2]!r} is not a whole number") from None
    radius = None
    if len(pos) > 3 and pos[3] != "":
        try:
            radius = float(pos[3])
        except ValueError:
            raise CornerTilesError(f"{where}: the radius {pos[3]!r} is not a number") from None
    slope = altitude = align = None
    for o in opts:
        if o.startswith("slope<="):
            if slope is not None:
                raise CornerTilesError(f"{where}: the slope limit is given twice")
            try:
                slope = (0.0, float(o[7:]))
            except ValueError:
                raise CornerTilesError(f"{where}: slope<={o[7:]!r} is not a number of degrees") from None
        elif o.startswith("slope="):
            if slope is not None:
                raise CornerTilesError(f"{where}: the slope limit is given twice")
            slope = _range(o[6:], "slope", where)
            slope = (max(slope[0], 0.0), min(slope[1], 90.0))
        elif o.startswith("alt="):
            if altitude is not None:
                raise CornerTilesError(f"{where}: the altitude limit is given twice")
            altitude = _range(o[4:], "alt", where)
        elif o.startswith("align="):
            if align is not None:
                raise CornerTilesError(f"{where}: align is given twice")
            try:
                align = float(o[6:])
            except ValueError:
                raise CornerTilesError(f"{where}: align={o[6:]!r} is not a number in 0..1") from None
        else:
            raise CornerTilesError(f"{where}: unknown option {o!r} (known: slope<=DEG, slope=LO..HI, alt=LO..HI, "
                                   "align=F)")
    return check_layer(Layer(name, spacing, seed, radius, slope, altitude, align))


def worst_case_delta_x(pointtiles) -> float | None:
    """The point set's closest pair over its spacing, as measured when it was built (δX of its worst
    tiling; None when the set does not say)."""
    q = getattr(pointtiles, "quality", None) or {}
    v = q.get("worst_case_delta_x")
    return float(v) if v is not None else None


def min_distance(pointtiles, spacing: float) -> float | None:
    """The closest distance between two points of a layer of ``spacing``: ``δX x spacing`` (0.8895 x
    spacing for the bundled FPO set; a density image or larger layers only remove points)."""
    d = worst_case_delta_x(pointtiles)
    return None if d is None else d * float(spacing)


def spacing_for_min_distance(pointtiles, distance: float, name: str = "--min-distance") -> float:
    """The spacing whose closest pair is ``distance`` (:func:`min_distance` inverted)."""
    d = worst_case_delta_x(pointtiles)
    if d is None:
        raise CornerTilesError(f"{name}: the point set does not record its closest-pair ratio "
                               "(worst_case_delta_x); give the spacing instead")
    v = validate.spacing(distance, name)
    return v / d


def check_layer(layer: Layer) -> Layer:
    if not (math.isfinite(layer.spacing) and layer.spacing > 0):
        raise CornerTilesError(f"layer {layer.name!r}: the spacing must be a positive number, not {layer.spacing!r}")
    validate.spacing(layer.spacing, f"layer {layer.name!r}: the spacing")
    if not 0 <= int(layer.seed) < 2 ** 32:
        raise CornerTilesError(f"layer {layer.name!r}: the seed must be a 32-bit unsigned integer, not {layer.seed}")
    if layer.radius is not None and not (math.isfinite(layer.radius) and layer.radius >= 0):
        raise CornerTilesError(f"layer {layer.name!r}: the radius must be zero or positive, not {layer.radius!r}")
    if layer.slope is not None:
        lo, hi = (float(v) for v in layer.slope)
        if not (0 <= lo <= hi <= 90):
            raise CornerTilesError(f"layer {layer.name!r}: the slope limit must lie in 0..90 degrees with low <= high, "
                                   f"not {layer.slope!r}")
        object.__setattr__(layer, "slope", (lo, hi))
    if layer.altitude is not None:
        lo, hi = (float(v) for v in layer.altitude)
        if math.isnan(lo) or math.isnan(hi) or lo > hi:
            raise CornerTilesError(f"layer {layer.name!r}: the altitude limit needs low <= high, "
                                   f"not {layer.altitude!r}")
        object.__setattr__(layer, "altitude", (lo, hi))
    if layer.align is not None:
        if not (math.isfinite(layer.align) and 0 <= layer.align <= 1):
            raise CornerTilesError(f"layer {layer.name!r}: align must lie in 0..1, not {layer.align!r}")
        object.__setattr__(layer, "align", float(layer.align))
    return layer


def _z_orientation(rotation):
    """(w, z) of ``core.instances.orientation(rotation)`` (no normals), bit for bit, with the same
    operations on two lanes instead of four (x and y are 0: their squares add exact zeros to the
    norm), about 4x faster (tests/test_distribution_instances.py)."""
    half = 0.5 * rotation
    c, s = np.cos(half), np.sin(half)
    n = np.sqrt(c * c + s * s)
    w, z = c / n, s / n
    flip = w < 0
    return np.where(flip, -w, w), np.where(flip, -z, z)


def layer_spec(layer: Layer) -> str:
    """The ``--layer`` text of ``layer`` (exact: floats with repr), what a manifest's command shows."""
    t = f"{layer.name}:{layer.spacing!r}:{int(layer.seed)}:{layer.r!r}"
    if layer.slope is not None:
        t += f":slope={layer.slope[0]!r}..{layer.slope[1]!r}"
    if layer.altitude is not None:
        lo, hi = layer.altitude
        t += f":alt={'' if lo == -math.inf else repr(lo)}..{'' if hi == math.inf else repr(hi)}"
    if layer.align is not None:
        t += f":align={layer.align!r}"
    return t


def terrain_mask(terrain, x, y, slope, altitude):
    """Keep-mask of points (x, y) under a layer's ``slope`` / ``altitude`` limits (inclusive), and
    their heights. The slope test is ``|grad h|^2 <= tan(hi)^2`` (and ``>= tan(lo)^2``) on the exact
    bilinear gradient: additions and multiplications only, so the decision of a point does not
    depend on which other points are evaluated with it (locality)."""
    h, g = terrain._evaluate(x, y, slope is not None)
    keep = np.ones(len(h), bool)
    if slope is not None:
        g2 = g[:, 0] * g[:, 0] + g[:, 1] * g[:, 1]
        lo, hi = slope
        if hi < 90:
            keep &= g2 <= math.tan(math.radians(hi)) ** 2
        if lo > 0:
            keep &= g2 >= math.tan(math.radians(lo)) ** 2
    if altitude is not None:
        keep &= (h >= altitude[0]) & (h <= altitude[1])
    return keep


# ----------------------------------------------------------------------------- avoidance

def near_any(q: np.ndarray, p: np.ndarray, r: float) -> np.ndarray:
    """Mask of the points ``q`` (n, 2) closer than ``r`` to any point of ``p`` (m, 2).

    The decision is the exact ``dx*dx + dy*dy < r*r`` of the two points' coordinates, so it does
    not depend on which other points are present (what locality needs). Candidates come from a
    uniform grid of cells slightly larger than ``r`` (3 x 3 neighbourhood); when that grid would be
    much larger than the point sets, a k-d tree finds them instead.
    """
    n = len(q)
    hit = np.zeros(n, bool)
    if n == 0 or len(p) == 0 or not r > 0:
        return hit
    r2 = r * r
    cell = r * (1.0 + 1e-6)
    ox = min(q[:, 0].min(), p[:, 0].min())
    oy = min(q[:, 1].min(), p[:, 1].min())
    w = int((max(q[:, 0].max(), p[:, 0].max()) - ox) // cell) + 3
    h = int((max(q[:, 1].max(), p[:, 1].max()) - oy) // cell) + 3
    if w * h > 4 * (n + len(p)) + 100_000:
        from scipy.spatial import cKDTree

        d, idx = cKDTree(p).query(q, k=1, distance_upper_bound=cell)
        found = np.nonzero(np.isfinite(d))[0]
        near = p[idx[found]]
        d2 = (q[found, 0] - near[:, 0]) ** 2 + (q[found, 1] - near[:, 1]) ** 2
        hit[found[d2 < r2]] = True
        return hit
    # p sorted by cell; per cell its first index and count (cells padded by one on every side)
    pk = ((np.floor((p[:, 1] - oy) / cell).astype(np.int64) + 1) * w
          + np.floor((p[:, 0] - ox) / cell).astype(np.int64) + 1)
    order = np.argsort(pk, kind="stable")
    ps, pk = p[order], pk[order]
    count = np.bincount(pk, minlength=w * h)
    first = np.concatenate(([0], np.cumsum(count)[:-1]))
    qk = ((np.floor((q[:, 1] - oy) / cell).astype(np.int64) + 1) * w
          + np.floor((q[:, 0] - ox) / cell).astype(np.int64) + 1)
    qx, qy = q[:, 0], q[:, 1]
    for dy in (-w, 0, w):
        for dx in (-1, 0, 1):
            k = qk + (dy + dx)
            c = count[k]
            for s in range(int(c.max()) if len(c) else 0):
                sel = np.nonzero((c > s) & ~hit)[0]
                if not len(sel):
                    break
                j = first[k[sel]] + s
                d2 = (qx[sel] - ps[j, 0]) ** 2 + (qy[sel] - ps[j, 1]) ** 2
                hit[sel[d2 < r2]] = True
    return hit


# ----------------------------------------------------------------------------- the distribution

class Distribution:
    """Several layers over an unbounded world; query any rectangle (module docstring).

    ``density``: None, a callable ``f(x, y) -> [0, 1]`` on world coordinates, or an image array
    stretched over ``density_rect`` (required with an image: a fixed world rectangle, so that any
    sub-region sees the same density). ``pointtiles``/``colors``/``mode`` as in
    :func:`core.points.region.points_in_region`. ``scale_range``: (min, max) of the per-instance scale.
    ``terrain``: a :class:`core.terrain.Terrain` (z, the layers' slope/altitude limits and alignment)
    or None; ``align``: the alignment factor of layers that do not give their own (0: upright).
    ``world``: None (unbounded) or the half-open rectangle ``(x0, y0, x1, y1)`` outside which no point
    of any layer exists (module docstring, bounded world).
    """

    def __init__(self, layers: Sequence[Layer], *, mode: str = "deterministic", pointtiles=None,
                 colors: int | None = None, density=None, density_rect=None,
                 scale_range: tuple[float, float] = (0.8, 1.2), terrain=None, align: float = 0.0,
                 world=None) -> None:
        layers = [check_layer(la) for la in layers]
        if not layers:
            raise CornerTilesError("at least one layer is needed")
        if len(layers) > MAX_LAYERS:
            raise CornerTilesError(f"at most {MAX_LAYERS} layers are supported, not {len(layers)}")
        names = [la.name for la in layers]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise CornerTilesError(f"layer names must differ; {', '.join(dup)} is given more than once")
        self.layers = list(layers)
        self.mode = mode
        self.pointtiles = resolve_pointtiles(pointtiles, colors)
        lo, hi = (float(v) for v in scale_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise CornerTilesError(f"the scale range must be 0 < min <= max, not {scale_range!r}")
        self.scale_range = (lo, hi)
        self.terrain = terrain
        if not (isinstance(align, (int, float)) and math.isfinite(align) and 0 <= align <= 1):
            raise CornerTilesError(f"--align must lie in 0..1, not {align!r}")
        self.align = float(align)
        if terrain is None:
            needs = [la.name for la in layers if la.slope is not None or la.altitude is not None or la.align]
            if needs or self.align:
                raise CornerTilesError("slope, altitude and alignment need a terrain (--terrain IMG): "
                                       + (f"layer {needs[0]!r} sets them" if needs else "--align is given"))
        self._dens = self._density_fn(density, density_rect)
        if world is not None:
            world = tuple(world)
            if len(world) != 4:
                raise CornerTilesError(f"the world rectangle needs X0 Y0 X1 Y1, not {world!r}")
            world = validate.region(*world, name="--world")
        self.world = world
        # processing order: larger spacing first, then the given order
        self.order = sorted(range(len(layers)), key=lambda k: (-layers[k].spacing, k))
        # layers of equal spacing share one set of sites (module docstring): members in given order
        by_spacing: dict[float, list[int]] = {}
        for k, la in enumerate(layers):
            by_spacing.setdefault(la.spacing, []).append(k)
        self.groups = {k: tuple(members) for members in by_spacing.values() for k in members}
        self.margins = [0.0] * len(layers)
        for p in range(len(self.order) - 1, -1, -1):
            a = self.order[p]
            smaller = [b for b in self.order[p + 1:] if layers[b].spacing < layers[a].spacing]
            self.margins[a] = max((self.margins[b] + layers[a].r + layers[b].r for b in smaller), default=0.0)

    def alignment(self, li: int) -> float:
        """The alignment factor of layer ``li`` (its own, else the distribution's)."""
        a = self.layers[li].align
        return self.align if a is None else a

    @staticmethod
    def _density_fn(density, rect) -> Callable | None:
        if density is None or callable(density):
            return density
        img = density_image_array(density)
        if rect is None:
            raise CornerTilesError("a density image needs the world rectangle it covers "
                                   "(density_rect / --density-extent)")
        rect = tuple(float(v) for v in rect)
        if len(rect) != 4 or not (rect[2] > rect[0] and rect[3] > rect[1]):
            raise CornerTilesError(f"the density extent {rect} is empty: need X1 > X0 and Y1 > Y0")
        return lambda x, y: sample_image(img, x, y, rect)

    # ---- sizes
    def density_per_area(self) -> float:
        """Expected instances per unit area at full density (all layers, before avoidance)."""
        return sum(expected_count(0.0, 0.0, 1.0, 1.0, s) for s in {la.spacing for la in self.layers})

    def expected_count(self, x0: float, y0: float, x1: float, y1: float) -> float:
        """Upper estimate of the instance count in a rectangle (full density, no avoidance)."""
        return (x1 - x0) * (y1 - y0) * self.density_per_area()

    def band_height(self, x0: float, x1: float, chunk_points: int = DEFAULT_CHUNK_POINTS) -> float:
        """Default band height for a region of width ``x1 - x0``: a power of two (exact in floating
        point) so that one band holds at most about ``chunk_points`` instances."""
        width = max(float(x1) - float(x0), 1e-300)
        h = float(chunk_points) / (width * self.density_per_area())
        return 2.0 ** math.floor(math.log2(max(h, 2.0 ** -60)))

    # ---- queries
    def bands(self, x0: float, y0: float, x1: float, y1: float, band: float) -> Iterator[tuple[float, float]]:
        """(ya, yb) of the bands covering [y0, y1), south to north."""
        if not (math.isfinite(band) and band > 0):
            raise CornerTilesError(f"the band height must be a positive number, not {band!r}")
        validate.bands(band, y0, y1, name="the band height")
        k0, k1 = math.floor(y0 / band), math.ceil(y1 / band)
        for k in range(k0, k1):
            ya, yb = max(y0, k * band), min(y1, (k + 1) * band)
            if yb > ya:
                yield ya, yb

    def query_rect(self, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        """Instances in one rectangle as a :data:`DTYPE` array (layers in given order; no bands)."""
        x0, y0, x1, y1, _ = _check_query(x0, y0, x1, y1, 1.0)
        self._check_margins(x1 - x0, y1 - y0)
        kept: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        sites: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray | None]] = {}
        crop: dict[int, bool] = {}
        for li in self.order:
            la, group = self.layers[li], self.groups[li]
            m = max(self.margins[g] for g in group)
            head = group[0]
            if head not in sites:  # one region query per set of sites (a group of equal spacings)
                q = self._clip(x0 - m, y0 - m, x1 + m, y1 + m)
                if q is None:  # entirely outside a bounded world: nothing exists there
                    pts, ids = np.empty((0, 2)), np.empty(0, np.int64)
                else:
                    pts, ids = points_in_region(self.pointtiles, *q, la.spacing, self.layers[head].seed,
                                                self.mode, self._dens, return_ids=True, max_points=None)
                # the shared sites of equal-spacing layers go to their members by a uniform pick
                # (seed of the first member)
                species = (None if len(group) == 1 else
                           instances.picks(ids, self.layers[head].seed, len(group)))
                sites[head] = (pts[:, :2], ids, species)
            xy, ids, species = sites[head]
            if species is not None:
                mine = species == group.index(li)
                xy, ids = xy[mine], ids[mine]
            crop[li] = m > 0
            keep = np.ones(len(xy), bool)
            if self.terrain is not None and (la.slope is not None or la.altitude is not None) and len(xy):
                # before the avoidance: a point a limit removes does not block smaller layers
                keep = terrain_mask(self.terrain, xy[:, 0], xy[:, 1], la.slope, la.altitude)
            for lj, (oxy, _) in kept.items():
                r = la.r + self.layers[lj].r
                if lj in group or r <= 0 or len(oxy) == 0 or not keep.any():
                    continue
                cand = np.nonzero(keep)[0]
                keep[cand[near_any(xy[cand], oxy, r)]] = False
            kept[li] = (xy, ids) if keep.all() else (xy[keep], ids[keep])
        parts = []
        for li in range(len(self.layers)):
            xy, ids = kept[li]
            if crop[li]:  # queried with a margin: crop to the rectangle
                inside = (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)
                xy, ids = xy[inside], ids[inside]
            parts.append(self.rows(li, xy, ids))
        return np.concatenate(parts) if parts else np.empty(0, DTYPE)

    def _clip(self, x0: float, y0: float, x1: float, y1: float):
        """The rectangle intersected with the world (itself when unbounded; None when empty)."""
        if self.world is None:
            return x0, y0, x1, y1
        wx0, wy0, wx1, wy1 = self.world
        x0, y0, x1, y1 = max(x0, wx0), max(y0, wy0), min(x1, wx1), min(y1, wy1)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def rows(self, li: int, xy: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """:data:`DTYPE` rows of layer ``li`` for points ``xy`` (n, 2) with ``ids``: the instance model
        (:mod:`core.instances`; z and the alignment from the terrain)."""
        out = np.empty(len(xy), DTYPE)
        out["x"], out["y"] = xy[:, 0], xy[:, 1]
        out["layer"] = li
        out["id"] = ids
        if not len(xy):
            return out
        seed = self.layers[li].seed
        rot_h, scale_h = instances.hashes(ids, seed, (instances.STREAM_ROTATION, instances.STREAM_SCALE))
        out["rotation"] = instances.rotation_from_hash(rot_h)
        out["scale"] = instances.scale_from_hash(scale_h, self.scale_range)
        f = self.alignment(li)
        normals = None
        if self.terrain is not None:
            h, g = self.terrain._evaluate(xy[:, 0], xy[:, 1], f > 0)
            out["z"] = h
            if f > 0:
                from ..terrain import normals_from_gradient
                normals = normals_from_gradient(g)
        else:
            out["z"] = 0.0
        if normals is None:
            out["qw"], out["qz"] = _z_orientation(out["rotation"])
            out["qx"] = out["qy"] = 0.0
            return out
        q = instances.orientation(out["rotation"], normals, f)
        out["qw"], out["qx"], out["qy"], out["qz"] = (q + 0.0).T  # + 0.0: no -0.0 in the text formats
        return out

    def _check_margins(self, width: float, height: float) -> None:
        """Refuse radii so large that the margin around a query (module docstring) would add more
        than :data:`MAX_MARGIN_POINTS` points of a layer (a radius of 3e4 on a 10 x 10 region used
        to exhaust the memory)."""
        for li, m in enumerate(self.margins):
            if m <= 0:
                continue
            la = self.layers[li]
            extra = (((width + 2 * m) * (height + 2 * m) - width * height)
                     * expected_count(0.0, 0.0, 1.0, 1.0, la.spacing))
            if not extra <= MAX_MARGIN_POINTS:
                raise CornerTilesError(
                    f"layer {la.name!r}: the avoidance radii reach {m:g} beyond each queried rectangle, which "
                    f"would add about {validate.count_text(extra)} of its points to every query (at most "
                    f"{MAX_MARGIN_POINTS:,}); use smaller radii")

    def iter_chunks(self, x0: float, y0: float, x1: float, y1: float,
                    band: float | None = None) -> Iterator[np.ndarray]:
        """One :data:`DTYPE` array per band of the rectangle, south to north (module docstring)."""
        x0, y0, x1, y1, _ = _check_query(x0, y0, x1, y1, 1.0)
        band = self.band_height(x0, x1) if band is None else float(band)
        for ya, yb in self.bands(x0, y0, x1, y1, band):
            yield self.query_rect(x0, ya, x1, yb)

    def query(self, x0: float, y0: float, x1: float, y1: float, band: float | None = None) -> np.ndarray:
        """All instances of the rectangle (the concatenated :meth:`iter_chunks`)."""
        chunks = list(self.iter_chunks(x0, y0, x1, y1, band))
        return np.concatenate(chunks) if chunks else np.empty(0, DTYPE)

