# SPDX-License-Identifier: GPL-3.0-or-later
"""CPU reference renderer: exact pixels, sampling convention, gutter independence, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data

from core.cli import main
from core.errors import CornerTilesError
from core.texture import build_tileset, load_example, read_tileset, render, render_tiles
from core.texture.imageio import read_image, write_png
from core.tiling.tiles import tiles_from_corners

T = 32


@pytest.fixture(scope="module")
def sets():
    ex = load_example(skimage.data.gravel()[:200, :200], name="gravel")
    return {g: build_tileset([ex], 2, T, gutter=g, seed=21) for g in (0, 3)}


def _random_tiles(w, h, colors=2, seed=0):
    corners = np.random.default_rng(seed).integers(0, colors, (h + 1, w + 1))
    return tiles_from_corners(corners, colors)  # row 0 = south


def test_nearest_at_one_texel_per_pixel_reproduces_the_tiles(sets):
    ts = sets[3]
    tiles = _random_tiles(5, 4)
    img = render_tiles(ts, tiles, T, "nearest")
    assert img.shape == (4 * T, 5 * T, 1)
    for row in range(4):              # array row of the grid = j (south = 0); image rows go north -> south
        for col in range(5):
            block = img[(3 - row) * T : (4 - row) * T, col * T : (col + 1) * T]
            assert np.array_equal(block, ts.tile(tiles[row, col]) / 255.0)


def test_bilinear_equals_nearest_on_texel_centres(sets):
    tiles = _random_tiles(3, 3, seed=1)
    a = render_tiles(sets[0], tiles, T, "nearest")
    b = render_tiles(sets[0], tiles, T, "bilinear")
    assert np.allclose(a, b, atol=1e-12)


@pytest.mark.parametrize("k", [7, 48, 80])
def test_gutter_does_not_change_the_picture(sets, k):
    """Bilinear taps that leave a tile read the gutter (G=3) or the packing neighbour (G=0); both
    hold what every valid neighbour has there, so both atlases render the same image."""
    tiles = _random_tiles(6, 5, seed=k)
    for f in ("nearest", "bilinear"):
        a = render_tiles(sets[0], tiles, k, f)
        b = render_tiles(sets[3], tiles, k, f)
        assert np.allclose(a, b, atol=1e-12), f


def test_sampling_convention_pixel_centres_v_up(sets):
    ts = sets[0]
    tiles = np.array([[5]])
    img = render_tiles(ts, tiles, 4, "nearest")
    r, c = ts.lut[5]
    tile = ts.tile(5) / 255.0
    # output pixel (x, y) samples fx = (x + .5)/4, fy = 1 - (y + .5)/4 -> texel col floor(fx*T),
    # texel row from the top T - 1 - floor(fy*T)
    for y in range(4):
        for x in range(4):
            fx, fy = (x + 0.5) / 4, 1 - (y + 0.5) / 4
            want = tile[T - 1 - int(np.floor(fy * T)), int(np.floor(fx * T))]
            assert np.array_equal(img[y, x], want)


def test_periodic_mode_repeats_tile_zero(sets):
    img = render(sets[0], cells=(3, 2), px_per_cell=T, mode="periodic")
    t0 = sets[0].tile(0) / 255.0
    for y in range(2):
        for x in range(3):
            assert np.array_equal(img[y * T : (y + 1) * T, x * T : (x + 1) * T], t0)


def test_bad_arguments(sets):
    with pytest.raises(CornerTilesError, match="mode"):
        render(sets[0], mode="random")
    with pytest.raises(CornerTilesError, match="filter"):
        render_tiles(sets[0], np.zeros((1, 1), int), 4, "cubic")
    with pytest.raises(CornerTilesError, match="channel"):
        render_tiles(sets[0], np.zeros((1, 1), int), 4, channel="normal")


@pytest.mark.parametrize("mode", ["deterministic", "stochastic"])
def test_render_follows_the_lattice(sets, mode):
    from core.tiling.lattice import tile_grid

    ts = sets[0]
    img = render(ts, cells=(4, 3), origin=(-2, 5), px_per_cell=T, mode=mode, seed=3)
    grid = tile_grid(-2, 5, 4, 3, 2, mode, 3)
    assert np.array_equal(img, render_tiles(ts, grid, T))
    # a sub-window of the lattice renders the same pixels as the part of the whole
    part = render(ts, cells=(2, 1), origin=(-1, 6), px_per_cell=T, mode=mode, seed=3)
    assert np.array_equal(part, img[1 * T : 2 * T, 1 * T : 3 * T])


def test_cli_build_and_preview(tmp_path):
    src = tmp_path / "grass.png"
    write_png(src, skimage.data.grass()[:200, :200])
    out = tmp_path / "set"
    assert main(["texture", "build", "--example", str(src), "--colors", "2", "--tile-size", "32",
                 "--gutter", "2", "--seed", "5", "--out", str(out), "--quiet"]) == 0
    ts = read_tileset(out)
    assert ts.meta["atlas_size"] == [4 * 36, 4 * 36]
    png = tmp_path / "p.png"
    assert main(["texture", "preview", str(out), "--cells", "3", "2", "--scale", "16", "--mode",
                 "deterministic", "--seed", "1", "--filter", "bilinear", "--out", str(png)]) == 0
    img = read_image(png)
    assert img.shape == (32, 48, 1)
    want = render(ts, cells=(3, 2), px_per_cell=16, mode="deterministic", seed=1, filter="bilinear")
    assert np.array_equal(img[..., 0], np.round(want[..., 0] * 255).astype(np.uint8))


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "nope.png"
    assert main(["texture", "build", "--example", str(bad), "--colors", "2", "--tile-size", "32",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "nope.png" in err and err.count("\n") == 1
    assert main(["texture", "build", "--channel", "normal=x.png", "--example", str(bad), "--colors", "2",
                 "--tile-size", "32", "--out", str(tmp_path / "o")]) == 2
    assert "give the --example" in capsys.readouterr().err
    assert main(["texture", "preview", str(tmp_path), "--out", str(tmp_path / "p.png")]) == 2
    assert "not a tile set" in capsys.readouterr().err


def test_cli_semi_preview_follows_the_probability_images(tmp_path):
    from core.tiling.lattice import ProbabilityMap, tile_grid
    a = load_example(skimage.data.gravel()[:200, :200], name="gravel")
    b = load_example(skimage.data.grass()[:200, :200], name="grass")
    out = tmp_path / "set"
    ts = build_tileset([a, b], 2, T, seed=1, assign="by-color", out=out)
    ramp = np.tile(np.where(np.arange(8) < 4, 0, 255), (4, 1)).astype(np.uint8)  # color 1 (grass) in the east
    write_png(tmp_path / "p0.png", 255 - ramp)
    write_png(tmp_path / "p1.png", ramp)
    png = tmp_path / "semi.png"
    assert main(["texture", "preview", str(out), "--cells", "8", "4", "--scale", str(T), "--mode", "semi",
                 "--seed", "3", "--probability", str(tmp_path / "p0.png"), str(tmp_path / "p1.png"),
                 "--out", str(png)]) == 0
    prob = ProbabilityMap(np.stack([255.0 - ramp, ramp.astype(float)]), (0, 0, 9, 5))
    grid = tile_grid(0, 0, 8, 4, 2, "semi", 3, probability=prob)
    want = np.round(render_tiles(ts, grid, T) * 255).astype(np.uint8)
    assert np.array_equal(read_image(png), want)
    assert (grid[:, 0] == 0).all() and (grid[:, -1] == 15).all()  # pure gravel west, pure grass east
    assert main(["texture", "preview", str(out), "--mode", "semi", "--out", str(png)]) == 2
