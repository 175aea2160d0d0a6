"""8-bit images: float arrays are rounded as OpenGL does, integer arrays are levels."""

import numpy as np
import pytest

import refshade


def test_uint8_arrays_are_written_as_the_levels_they_hold(tmp_path):
    levels = np.full((2, 3, 3), 200, dtype=np.uint8)
    refshade.save_image(levels, tmp_path / "x.png")
    assert np.array_equal(refshade.load_image(tmp_path / "x.png") * 255, levels)


def test_floats_are_clipped_and_rounded():
    assert refshade.to_8bit(np.array([[[-1.0, 0.5, 2.0]]])).tolist() == [[[0, 128, 255]]]


@pytest.mark.parametrize("dtype", [np.int64, np.uint16, np.int8, bool])
def test_other_integer_arrays_are_refused_with_what_they_are(tmp_path, dtype):
    with pytest.raises(TypeError, match=np.dtype(dtype).name):
        refshade.save_image(np.zeros((2, 2, 3), dtype=dtype), tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
