# SPDX-License-Identifier: GPL-3.0-or-later
"""core.terrain against analytic terrains: planes of known slope (exact), a paraboloid in a 16-bit
PNG and a sine terrain in EXR files (heights within the quantisation and interpolation error,
slopes within tolerance), unit normals pointing the right way, clamped edges, row 0 = north; the
EXR reader against files written to the specification here and, marked ``blender``, by Blender."""

from __future__ import annotations

import math
import struct
import time
import zlib

import numpy as np
import pytest

from core import terrain as tr
from core.errors import CornerTilesError, FormatError
from core.texture.imageio import write_png

EXTENT = (-100.0, 50.0, 300.0, 250.0)  # 400 x 200 world units


def _centres(shape, extent=EXTENT, registration="area"):
    """World coordinates (X, Y) of the pixel centres of an image of ``shape`` (row 0 north)."""
    h, w = shape
    x0, y0, x1, y1 = extent
    if registration == "area":
        xs = x0 + (np.arange(w) + 0.5) * (x1 - x0) / w
        ys = y1 - (np.arange(h) + 0.5) * (y1 - y0) / h
    else:
        xs = x0 + np.arange(w) * (x1 - x0) / (w - 1)
        ys = y1 - np.arange(h) * (y1 - y0) / (h - 1)
    return np.meshgrid(xs, ys)


def _inner_points(n, extent=EXTENT, margin=0.02, seed=0):
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = extent
    mx, my = margin * (x1 - x0), margin * (y1 - y0)
    return rng.uniform(x0 + mx, x1 - mx, n), rng.uniform(y0 + my, y1 - my, n)


# ----------------------------------------------------------------------------- EXR files

def _exr_bytes(channels: dict, compression: int = 0, ymin: int = 0) -> bytes:
    """An OpenEXR scanline file (spec: openexr.com, "OpenEXR File Layout") with ``channels``
    {name: (H, W) array of float16/float32/uint32}, compression 0 (none), 2 (ZIPS) or 3 (ZIP)."""
    names = sorted(channels)  # channels are stored in alphabetical order
    h, w = channels[names[0]].shape
    ptype = {np.dtype(np.uint32): 0, np.dtype(np.float16): 1, np.dtype(np.float32): 2}

    def attr(name, typ, value):
        return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(value)) + value

    chlist = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", ptype[channels[n].dtype], 0, 1, 1)
                      for n in names) + b"\0"
    box = struct.pack("<iiii", 0, ymin, w - 1, ymin + h - 1)
    header = (struct.pack("<iI", 20000630, 2) + attr("channels", "chlist", chlist)
              + attr("compression", "compression", bytes([compression]))
              + attr("dataWindow", "box2i", box) + attr("displayWindow", "box2i", box)
              + attr("lineOrder", "lineOrder", b"\0") + attr("pixelAspectRatio", "float", struct.pack("<f", 1))
              + attr("screenWindowCenter", "v2f", struct.pack("<ff", 0, 0))
              + attr("screenWindowWidth", "float", struct.pack("<f", 1)) + b"\0")
    lines = {0: 1, 2: 1, 3: 16}[compression]
    chunks = []
    for r in range(0, h, lines):
        raw = b"".join(channels[n][row].astype(channels[n].dtype.newbyteorder("<")).tobytes()
                       for row in range(r, min(h, r + lines)) for n in names)
        if compression:
            b = np.frombuffer(raw, np.uint8)
            t = np.concatenate([b[0::2], b[1::2]]).astype(np.int64)
            t[1:] = (t[1:] - t[:-1] + 128) & 255
            packed = zlib.compress(t.astype(np.uint8).tobytes())
            raw = packed if len(packed) < len(raw) else raw
        chunks.append(struct.pack("<ii", ymin + r, len(raw)) + raw)
    table_at = len(header)
    offsets, pos = [], table_at + 8 * len(chunks)
    for c in chunks:
        offsets.append(pos)
        pos += len(c)
    return header + struct.pack(f"<{len(offsets)}Q", *offsets) + b"".join(chunks)


@pytest.mark.parametrize("compression", [0, 2, 3])
@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.uint32])
def test_exr_reader_reads_every_supported_kind(tmp_path, compression, dtype):
    rng = np.random.default_rng(compression)
    h, w = 37, 53  # not a multiple of the 16 lines of a ZIP block
    if dtype == np.uint32:
        y = rng.integers(0, 2 ** 24, (h, w)).astype(np.uint32)
    else:
        y = (rng.normal(size=(h, w)) * 100).astype(dtype)
    other = np.zeros((h, w), np.float16)
    path = tmp_path / "h.exr"
    path.write_bytes(_exr_bytes({"Y": y, "A": other, "Z": other}, compression, ymin=-5))
    got = tr.read_exr(path)
    assert got.dtype == np.float32 and got.shape == (h, w)
    assert np.array_equal(got, y.astype(np.float32))
    assert np.array_equal(tr.read_exr(path, "Z"), other.astype(np.float32))


def test_exr_reader_picks_y_then_r_then_the_only_channel(tmp_path):
    a, b = np.full((4, 5), 1.0, np.float32), np.full((4, 5), 2.0, np.float32)
    for chans, want in (({"R": a, "G": b, "B": b}, 1.0), ({"height": b}, 2.0), ({"Y": b, "R": a}, 2.0)):
        p = tmp_path / "c.exr"
        p.write_bytes(_exr_bytes(chans, 3))
        assert np.all(tr.read_exr(p) == want)
    p.write_bytes(_exr_bytes({"G": a, "B": b}, 0))
    with pytest.raises(FormatError, match="none is Y or R"):
        tr.read_exr(p)
    with pytest.raises(FormatError, match="no channel 'Q'"):
        tr.read_exr(p, "Q")


def test_exr_reader_refuses_what_it_does_not_read(tmp_path):
    good = _exr_bytes({"Y": np.ones((20, 8), np.float32)}, 3)
    p = tmp_path / "bad.exr"
    for data, msg in ((b"not an exr file", "not an OpenEXR"),
                      (good[:4] + struct.pack("<I", 2 | 0x200) + good[8:], "tiled"),
                      (good[:4] + struct.pack("<I", 2 | 0x1000) + good[8:], "multi-part"),
                      (good.replace(b"compression\0compression\0\x01\0\0\0\x03",
                                    b"compression\0compression\0\x01\0\0\0\x04"), "compression PIZ"),
                      (good[:len(good) - 40], "truncated|corrupt|bytes"),
                      (good[:30], "truncated")):
        p.write_bytes(data)
        with pytest.raises(FormatError, match=msg):
            tr.read_exr(p)
    with pytest.raises(FormatError, match="no such file"):
        tr.read_exr(tmp_path / "missing.exr")


# ----------------------------------------------------------------------------- planes: exact

@pytest.mark.parametrize("registration", tr.REGISTRATIONS)
def test_a_plane_has_its_exact_height_gradient_normal_and_slope(registration):
    a, b, c = 0.35, -0.2, 40.0  # h = a x + b y + c
    X, Y = _centres((41, 83), registration=registration)
    terrain = tr.Terrain(a * X + b * Y + c, EXTENT, (0.0, 1.0), registration=registration)
    x, y = _inner_points(20000)
    if registration == "area":  # keep inside the hull of the pixel centres (half a pixel in)
        x, y = _inner_points(20000, margin=0.015)
    s = terrain.sample(x, y)
    assert np.allclose(s.height, a * x + b * y + c, atol=1e-9)
    assert np.allclose(terrain.gradient(x, y), [a, b], atol=1e-12)
    n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    assert np.allclose(s.normal, n, atol=1e-12)
    assert np.allclose(np.linalg.norm(s.normal, axis=1), 1.0)
    assert np.allclose(s.slope, math.degrees(math.atan(math.hypot(a, b))), atol=1e-9)


def test_a_ramp_of_known_angle_gives_that_slope_in_a_16_bit_png(tmp_path):
    angle = 30.0  # rises towards the east
    w, h = 257, 65
    X, _ = _centres((h, w))
    span = 400.0 - 400.0 / w  # from the first to the last pixel centre
    v = (X - X[0, 0]) / span  # 0 .. 1
    img = np.round(v * 65535).astype(np.uint16)
    write_png(tmp_path / "ramp.png", img)
    top = span * math.tan(math.radians(angle))
    terrain = tr.Terrain.from_file(tmp_path / "ramp.png", EXTENT, (0.0, top))
    x, y = _inner_points(5000, margin=0.01)
    slope = terrain.slope(x, y)
    # quantisation: heights within top / 65535 / 2, so a cell's rise within that of its true rise
    dx = 400.0 / w
    rise_err = top / 65535 / dx
    assert np.abs(slope - angle).max() < math.degrees(rise_err) + 1e-9
    assert terrain.slope_between(x, y, 29.9, 30.1).all() and not terrain.slope_between(x, y, 0, 29).any()
    assert np.abs(terrain.height(x, y) - top * (x - X[0, 0]) / span).max() <= top / 65535


# ----------------------------------------------------------------------------- analytic terrains

def _paraboloid(X, Y):
    cx, cy = 100.0, 150.0
    return 1.0 - ((X - cx) ** 2 / 200.0 ** 2 + (Y - cy) ** 2 / 100.0 ** 2) * 0.5  # in [0.5, 1]


def _paraboloid_gradient(x, y, scale):
    return np.stack([-(x - 100.0) / 200.0 ** 2 * scale, -(y - 150.0) / 100.0 ** 2 * scale], axis=-1)


def test_paraboloid_in_a_16_bit_png(tmp_path):
    h, w = 300, 600
    X, Y = _centres((h, w))
    img = np.round(_paraboloid(X, Y) * 65535).astype(np.uint16)
    write_png(tmp_path / "p.png", img)
    lo, hi = -20.0, 80.0
    terrain = tr.Terrain.from_file(tmp_path / "p.png", EXTENT, (lo, hi))
    x, y = _inner_points(100000, margin=0.01)
    want = lo + (hi - lo) * _paraboloid(x, y)
    quant = (hi - lo) / 65535 / 2
    # bilinear error of a quadratic: |h_xx| dx^2 / 8 + |h_yy| dy^2 / 8
    dx, dy = 400 / w, 200 / h
    interp = (hi - lo) * 0.5 * (2 / 200.0 ** 2 * dx ** 2 + 2 / 100.0 ** 2 * dy ** 2) / 8
    assert np.abs(terrain.height(x, y) - want).max() <= quant + interp + 1e-9
    g_want = _paraboloid_gradient(x, y, hi - lo)
    g = terrain.gradient(x, y)
    # a secant across one cell: error |h_xx| dx / 2 (h_xy = 0), plus the quantisation 2 q / dx
    bx = (hi - lo) * 0.5 * 2 / 200.0 ** 2 * dx / 2 + 2 * quant / dx
    by = (hi - lo) * 0.5 * 2 / 100.0 ** 2 * dy / 2 + 2 * quant / dy
    assert np.abs(g - g_want)[:, 0].max() <= bx and np.abs(g - g_want)[:, 1].max() <= by
    slope_want = np.degrees(np.arctan(np.hypot(*g_want.T)))
    assert np.abs(terrain.slope(x, y) - slope_want).max() <= math.degrees(math.hypot(bx, by))
    assert np.abs(terrain.slope(x, y) - slope_want).mean() < 0.1
    n = terrain.normal(x, y)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0) and np.all(n[:, 2] > 0)
    # the normal leans downhill: away from the summit at (100, 150)
    away = np.stack([x - 100.0, y - 150.0], axis=1)
    far = np.hypot(*away.T) > 20
    assert np.all(np.einsum("ij,ij->i", n[far, :2], away[far]) > 0)
    # altitude masks: a disc around the summit
    top = terrain.altitude_between(x, y, lo + (hi - lo) * 0.9, hi)
    inside = ((x - 100) ** 2 / 200 ** 2 + (y - 150) ** 2 / 100 ** 2) * 0.5 < 0.1
    assert np.mean(top == inside) > 0.999


def _sine(X, Y):
    return np.sin(2 * math.pi * X / 200.0) * np.cos(2 * math.pi * Y / 100.0)


@pytest.mark.parametrize("dtype,compression", [(np.float32, 0), (np.float16, 3), (np.float32, 2)])
def test_sine_terrain_in_exr(tmp_path, dtype, compression):
    h, w = 400, 800
    X, Y = _centres((h, w))
    values = (20.0 * _sine(X, Y)).astype(dtype)  # world units, offset by the height range below
    (tmp_path / "s.exr").write_bytes(_exr_bytes({"R": values, "G": values, "B": values}, compression))
    terrain = tr.Terrain.from_file(tmp_path / "s.exr", EXTENT, (100.0, 101.0))  # height = 100 + value
    x, y = _inner_points(100000, margin=0.01)
    want = 20.0 * _sine(x, y) + 100.0
    quant = 2.0 ** -7 if dtype == np.float16 else 2.0 ** -20  # half a step of |values| < 32
    k2 = (2 * math.pi / 200) ** 2 + (2 * math.pi / 100) ** 2
    interp = 20.0 * k2 * (400 / w) ** 2 / 8 * 2
    assert np.abs(terrain.height(x, y) - want).max() <= quant + interp
    gx = 20.0 * 2 * math.pi / 200 * np.cos(2 * math.pi * x / 200) * np.cos(2 * math.pi * y / 100)
    gy = -20.0 * 2 * math.pi / 100 * np.sin(2 * math.pi * x / 200) * np.sin(2 * math.pi * y / 100)
    slope_want = np.degrees(np.arctan(np.hypot(gx, gy)))
    s = terrain.sample(x, y)
    # secants across a cell: |h_xx| dx / 2 + |h_xy| dy, plus the quantisation 2 q / dx
    amp, ka, kb, d = 20.0, 2 * math.pi / 200, 2 * math.pi / 100, 0.5
    bx = amp * ka * ka * d / 2 + amp * ka * kb * d + 2 * quant / d
    by = amp * kb * kb * d / 2 + amp * ka * kb * d + 2 * quant / d
    g = terrain.gradient(x, y)
    assert np.abs(g[:, 0] - gx).max() <= bx and np.abs(g[:, 1] - gy).max() <= by
    assert np.abs(s.slope - slope_want).max() <= math.degrees(math.hypot(bx, by))
    assert np.abs(s.slope - slope_want).mean() < (0.2 if dtype == np.float32 else 1.0)
    assert np.allclose(np.linalg.norm(s.normal, axis=1), 1.0)
    want_n = np.stack([-gx, -gy, np.ones_like(gx)], axis=1)
    want_n /= np.linalg.norm(want_n, axis=1, keepdims=True)
    off = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", s.normal, want_n), -1, 1)))
    assert off.max() <= math.degrees(math.hypot(bx, by)) and off.mean() < (0.2 if dtype == np.float32 else 1.0)


# ----------------------------------------------------------------------------- conventions

def test_row_0_is_north():
    img = np.zeros((10, 4), np.uint16)
    img[0] = 65535  # the first row is high
    terrain = tr.Terrain(img, EXTENT, (0.0, 10.0))
    x0, y0, x1, y1 = EXTENT
    assert terrain.height(0.0, y1 - 1) == 10.0 and terrain.height(0.0, y0 + 1) == 0.0
    g = terrain.gradient(0.0, y1 - 15.0)  # between the first two row centres: rising to the north
    assert g[1] > 0 and g[0] == 0
    assert terrain.normal(0.0, y1 - 15.0)[1] < 0  # facing south, downhill
    # columns grow east
    img = np.zeros((4, 10), np.uint8)
    img[:, -1] = 255
    assert tr.Terrain(img, EXTENT, (0, 1)).height(x1 - 1, 100.0) == 1.0


def test_pixel_centres_hold_the_pixel_values_and_edges_are_clamped():
    rng = np.random.default_rng(2)
    img = rng.integers(0, 65536, (17, 23)).astype(np.uint16)
    lo, hi = -5.0, 15.0
    terrain = tr.Terrain(img, EXTENT, (lo, hi))
    X, Y = _centres(img.shape)
    assert np.allclose(terrain.height(X, Y), lo + (hi - lo) * img / 65535.0, atol=1e-12)
    x0, y0, x1, y1 = EXTENT
    # beyond the extent (and in the outer half pixel) the edge values continue flat
    far = terrain.sample(np.array([x0 - 1e4, x1 + 50, 0.0, 0.0, x0 - 1, x1 + 1]),
                         np.array([0.0, 100.0, y1 + 1e3, y0 - 7, y1 + 1, y0 - 1]))
    want = lo + (hi - lo) / 65535.0 * np.array([
        np.interp(0.0, Y[::-1, 0], img[::-1, 0]), np.interp(100.0, Y[::-1, 0], img[::-1, -1]),
        np.interp(0.0, X[0], img[0]), np.interp(0.0, X[0], img[-1]), img[0, 0], img[-1, -1]])
    assert np.allclose(far.height, want)
    assert np.allclose(far.normal[4:], [0, 0, 1]) and np.all(far.slope[4:] == 0)
    # clamped in x only: the x derivative is 0, the y derivative is the edge column's
    g = terrain.gradient(x0 - 10.0, 150.0)
    assert g[0] == 0.0 and g[1] != 0.0
    # 'point' registration: the corner pixels sit on the extent's corners
    pt = tr.Terrain(img, EXTENT, (lo, hi), registration="point")
    assert np.isclose(pt.height(x0, y1), lo + (hi - lo) * img[0, 0] / 65535)
    assert np.isclose(pt.height(x1, y0), lo + (hi - lo) * img[-1, -1] / 65535)


def test_analytic_gradient_is_the_derivative_of_the_height():
    rng = np.random.default_rng(8)
    terrain = tr.Terrain(rng.random((30, 40)), EXTENT, (0.0, 50.0))
    x, y = _inner_points(3000, margin=0.05)
    e = 1e-5
    fd = np.stack([(terrain.height(x + e, y) - terrain.height(x - e, y)) / (2 * e),
                   (terrain.height(x, y + e) - terrain.height(x, y - e)) / (2 * e)], axis=1)
    g = terrain.gradient(x, y)
    # away from cell borders (where the one-sided derivative of the patch is used) they agree
    X, Y = _centres((30, 40))
    cx, cy = (x - X[0, 0]) / (X[0, 1] - X[0, 0]), (Y[0, 0] - y) / (Y[0, 0] - Y[1, 0])
    ok = (np.abs(cx - np.round(cx)) > 1e-3) & (np.abs(cy - np.round(cy)) > 1e-3)
    assert ok.sum() > 2900
    assert np.allclose(g[ok], fd[ok], atol=1e-6 * 50, rtol=1e-6)


def test_a_one_pixel_image_is_flat_and_shapes_broadcast():
    t = tr.Terrain(np.array([[0.25]]), EXTENT, (0, 8))
    s = t.sample(np.zeros((3, 2)), 100.0)
    assert s.height.shape == (3, 2) and np.all(s.height == 2.0)
    assert s.normal.shape == (3, 2, 3) and np.all(s.slope == 0)


def test_mask_combines_slope_and_altitude():
    X, Y = _centres((50, 100))
    terrain = tr.Terrain(np.where(X < 100, 0.1 * X, 10.0 + 0.0 * X), EXTENT, (0, 1))
    x, y = _inner_points(20000, margin=0.05)
    m = terrain.mask(x, y, slope=(0, 1), altitude=(5, 20))
    assert np.array_equal(m, terrain.slope_between(x, y, 0, 1) & terrain.altitude_between(x, y, 5, 20))
    assert m.any() and not m.all()
    assert np.array_equal(terrain.mask(x, y), np.ones(len(x), bool))


def test_bad_arguments_are_refused(tmp_path):
    img = np.zeros((4, 4), np.uint16)
    for extent, msg in (((0, 0, 0, 1), "empty"), ((0, 0, 1), "four numbers"), ((0, 0, np.inf, 1), "finite")):
        with pytest.raises(CornerTilesError, match=msg):
            tr.Terrain(img, extent)
    with pytest.raises(CornerTilesError, match="low <= high"):
        tr.Terrain(img, EXTENT, (5, 1))
    with pytest.raises(CornerTilesError, match="registration"):
        tr.Terrain(img, EXTENT, registration="corner")
    with pytest.raises(CornerTilesError, match="2 x 2"):
        tr.Terrain(np.zeros((1, 5)), EXTENT, registration="point")
    with pytest.raises(CornerTilesError, match="NaN"):
        tr.Terrain(np.full((2, 2), np.nan), EXTENT)
    with pytest.raises(CornerTilesError, match="2-D"):
        tr.Terrain(np.zeros(5), EXTENT)
    t = tr.Terrain(img, EXTENT)
    with pytest.raises(CornerTilesError, match="0..90"):
        t.slope_between([0], [0], -1, 10)
    with pytest.raises(CornerTilesError, match="finite coordinates"):
        t.height([np.nan], [0])
    with pytest.raises(FormatError, match="no such file"):
        tr.Terrain.from_file(tmp_path / "none.png", EXTENT)
    write_png(tmp_path / "a.png", img)
    with pytest.raises(CornerTilesError, match="channel"):
        tr.read_height_image(tmp_path / "a.png", "R")


def test_a_million_points_are_fast():
    rng = np.random.default_rng(0)
    terrain = tr.Terrain(rng.integers(0, 65536, (1024, 1024)).astype(np.uint16), EXTENT, (0, 100))
    x, y = _inner_points(1_500_000, margin=-0.05)  # some outside: clamped
    t = time.perf_counter()
    s = terrain.sample(x, y)
    took = time.perf_counter() - t
    assert s.height.shape == (1_500_000,) and np.all(np.isfinite(s.normal))
    assert took < 5.0, took  # ~0.3 s on one core


# ----------------------------------------------------------------------------- EXR from Blender

@pytest.mark.blender
@pytest.mark.parametrize("codec,depth", [("NONE", "32"), ("ZIP", "16"), ("ZIP", "32"), ("ZIPS", "16")])
def test_exr_written_by_blender_reads_back(bpy_clean, tmp_path, codec, depth):
    bpy = bpy_clean
    h, w = 40, 70
    X, Y = _centres((h, w))
    values = (20.0 * _sine(X, Y) + 100.0).astype(np.float32)  # row 0 = north
    img = bpy.data.images.new("height", w, h, float_buffer=True)
    px = np.ones((h, w, 4), np.float32)
    px[..., 0] = px[..., 1] = px[..., 2] = values[::-1]  # Blender's pixels start at the south edge
    img.pixels.foreach_set(px.ravel())
    path = tmp_path / f"h_{codec}_{depth}.exr"
    img.filepath_raw = str(path)
    img.file_format = "OPEN_EXR"
    scene = bpy.context.scene
    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.exr_codec = codec
    settings.color_depth = depth
    settings.color_mode = "RGB"
    img.save_render(str(path), scene=scene)
    bpy.data.images.remove(img)
    got = tr.read_exr(path)
    tol = 100 * 2 ** -10 if depth == "16" else 1e-5
    assert got.shape == (h, w) and np.abs(got - values).max() <= tol
    terrain = tr.Terrain.from_file(path, EXTENT)
    assert np.abs(terrain.height(X, Y) - values).max() <= tol
