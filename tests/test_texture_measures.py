# SPDX-License-Identifier: GPL-3.0-or-later
"""core.texture.measures on controlled inputs (issue 12: "measures checked on controlled inputs first":
a periodic texture must score as periodic, noise as free of lattice, seams as seams)."""

import numpy as np
import pytest
from scipy import ndimage

from core.texture import measures as M


def _norm(a):
    return (a - a.min()) / (a.max() - a.min())


def smooth_noise(rng, n, sigma, wrap=False):
    return _norm(ndimage.gaussian_filter(rng.standard_normal((n, n)), sigma, mode="wrap" if wrap else "reflect"))


@pytest.fixture(scope="module")
def big():
    rng = np.random.default_rng(12)
    white = rng.random((2048, 2048))
    smooth = smooth_noise(rng, 2048, 4.0)
    tile = rng.random((64, 64))
    return {"white": white, "smooth": smooth, "periodic": np.tile(tile, (32, 32))}


def test_luminance_rec709_and_gray():
    img = np.zeros((2, 2, 3))
    img[..., 1] = 1.0
    assert np.allclose(M.luminance(img), 0.7152)
    g = np.random.default_rng(0).random((3, 4))
    assert np.array_equal(M.luminance(g), g)
    assert np.array_equal(M.luminance(g[..., None]), g)
    assert np.array_equal(M.luminance(np.stack([g, np.ones_like(g)], -1)), g)    # gray + alpha


def test_lattice_share_periodic_is_one_and_noise_zero(big):
    assert M.lattice_share(big["periodic"], 64) == pytest.approx(1.0, abs=1e-9)
    for name in ("white", "smooth"):
        for t in (64, 128):
            assert abs(M.lattice_share(big[name], t)) < 0.01, (name, t)
    # a periodic texture measured with a lattice it does not have is not periodic
    assert abs(M.lattice_share(big["periodic"], 67)) < 0.01


@pytest.mark.parametrize("share", [0.03, 0.1, 0.3])
def test_lattice_share_of_weak_periodic_component(share):
    rng = np.random.default_rng(int(share * 100))
    per = np.tile(rng.standard_normal((64, 64)), (32, 32))
    per = (per - per.mean()) / per.std()
    noise = rng.standard_normal((2048, 2048))
    img = np.sqrt(share) * per + np.sqrt(1 - share) * noise
    img = 0.5 + 0.1 * img
    assert M.lattice_share(img, 64) == pytest.approx(share, abs=0.01)


def test_lattice_share_crops_to_whole_cells_and_halves():
    rng = np.random.default_rng(3)
    per = np.tile(rng.random((50, 50)), (21, 21))[:1040, :1037]    # partial cells at the edges
    assert M.lattice_share(per, 50) == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(ValueError):
        M.lattice_share(per[:, :60], 50)                          # one cell: no two halves


def test_lattice_peak_periodic_is_huge_noise_is_one(big):
    assert M.lattice_peak(big["periodic"], 64) > 1e3
    for name in ("white", "smooth"):
        # one image has 4 independent Exp(1) values per tile size; average over four tile sizes
        m = np.mean([M.lattice_peak(big[name], t) for t in (32, 64, 128, 256)])
        assert 0.6 < m < 1.6, (name, m)


def test_lattice_peak_is_unbiased_for_noise():
    """Over many noise images each harmonic's ratio is Exp(1): mean 1, median ln 2."""
    rng = np.random.default_rng(5)
    vals = {"white": [], "smooth": []}
    for _ in range(15):
        imgs = {"white": rng.random((512, 512)), "smooth": smooth_noise(rng, 512, 3.0)}
        for name, img in imgs.items():
            for t in (16, 32, 64):
                vals[name].extend(M.lattice_peaks(img, t)[[0, 2, 4, 5]])     # the independent half
    for name, v in vals.items():
        v = np.array(v)                                                     # 180 values, sd of mean 0.075
        assert 0.8 < v.mean() < 1.25, (name, v.mean())
        assert 0.5 < np.median(v) < 0.9, (name, np.median(v))


def test_lattice_peak_sees_a_weak_lattice():
    rng = np.random.default_rng(8)
    per = np.tile(rng.standard_normal((64, 64)), (32, 32))
    noise = rng.standard_normal((2048, 2048))
    weak = 0.5 + 0.05 * (0.1 * per + noise)          # 1 % of the variance periodic
    assert M.lattice_peak(weak, 64) > 5
    assert M.lattice_share(weak, 64) == pytest.approx(0.01, abs=0.005)


def _random_crops(ex, cells, t, rng):
    out = np.zeros((cells * t, cells * t))
    sm = np.zeros((cells * t, cells * t, 3), np.int64)
    yy, xx = np.mgrid[0:t, 0:t]
    for cy in range(cells):
        for cx in range(cells):
            oy, ox = rng.integers(0, ex.shape[0] - t, 2)
            out[cy * t : (cy + 1) * t, cx * t : (cx + 1) * t] = ex[oy : oy + t, ox : ox + t]
            sm[cy * t : (cy + 1) * t, cx * t : (cx + 1) * t] = np.stack([0 * yy, oy + yy, ox + xx], -1)
    return out, sm


def test_cut_ratio_real_seams_and_pure_crop():
    rng = np.random.default_rng(4)
    ex = smooth_noise(rng, 512, 2.0)
    img, sm = _random_crops(ex, 12, 32, rng)
    assert M.cut_ratio(img, sm) > 2
    assert M.border_ratio(img, 32) > 2
    # a pure crop: no pair is a cut ...
    yy, xx = np.mgrid[0:384, 0:384]
    crop_sm = np.stack([0 * yy, yy + 10, xx + 20], -1)
    crop = ex[10:394, 20:404]
    assert np.isnan(M.cut_ratio(crop, crop_sm))
    assert M.border_ratio(crop, 32) == pytest.approx(1.0, abs=0.15)
    # ... and lines merely labelled as cuts (other example index, same pixels) are invisible
    fake = crop_sm.copy()
    fake[:, 100:, 0] = 1
    fake[200:, :, 0] += 2
    cx, cy = M.cut_pairs(fake)
    assert cx.sum() == 384 and cy.sum() == 384
    assert M.cut_ratio(crop, fake) == pytest.approx(1.0, abs=0.25)


def test_cut_pairs_rotated_copy_is_not_a_cut():
    yy, xx = np.mgrid[0:40, 0:40]
    sm = np.stack([0 * yy, yy, xx], -1)
    rot = np.rot90(sm, 1)                         # a 90-degree rotated copy: still example neighbours
    cx, cy = M.cut_pairs(rot)
    assert not cx.any() and not cy.any()
    both = np.concatenate([sm, rot], axis=1)      # where the two meet: cuts (except coincidences)
    cx, cy = M.cut_pairs(both)
    assert cx[:, 39].sum() >= 38 and not cy.any() and cx.sum() == cx[:, 39].sum()


def test_near_duplicates_periodic_noise_and_copied_patch():
    rng = np.random.default_rng(9)
    white = rng.random((1024, 1024))
    assert M.near_duplicate_share(white) == 0.0
    assert M.near_duplicate_share(smooth_noise(rng, 1024, 2.0)) < 0.02
    per = np.tile(rng.random((96, 96)), (11, 11))[:1024, :1024]
    assert M.near_duplicate_share(per) > 0.97
    white = white[:640, :896]
    # copy one block to an arbitrary (not step-aligned) place: the queries inside both copies match
    img = white.copy()
    img[401:401 + 160, 301:301 + 160] = white[64:224, 640:800] + 0.01 * rng.standard_normal((160, 160))
    dup, d, pos = M.near_duplicates(img, stride=48)
    inside = ((pos[:, 0] >= 401) & (pos[:, 0] + 32 <= 561) & (pos[:, 1] >= 301) & (pos[:, 1] + 32 <= 461)) | \
             ((pos[:, 0] >= 64) & (pos[:, 0] + 32 <= 224) & (pos[:, 1] >= 640) & (pos[:, 1] + 32 <= 800))
    assert inside.sum() >= 8
    assert dup[inside].all()
    assert d[inside].max() < 0.01
    apart = ((pos[:, 0] + 32 <= 401) | (pos[:, 0] >= 561) | (pos[:, 1] + 32 <= 301) | (pos[:, 1] >= 461)) & \
            ((pos[:, 0] + 32 <= 64) | (pos[:, 0] >= 224) | (pos[:, 1] + 32 <= 640) | (pos[:, 1] >= 800))
    assert apart.sum() > 150 and not dup[apart].any()


def test_autocorr_peaks():
    rng = np.random.default_rng(2)
    per = np.tile(rng.random((64, 64)), (16, 16))
    p, shift = M.autocorr_peak(per, 32)
    assert p == pytest.approx(1.0, abs=1e-9) and max(abs(shift[0]), abs(shift[1])) == 64
    assert M.autocorr_peak(rng.random((1024, 1024)), 32)[0] < 0.02
    assert M.local_autocorr_peak(per, 512, 32) == pytest.approx(1.0, abs=1e-9)


def test_far_view_and_lowpass_variance_ratio():
    rng = np.random.default_rng(6)
    a = rng.random((8, 12, 3))
    f = M.far_view(a, 4)
    assert f.shape == (2, 3, 3) and np.allclose(f[1, 2], a[4:8, 8:12].mean(axis=(0, 1)))
    ex = smooth_noise(rng, 512, 3.0)
    other = smooth_noise(rng, 1024, 3.0)                 # same statistics, larger
    other = (other - other.mean()) / other.std() * ex.std() + ex.mean()
    assert M.lowpass_variance_ratio(other, ex, 8) == pytest.approx(1.0, abs=0.3)
    blobs = other + 0.3 * np.tile(np.outer(np.hanning(64), np.hanning(64)), (16, 16))
    assert M.lowpass_variance_ratio(blobs, ex, 8) > 2


def test_histogram_and_spectrum_distance():
    rng = np.random.default_rng(7)
    ex = smooth_noise(rng, 512, 2.0)
    assert M.histogram_distance(ex, ex) == pytest.approx(0.0, abs=1e-12)
    assert M.histogram_distance(ex + 0.1 * ex.std(), ex) == pytest.approx(0.1, abs=1e-6)
    assert M.spectrum_distance(ex, ex) == pytest.approx(0.0, abs=1e-9)
    same = smooth_noise(rng, 1024, 2.0)
    same = (same - same.mean()) / same.std() * ex.std() + ex.mean()
    assert M.spectrum_distance(same, ex) < 1.5                          # dB, other size, same process
    white = rng.random((1024, 1024))
    white = (white - white.mean()) / white.std() * ex.std() + ex.mean()
    assert M.spectrum_distance(white, ex) > 10


def test_render_source_map_names_the_rendered_texels():
    from core.texture import build_tileset, load_example, render

    rng = np.random.default_rng(11)
    ex = (smooth_noise(rng, 160, 1.5) * 255).astype(np.uint8)
    ts = build_tileset([load_example(ex, name="noise")], 2, 32, gutter=2, seed=3, heal=0)  # pure copies
    for mode in ("stochastic", "periodic"):
        img = render(ts, cells=(6, 5), origin=(-2, 3), px_per_cell=32, mode=mode, seed=4)
        sm = M.render_source_map(ts, (6, 5), (-2, 3), mode, 4)
        assert sm.shape == (160, 192, 3)
        assert (sm[..., 0] == 0).all()
        assert np.array_equal(ex[sm[..., 1], sm[..., 2]] / 255.0, img[..., 0])
    cx, cy = M.cut_pairs(sm)
    assert 0 < cx.mean() < 0.5                           # some cuts, most pairs neighbours


def test_lattice_peak_orders_sees_a_lattice_without_first_harmonics():
    rng = np.random.default_rng(13)
    tile = rng.standard_normal((64, 64))
    f = np.fft.fft2(tile)
    for a, b in M.HARMONICS:                      # no first-order harmonic at all
        f[b % 64, a % 64] = 0
    tile = np.fft.ifft2(f).real
    per = np.tile(tile / tile.std(), (16, 16))
    noise = rng.standard_normal((1024, 1024))
    img = 0.5 + 0.05 * (0.3 * per + noise)        # 8 % of the variance periodic
    assert M.lattice_share(img, 64) == pytest.approx(0.083, abs=0.01)
    assert M.lattice_peak(img, 64) < 3            # the first-order peak does not see it
    assert M.lattice_peak_orders(img, 64, 4) > 5
    assert 0.6 < M.lattice_peak_orders(noise, 64, 4) < 1.4
    assert len(M.harmonics(4)) == 80 and M.harmonics(1) == list(M.HARMONICS)
    with pytest.raises(ValueError):
        M.lattice_peak_orders(noise, 6, 4)         # 4 cycles per 6 px is beyond the Nyquist frequency
