# SPDX-License-Identifier: GPL-3.0-or-later
"""Texture tile set construction: exact seamlessness, shared cuts across channels, balance, errors."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data
from scipy import ndimage

from core.errors import CornerTilesError
from core.tiling.packing import get_packing
from core.texture import build_tileset, load_example, read_tileset, render
from core.texture import build as build_mod
from core.texture.imageio import write_png
from core.tiling.tiles import tile_corners

T = 32


@pytest.fixture(scope="module")
def gravel():
    return skimage.data.gravel()[:200, :200]


@pytest.fixture(scope="module")
def set2(gravel):
    return build_tileset([load_example(gravel, name="gravel")], 2, T, gutter=0, seed=7)


@pytest.fixture(scope="module")
def set3():
    g = skimage.data.grass()[:160, :240]
    return build_tileset([load_example(g, name="grass")], 3, T, gutter=0, seed=3)


def _strips(ts, m):
    c = ts.colors
    out = {}
    for t in range(c ** 4):
        tile = ts.tile(t)
        nw, sw, se, ne = (int(v) for v in tile_corners(t, c))
        out[t] = dict(
            north=((nw, ne), tile[:m]), south=((sw, se), tile[-m:]),
            west=((nw, sw), tile[:, :m]), east=((ne, se), tile[:, -m:]),
            c_nw=(nw, tile[:m, :m]), c_ne=(ne, tile[:m, -m:]), c_sw=(sw, tile[-m:, :m]), c_se=(se, tile[-m:, -m:]))
    return out


@pytest.mark.parametrize("which", ["set2", "set3"])
def test_border_strips_depend_only_on_the_border_colors(which, request):
    ts = request.getfixturevalue(which)
    m = ts.meta["method"]["margin"]
    strips = _strips(ts, m)
    for side in ("north", "south", "west", "east", "c_nw", "c_ne", "c_sw", "c_se"):
        ref = {}
        for t, s in strips.items():
            key, px = s[side]
            if key in ref:
                assert np.array_equal(ref[key], px), f"tile {t} {side} strip differs for colors {key}"
            else:
                ref[key] = px
        n_keys = ts.colors ** (1 if side.startswith("c_") else 2)
        assert len(ref) == n_keys


@pytest.mark.parametrize("which", ["set2", "set3"])
def test_every_matching_neighbour_pair_is_continuous_in_the_source(which, request):
    """Across every border of every matching pair, the pixels on both sides are neighbours in the
    example (same example, source offset exactly one pixel), except where a cut crosses the border:
    with edge patches the two cuts at the edge patch's ends (one pixel each, inside the end overlaps),
    without them the one column/row where the edge's seam crosses."""
    ts = request.getfixturevalue(which)
    c = ts.colors
    maps = ts.tile_maps
    ep = ts.meta["method"]["edge_patches"]
    assert ep is not None
    T = ts.tile_size
    pos = np.arange(T)
    in_ends = ((pos >= ep["corner"]) & (pos < ep["corner"] + ep["overlap"])) | \
        ((pos >= T - ep["corner"] - ep["overlap"]) & (pos < T - ep["corner"]))
    nw, sw, se, ne = (np.asarray(v) for v in tile_corners(np.arange(c ** 4), c))
    checked = 0
    for x in range(c ** 4):
        # Y below X needs (nw, ne)_Y = (sw, se)_X; Z east of X needs (nw, sw)_Z = (ne, se)_X
        for y in np.flatnonzero((nw == sw[x]) & (ne == se[x])):
            a, b = maps[x][-1], maps[y][0]
            ok = (a[:, 0] == b[:, 0]) & (b[:, 1] - a[:, 1] == 1) & (b[:, 2] == a[:, 2])
            assert (~ok).sum() <= 2 and in_ends[~ok].all(), (x, y)
            checked += 1
        for z in np.flatnonzero((nw == ne[x]) & (sw == se[x])):
            a, b = maps[x][:, -1], maps[z][:, 0]
            ok = (a[:, 0] == b[:, 0]) & (b[:, 2] - a[:, 2] == 1) & (b[:, 1] == a[:, 1])
            assert (~ok).sum() <= 2 and in_ends[~ok].all(), (x, z)
            checked += 1
    assert checked == 2 * c ** 4 * c ** 2


def test_atlas_is_the_packing_and_pixels_come_from_the_example(set2, gravel):
    ts = set2
    rows = get_packing(2)
    atlas = ts.images["color"]
    for r in range(4):
        for col in range(4):
            assert np.array_equal(atlas[r * T : (r + 1) * T, col * T : (col + 1) * T], ts.tile(rows[r, col]))
    smap = ts.source_map
    copy = gravel[smap[..., 1], smap[..., 2]].astype(int)
    healed = atlas[..., 0].astype(int) - copy
    assert healed.any()                                 # seam healing is on by default
    # without healing every atlas pixel is the example pixel its source map names
    pure = build_tileset([load_example(gravel, name="gravel")], 2, T, gutter=0, seed=7, heal=0)
    assert np.array_equal(pure.source_map, smap)        # healing changes no cut and no choice
    assert np.array_equal(pure.images["color"][..., 0], copy)


def test_seam_healing_is_a_smooth_offset_inside_the_centres_only(set2, gravel):
    """Healing adds a smooth offset over each centre patch: nothing changes in the border strips
    (so borders stay identical for all tiles), the offset has no detail of its own (its pixel
    differences are small against the texture's), and the cuts get smoother."""
    from core.texture import measures

    ts = set2
    m = ts.meta["method"]["margin"]
    smap = ts.source_map
    off = ts.images["color"][..., 0].astype(float) - gravel[smap[..., 1], smap[..., 2]]
    tiles = off.reshape(4, T, 4, T).transpose(0, 2, 1, 3).reshape(16, T, T)
    ring = np.ones((T, T), bool)
    ring[m : T - m, m : T - m] = False
    assert not tiles[:, ring].any()
    own = np.diff(tiles, axis=2)
    tex = np.diff(gravel.astype(float), axis=1)
    assert own.std() < 0.25 * tex.std()
    pure = build_tileset([load_example(gravel, name="gravel")], 2, T, gutter=0, seed=7, heal=0)
    cells = (8, 8)
    sm = measures.render_source_map(ts, cells, mode="stochastic", seed=2)
    healed = measures.cut_ratio(render(ts, cells=cells, px_per_cell=T, mode="stochastic", seed=2), sm)
    plain = measures.cut_ratio(render(pure, cells=cells, px_per_cell=T, mode="stochastic", seed=2), sm)
    assert healed < plain


def test_gutter_holds_the_neighbouring_packing_content(gravel):
    ex = load_example(gravel, name="gravel")
    plain = build_tileset([ex], 2, T, gutter=0, seed=11).images["color"]
    g = 5
    padded = build_tileset([ex], 2, T, gutter=g, seed=11)
    cell = T + 2 * g
    assert padded.images["color"].shape[:2] == (4 * cell, 4 * cell)
    n = 4 * T
    for r in range(4):
        for c in range(4):
            idx_r = (np.arange(-g, T + g) + r * T) % n
            idx_c = (np.arange(-g, T + g) + c * T) % n
            want = plain[np.ix_(idx_r, idx_c)]
            got = padded.images["color"][r * cell : (r + 1) * cell, c * cell : (c + 1) * cell]
            assert np.array_equal(got, want)


def test_extra_channels_share_exactly_the_same_cuts():
    rng = np.random.default_rng(0)
    color = (skimage.data.gravel()[:150, :150, None] * np.ones(3, np.uint8)).astype(np.uint8)
    yy, xx = np.mgrid[0:150, 0:150]
    coord = np.stack([yy, xx, np.full_like(yy, 7)], axis=-1).astype(np.uint16) * 300  # 16-bit channel
    rough = rng.integers(0, 255, (150, 150), dtype=np.uint8)
    ex = load_example(color, {"normal": coord, "roughness": rough}, name="ex")
    ts = build_tileset([ex], 2, T, gutter=3, seed=5, heal=0)     # pure copies: exact decoding
    assert ts.channel_names == ["color", "normal", "roughness"]
    chans = {ch["name"]: ch for ch in ts.meta["channels"]}
    assert chans["color"]["colorspace"] == "sRGB" and chans["normal"]["colorspace"] == "Non-Color"
    assert chans["normal"]["bit_depth"] == 16 and chans["roughness"]["bit_depth"] == 8
    smap = ts.source_map
    n = ts.images["normal"]
    assert np.array_equal(n[..., 0] // 300, smap[..., 1]) and np.array_equal(n[..., 1] // 300, smap[..., 2])
    assert np.array_equal(ts.images["roughness"][..., 0], rough[smap[..., 1], smap[..., 2]])
    # healed: the same cuts for every channel; each channel only gains its own smooth offset
    healed = build_tileset([ex], 2, T, gutter=3, seed=5)
    assert np.array_equal(healed.source_map, smap)
    for name in ("color", "normal", "roughness"):
        d = healed.images[name].astype(np.int64) - ts.images[name].astype(np.int64)
        assert d.shape == ts.images[name].shape


def test_balanced_selection_over_two_examples():
    a = load_example(skimage.data.gravel()[:128, :128], name="a")
    b = load_example(skimage.data.gravel()[300:460, 250:500], name="b")
    ts = build_tileset([a, b], 2, T, seed=2)
    assert ts.meta["method"]["centre_patches_per_example"] == [8, 8]
    assert [cp["example"] for cp in ts.meta["method"]["corner_patches"]] == [0, 1]
    used = set(np.unique(ts.source_map[..., 0]))
    assert used == {0, 1}


def test_by_color_assignment_makes_uniform_tiles_from_their_example():
    a = load_example(skimage.data.gravel()[:128, :128], name="a")
    b = load_example(skimage.data.grass()[:128, :128], name="b")
    ts = build_tileset([a, b], 2, T, seed=2, assign="by-color")
    for t, ex in ((0, 0), (15, 1)):  # all corners 0 / all corners 1
        assert set(np.unique(ts.tile_maps[t][..., 0])) == {ex}


def test_same_seed_same_pixels_and_other_seed_differs(gravel):
    ex = load_example(gravel, name="g")
    a = build_tileset([ex], 2, T, seed=9).images["color"]
    b = build_tileset([ex], 2, T, seed=9).images["color"]
    c = build_tileset([ex], 2, T, seed=10).images["color"]
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_progress_reports_every_stage(gravel, tmp_path):
    seen = []
    build_tileset([load_example(gravel)], 2, T, seed=1, out=tmp_path / "s",
                  progress=lambda stage, f: seen.append((stage, f)))
    stages = [s for s, _ in seen]
    for st in ("read", "corners", "edges", "tiles", "atlas", "write"):
        assert st in stages
    assert all(0.0 <= f <= 1.0 for _, f in seen)


def test_written_set_reads_back_identically_16_bit_rgba(tmp_path):
    rng = np.random.default_rng(1)
    base = skimage.data.gravel()[:120, :120].astype(np.uint16) * 257
    img = np.stack([base, base // 2, 65535 - base, rng.integers(0, 65535, base.shape).astype(np.uint16)], -1)
    src = tmp_path / "ex16.png"
    write_png(src, img)
    ts = build_tileset([load_example(src)], 2, T, gutter=2, seed=4, out=tmp_path / "set")
    back = read_tileset(tmp_path / "set")
    assert back.meta["channels"][0]["bit_depth"] == 16 and back.meta["channels"][0]["components"] == 4
    assert back.images["color"].dtype == np.uint16
    assert np.array_equal(back.images["color"], ts.images["color"])
    assert back.meta["sources"][0]["file"] == "ex16.png"
    assert len(back.meta["sources"][0]["sha256"]) == 64


# ------------------------------------------------------------------ bad input and atomic output

def test_bad_colors_and_tile_sizes(gravel):
    ex = load_example(gravel)
    for c in (1, 5, 2.5):
        with pytest.raises(CornerTilesError, match="colors"):
            build_tileset([ex], c, T)
    for t in (15, 33, 8):
        with pytest.raises(CornerTilesError, match="tile size"):
            build_tileset([ex], 2, t)
    for kw, word in (({"candidates": 0}, "candidates"), ({"candidates": 2.5}, "candidates"),
                     ({"corner_square": -1}, "corner square"), ({"corner_square": 3.5}, "corner square"),
                     ({"balance": -1}, "balance"), ({"cover_weight": float("nan")}, "cover_weight"),
                     ({"coverage_bias": "x"}, "coverage_bias"), ({"cut_band": 1}, "cut band")):
        with pytest.raises(CornerTilesError, match=word):
            build_tileset([ex], 2, T, **kw)


def test_example_too_small_names_the_file(tmp_path):
    p = tmp_path / "tiny.png"
    write_png(p, np.zeros((30, 30), np.uint8))
    with pytest.raises(CornerTilesError, match=r"tiny\.png.*too small"):
        build_tileset([load_example(p)], 2, T)


def test_unreadable_and_truncated_files_name_the_file(tmp_path, gravel):
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"this is not an image at all")
    with pytest.raises(CornerTilesError, match="junk.png"):
        load_example(junk)
    good = tmp_path / "good.png"
    write_png(good, gravel)
    cut = tmp_path / "cut.png"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(CornerTilesError, match="cut.png.*truncated"):
        load_example(cut)


@pytest.mark.parametrize("suffix", [".jpg", ".tif"])
def test_truncated_jpeg_and_tiff_name_the_file(tmp_path, gravel, suffix):
    import imageio.v3 as iio

    good = tmp_path / f"good{suffix}"
    iio.imwrite(good, gravel)
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(CornerTilesError, match=f"cut\\{suffix}.*truncated"):
        load_example(cut)


def test_channel_size_mismatch(gravel):
    with pytest.raises(CornerTilesError, match="normal.*same size"):
        load_example(gravel, {"normal": np.zeros((10, 10, 3), np.uint8)}, name="g")


def test_memory_limit(gravel, monkeypatch):
    monkeypatch.setattr(build_mod, "_available_memory", lambda: 1 << 20)
    with pytest.raises(CornerTilesError, match="memory"):
        build_tileset([load_example(gravel)], 2, T)


def test_nothing_is_written_when_the_build_fails(tmp_path, gravel, monkeypatch):
    out = tmp_path / "set"
    with pytest.raises(CornerTilesError):
        build_tileset([load_example(gravel)], 2, 196, out=out)
    from core.texture import tileset_io

    def boom(path, img):
        raise OSError("disk full")

    monkeypatch.setattr(tileset_io, "write_png", boom)
    with pytest.raises(OSError):
        build_tileset([load_example(gravel)], 2, T, out=out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_bundled_skimage_examples():
    ex = load_example("skimage:gravel")
    assert ex.color.shape == (512, 512, 1) and ex.name == "gravel.png"
    assert np.array_equal(ex.color[..., 0], skimage.data.gravel())
    with pytest.raises(CornerTilesError, match="skimage:wood"):
        load_example("skimage:wood")


def test_rebuilding_into_an_existing_set_replaces_it_and_refuses_other_folders(tmp_path, gravel):
    ex = load_example(gravel)
    out = tmp_path / "set"
    build_tileset([ex], 2, T, seed=1, out=out)
    second = build_tileset([ex], 2, T, seed=2, out=out)
    assert read_tileset(out).meta["seed"] == 2
    assert np.array_equal(read_tileset(out).images["color"], second.images["color"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]
    other = tmp_path / "photos"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    with pytest.raises(CornerTilesError, match="not a tile set"):
        build_tileset([ex], 2, T, seed=1, out=other)
    assert (other / "keep.txt").read_text() == "mine"


def test_gray_and_rgb_examples_mix_into_an_rgb_atlas():
    g = load_example(skimage.data.gravel()[:128, :128], name="gray")
    rgb = load_example(skimage.data.astronaut()[200:360, 200:360], name="rgb")
    ts = build_tileset([g, rgb], 2, T, seed=3, heal=0)            # pure copies: exact sources
    assert ts.meta["channels"][0]["components"] == 3
    atlas, smap = ts.images["color"], ts.source_map
    from_gray = smap[..., 0] == 0
    assert from_gray.any() and (~from_gray).any()
    px = atlas[from_gray]
    assert np.array_equal(px[:, 0], px[:, 1]) and np.array_equal(px[:, 0], px[:, 2])
    ys, xs = smap[..., 1][~from_gray], smap[..., 2][~from_gray]
    assert np.array_equal(atlas[~from_gray], rgb.color[ys, xs])


def test_defaults_pick_four_colors_and_a_tile_size_from_the_example():
    """Without colors and tile size the build takes C = 4 and the largest tile (multiple of 16,
    at most 128 px) whose corner patch fits three times into the smallest example side."""
    from core.texture.build import DEFAULT_COLORS, default_overlap, default_tile_size

    g = skimage.data.gravel()
    for side in (96, 128, 200, 512, 1024):
        t = default_tile_size([g[:side, : side + 40]])
        assert t % 16 == 0 and 16 <= t <= 128
        assert 3 * (t + default_overlap(t)) <= side
        assert t == 128 or 3 * (t + 16 + default_overlap(t + 16)) > side
    ts = build_tileset([load_example(g[:96, :96], name="small")], seed=1)
    assert (ts.colors, ts.tile_size) == (DEFAULT_COLORS, default_tile_size([g[:96, :96]])) == (4, 16)


def test_cli_build_without_colors_and_tile_size(tmp_path):
    path = tmp_path / "small.png"
    write_png(path, skimage.data.gravel()[:96, :96, None])
    from core.cli import main

    assert main(["texture", "build", "--example", str(path), "--out", str(tmp_path / "set"), "--quiet"]) == 0
    meta = read_tileset(tmp_path / "set").meta
    assert (meta["colors"], meta["tile_size"]) == (4, 16)


def _courses(size=256, period=32, seed=0):
    """A synthetic floor of 32 px courses: dark 2 px gaps, one random grey level and grain per
    course section, joints at random places."""
    rng = np.random.default_rng(seed)
    img = np.zeros((size, size))
    for y0 in range(0, size, period):
        x = -int(rng.integers(0, 60))
        while x < size:
            length = int(rng.integers(40, 90))
            img[y0 : y0 + period, max(0, x) : x + length] = rng.uniform(0.35, 0.8)
            img[y0 : y0 + period, max(0, x) : max(0, x) + 1] = 0.15
            x += length
        img[y0 : y0 + 2] = 0.1
    img += 0.05 * ndimage.gaussian_filter(rng.standard_normal((size, size)), (0.6, 4))
    return np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)


def test_structure_period_found_in_courses_and_not_in_random_textures():
    from core.texture.build import structure_periods

    assert structure_periods(_courses(period=32)) == (32, 0)
    assert structure_periods(_courses(period=48).T) == (0, 48)
    assert structure_periods(skimage.data.gravel()) == (0, 0)
    assert structure_periods(skimage.data.grass()) == (0, 0)
    assert structure_periods(np.zeros((64, 64), np.uint8)) == (0, 0)


def test_structured_example_keeps_its_courses_across_every_tile():
    """With a tile size that is a multiple of the course period every patch is taken at one phase:
    every tile pixel at in-tile row r comes from an example row congruent to phase + r, so gaps run
    straight across cuts and tile borders. Without the alignment they do not."""
    from core.texture.build import default_tile_size

    ex = _courses(period=32)
    assert default_tile_size([ex]) % 32 == 0
    ts = build_tileset([load_example(ex, name="courses")], 2, 64, seed=3)
    assert ts.meta["method"]["structure_period"] == [32, 0] and ts.meta["method"]["structure_aligned"]
    rows = ts.tile_maps[..., 1].astype(np.int64) - np.arange(64)[None, :, None]
    assert np.unique(rows % 32).size == 1
    off = build_tileset([load_example(ex, name="courses")], 2, 64, seed=3, structure=False)
    assert not off.meta["method"]["structure_aligned"]
    rows = off.tile_maps[..., 1].astype(np.int64) - np.arange(64)[None, :, None]
    assert np.unique(rows % 32).size > 1
    # a tile size that is no multiple of the period cannot keep the courses: no alignment
    odd = build_tileset([load_example(ex, name="courses")], 2, 48, seed=3)
    assert odd.meta["method"]["structure_period"] == [32, 0] and not odd.meta["method"]["structure_aligned"]


def test_cli_notes_a_tile_size_that_breaks_the_courses(tmp_path, capsys):
    from core.cli import main

    path = tmp_path / "courses.png"
    write_png(path, _courses(period=32)[:, :, None])
    assert main(["texture", "build", "--example", str(path), "--colors", "2", "--tile-size", "48",
                 "--out", str(tmp_path / "a"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "repeat every 32 px" in out and "--tile-size 32" in out
    assert main(["texture", "build", "--example", str(path), "--colors", "2", "--tile-size", "64",
                 "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert "note:" not in capsys.readouterr().out
