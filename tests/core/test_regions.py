"""The verdict's regions without SciPy: 3 x 3 erosion and dilation, 8-connected regions."""

import numpy as np
import pytest

from refshade.image import connected_regions, dilate_square, erode_square


def test_a_ring_a_line_and_a_dot_are_three_regions_in_raster_order():
    mask = np.zeros((9, 12), dtype=bool)
    mask[1:6, 1:6] = True
    mask[2:5, 2:5] = False               # a ring: one region with a hole
    mask[7, 2:11] = True                 # a line one pixel high
    mask[2, 9] = True                    # a dot
    mask[3, 10] = True                   # touching the dot diagonally: the same region
    regions = connected_regions(mask, erode_square(mask))
    assert regions == [(1, 1, 5, 5, 16, 0), (9, 2, 10, 3, 2, 0), (2, 7, 10, 7, 9, 0)]


def test_a_winding_region_is_one_region():
    """A spiral: its runs join only through a long chain of rows (the union-find's rounds)."""
    mask = np.zeros((41, 41), dtype=bool)
    top, bottom, left, right = 0, 40, 0, 40
    while top <= bottom and left <= right:
        mask[top, left:right + 1] = True
        mask[top:bottom + 1, right] = True
        mask[bottom, left:right + 1] = True
        mask[top + 2:bottom + 1, left] = True
        top, bottom, left, right = top + 2, bottom - 2, left + 2, right - 2
        if top <= bottom:
            mask[top, left - 2:left + 1] = True
    regions = connected_regions(mask)
    assert len(regions) == 1 and regions[0][4] == int(mask.sum())


@pytest.mark.parametrize("seed", range(4))
def test_the_regions_erosion_and_dilation_are_scipys(seed):
    ndimage = pytest.importorskip("scipy.ndimage")
    g = np.random.default_rng(seed)
    for _ in range(60):
        h, w = (int(v) for v in g.integers(1, 50, 2))
        mask = g.uniform(size=(h, w)) < g.uniform(0.05, 0.7)
        square = np.ones((3, 3))
        eroded = erode_square(mask)
        np.testing.assert_array_equal(eroded, ndimage.binary_erosion(mask, square))
        np.testing.assert_array_equal(dilate_square(mask), ndimage.binary_dilation(mask, square))
        labels, _ = ndimage.label(mask, square)
        expected = []
        for index, box in enumerate(ndimage.find_objects(labels), start=1):
            inside = labels[box] == index
            expected.append((box[1].start, box[0].start, box[1].stop - 1, box[0].stop - 1,
                             int(inside.sum()), int((eroded[box] & inside).sum())))
        assert connected_regions(mask, eroded) == expected
