# SPDX-License-Identifier: GPL-3.0-or-later
"""Quilting primitives and image I/O used by the texture build."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core.errors import FormatError
from core.texture import quilt
from core.texture.imageio import read_image, write_png


def test_min_cut_path_is_the_cheapest_connected_path():
    rng = np.random.default_rng(1)
    for _ in range(60):
        e = rng.random((5, 4))
        p = quilt.min_cut_path(e)
        assert np.all(np.abs(np.diff(p)) <= 1)
        best = min(sum(e[i, q[i]] for i in range(5))
                   for q in itertools.product(range(4), repeat=5)
                   if all(abs(q[i] - q[i - 1]) <= 1 for i in range(1, 5)))
        assert quilt.path_cost(e, p) == pytest.approx(best, abs=1e-12)


def test_min_cut_path_follows_a_zero_valley():
    e = np.ones((20, 9))
    cols = (np.arange(20) // 3) % 9
    e[np.arange(20), cols] = 0.0
    assert np.array_equal(quilt.min_cut_path(e), cols)


def test_masked_ssd_and_correlator_match_brute_force():
    rng = np.random.default_rng(0)
    src = rng.random((60, 70, 3))
    tmpl = rng.random((15, 12, 3))
    mask = rng.random((15, 12)) > 0.4
    a = quilt.masked_ssd(src, tmpl, mask)
    b = quilt.Correlator(src, mask).ssd(tmpl)
    assert a.shape == b.shape == (46, 59)
    for y, x in ((0, 0), (45, 58), (17, 33)):
        brute = (((src[y : y + 15, x : x + 12] - tmpl) ** 2).sum(axis=2) * mask).sum()
        assert a[y, x] == pytest.approx(brute, rel=1e-9)
        assert b[y, x] == pytest.approx(brute, rel=1e-9)


@pytest.mark.parametrize("shape,dtype", [((9, 7), np.uint8), ((9, 7, 3), np.uint16), ((9, 7, 4), np.uint16),
                                         ((9, 7, 4), np.uint8), ((9, 7), np.uint16)])
def test_png_round_trip_keeps_depth_and_components(tmp_path, shape, dtype):
    rng = np.random.default_rng(3)
    img = rng.integers(0, np.iinfo(dtype).max, shape, endpoint=True).astype(dtype)
    p = tmp_path / "x.png"
    write_png(p, img)
    back = read_image(p)
    assert back.dtype == dtype
    assert np.array_equal(back, img.reshape(9, 7, -1))


def test_tiff_16_bit_and_jpeg_are_read(tmp_path):
    import imageio.v3 as iio

    rng = np.random.default_rng(4)
    t16 = rng.integers(0, 65535, (12, 10, 3)).astype(np.uint16)
    iio.imwrite(tmp_path / "a.tif", t16)
    assert np.array_equal(read_image(tmp_path / "a.tif"), t16)
    jpg = np.full((16, 16, 3), 128, np.uint8)
    iio.imwrite(tmp_path / "b.jpg", jpg)
    got = read_image(tmp_path / "b.jpg")
    assert got.shape == (16, 16, 3) and got.dtype == np.uint8 and abs(int(got.mean()) - 128) <= 2


def test_gray_alpha_becomes_rgba(tmp_path):
    import imageio.v3 as iio

    la = np.stack([np.full((5, 5), 10, np.uint8), np.full((5, 5), 200, np.uint8)], axis=-1)
    iio.imwrite(tmp_path / "la.png", la)
    got = read_image(tmp_path / "la.png")
    assert got.shape == (5, 5, 4) and got[0, 0].tolist() == [10, 10, 10, 200]


def test_unsupported_and_missing_files(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        read_image(tmp_path / "none.png")
    (tmp_path / "a.bmp").write_bytes(b"BM")
    with pytest.raises(FormatError, match="unsupported image type"):
        read_image(tmp_path / "a.bmp")


def test_reader_rejects_broken_tile_sets(tmp_path):
    import json

    import skimage.data

    from core.texture import build_tileset, load_example, read_tileset

    out = tmp_path / "set"
    build_tileset([load_example(skimage.data.gravel()[:100, :100])], 2, 16, gutter=1, seed=1, out=out)
    meta = json.loads((out / "tileset.json").read_text())

    def broken(change, match):
        doc = json.loads(json.dumps(meta))
        change(doc)
        (out / "tileset.json").write_text(json.dumps(doc))
        with pytest.raises(FormatError, match=match):
            read_tileset(out)

    broken(lambda d: d.update(format="something-else"), "not a corner-tiles texture set")
    broken(lambda d: d.update(version=2), "unsupported version 2")
    broken(lambda d: d.pop("tile_size"), "missing field 'tile_size'")
    broken(lambda d: d.update(cell_size=99), "inconsistent sizes")
    broken(lambda d: d["packing"][0].reverse(), "invalid packing")
    broken(lambda d: d.update(atlas_size=[10, 10]), "atlas_size")
    broken(lambda d: d["channels"].reverse() if len(d["channels"]) > 1 else d["channels"][0].update(name="x"),
           'first channel must be "color"')
    broken(lambda d: d["channels"][0].update(components=4), "components")
    (out / "tileset.json").write_text(json.dumps(meta))
    write_png(out / "color.png", np.zeros((5, 5), np.uint8))
    with pytest.raises(FormatError, match="color.png.*expected"):
        read_tileset(out)
    (out / "tileset.json").write_text("{not json")
    with pytest.raises(FormatError, match="tileset.json"):
        read_tileset(out)


def test_batched_min_cut_paths_equal_single_paths():
    rng = np.random.default_rng(5)
    err = rng.random((7, 40, 9))
    err[3] = 1.0                                   # all ties: the left-most rule must agree too
    err[4, :, 2] = 0.0                             # one obvious channel
    paths = quilt.min_cut_paths(err)
    for k in range(len(err)):
        assert np.array_equal(paths[k], quilt.min_cut_path(err[k]))
    assert (paths[4] == 2).all()


def test_relative_ssd_is_the_brute_force_variance_normalised_ssd():
    rng = np.random.default_rng(2)
    src = rng.random((40, 50, 2))
    src[:, :25] *= 0.1                              # a flat, dark half
    tmpl = rng.random((9, 11, 2))
    mask = np.zeros((9, 11), bool)
    mask[:2] = True
    mask[:, -3:] = True
    got = quilt.Correlator(src, mask).relative_ssd(tmpl)
    n = mask.sum()
    tvar = ((tmpl[mask] - tmpl[mask].mean(axis=0)) ** 2).sum() / n
    for y, x in ((0, 0), (5, 30), (31, 39), (17, 3)):
        win = src[y : y + 9, x : x + 11][mask]
        wvar = ((win - win.mean(axis=0)) ** 2).sum() / n
        want = ((win - tmpl[mask]) ** 2).sum() / n / (wvar + tvar)
        assert got[y, x] == pytest.approx(want, rel=1e-6)


def test_seam_cost_counts_the_pair_the_cut_shows():
    """Cutting after column p shows (a[p], b[p+1]); the cost is both pixels' errors plus that pair's
    squared difference, so a cut lands where the shown pair matches, not just where a == b."""
    rng = np.random.default_rng(4)
    a = rng.random((6, 5, 1))
    b = rng.random((6, 5, 1))
    cost = quilt.seam_cost(a, b)
    e = ((a - b) ** 2)[..., 0]
    for p in range(4):
        want = e[:, p] + e[:, p + 1] + ((a[:, p] - b[:, p + 1]) ** 2)[:, 0]
        assert np.allclose(cost[:, p], want)
    assert np.allclose(cost[:, 4], 3 * e[:, 4])
    # a column where the shown pair matches exactly but a != b: the seam cost prefers it
    a2 = rng.random((8, 4, 1))
    b2 = rng.random((8, 4, 1)) + 1.0
    b2[:, 2] = a2[:, 1]
    b2[:, 1] = a2[:, 1] + 0.01
    a2[:, 2] = b2[:, 2] + 0.01
    assert (quilt.min_cut_path(quilt.seam_cost(a2, b2)) == 1).all()


def _staircase_cost(b, side, top, out_side, out_top, out_in_side, out_in_top):
    """Total squared difference of every pixel pair a staircase shows (brute-force reference)."""
    n = len(b)
    img = np.where((np.arange(n)[None, :] < np.asarray(b)[:, None])[..., None], side, top)
    big = np.zeros((n + 2, n + 2, side.shape[2]))
    kind = np.zeros((n + 2, n + 2), int)                # 1 side strip, 2 top strip, 0 unused
    big[1:-1, 1:-1] = img
    kind[1:-1, 1:-1] = np.where(np.arange(n)[None, :] < np.asarray(b)[:, None], 1, 2)
    big[1:-1, 0], kind[1:-1, 0] = out_side, 1
    big[0, 1:-1], kind[0, 1:-1] = out_top, 2
    big[-1, 1:-1], kind[-1, 1:-1] = out_in_side, 1
    big[1:-1, -1], kind[1:-1, -1] = out_in_top, 2
    total = 0.0
    for (y0, x0), (y1, x1) in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                               ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        ka, kb = kind[y0, x0], kind[y1, x1]
        shown = (ka > 0) & (kb > 0) & (ka != kb)
        total += (((big[y0, x0] - big[y1, x1]) ** 2).sum(axis=-1) * shown).sum()
    return total


def test_staircase_cut_is_the_cheapest_monotone_staircase():
    rng = np.random.default_rng(11)
    n = 4
    for _ in range(6):
        args = [rng.random((n, n, 2)), rng.random((n, n, 2))] + [rng.random((n, 2)) for _ in range(4)]
        b = quilt.staircase_cut(*args)
        assert all(0 <= b[i] <= n for i in range(n)) and all(b[i] <= b[i + 1] for i in range(n - 1))
        best = min(_staircase_cost(bb, *args) for bb in itertools.combinations_with_replacement(range(n + 1), n))
        assert _staircase_cost(b, *args) == pytest.approx(best)
