"""The comparison metrics themselves."""

import numpy as np
import pytest

pytestmark = pytest.mark.peers
pytest.importorskip("skimage")
pytest.importorskip("colour")

from refshade.peers.metrics import compare_images, interior_mask, linear_to_lab  # noqa: E402


def image(seed=0, shape=(32, 40)):
    return np.random.default_rng(seed).uniform(0.1, 0.9, shape + (3,))


def test_identical_images():
    a = image()
    m = compare_images(a, a)
    assert m.ssim == pytest.approx(1.0) and m.ciede2000_mean == 0.0 and m.ciede2000_max == 0.0
    assert m.rmse == 0.0 and m.max_abs == 0.0 and m.psnr == float("inf") and m.share_over_1_255 == 0


def test_known_shift_gives_known_rmse_and_psnr():
    a = image()
    m = compare_images(a, a + 0.01)
    assert m.rmse == pytest.approx(0.01) and m.mean_abs == pytest.approx(0.01)
    assert m.psnr == pytest.approx(40.0)
    assert m.share_over_1_255 == 1.0 and m.ciede2000_mean > 0


def test_half_level_shift_is_within_one_level():
    a = image()
    assert compare_images(a, a + 0.5 / 255).share_over_1_255 == 0.0


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_inf_is_an_error(bad):
    a = image()
    b = a.copy()
    b[3, 4, 1] = bad
    with pytest.raises(ValueError, match="NaN"):
        compare_images(a, b)


def test_shapes_must_match():
    with pytest.raises(ValueError, match="shapes"):
        compare_images(image(), image(shape=(32, 41)))


def test_lab_of_white_and_grey():
    # the sRGB matrix and D65's chromaticity are given to 4 digits: a*, b* of white ~ 0.008
    np.testing.assert_allclose(linear_to_lab(np.array([1.0, 1.0, 1.0])), [100, 0, 0], atol=0.02)
    assert linear_to_lab(np.array([0.18, 0.18, 0.18]))[0] == pytest.approx(49.5, abs=0.2)


def test_interior_mask_drops_the_border():
    cover = np.zeros((10, 10))
    cover[2:8, 2:8] = 1
    inside = interior_mask(cover, border=1)
    assert inside.sum() == 16 and inside[3:7, 3:7].all()
    assert interior_mask(cover, np.ones((10, 10)), border=0).sum() == 36


def test_mask_restricts_the_comparison():
    a = image()
    b = a.copy()
    b[0, 0] = 0.0
    mask = np.ones(a.shape[:2], bool)
    mask[0, 0] = False
    assert compare_images(a, b, mask).max_abs == 0.0 and compare_images(a, b).max_abs > 0
