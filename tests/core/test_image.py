"""Image files: floats rounded as OpenGL rounds, uint8 as levels; 16-bit PNG, EXR, .npy, sRGB."""

import numpy as np
import pytest

import refshade
from refshade.encoding import srgb_decode, srgb_encode
from refshade.image import quantise, read_image, save_image, written_by_refshade

from helpers import needs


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


# -- image files: 16-bit PNG, EXR, .npy, encodings -------------------------------------


RAMP = np.linspace(0.0, 1.0, 5 * 7 * 3).reshape(5, 7, 3)


@needs("png")
def test_a_16_bit_png_keeps_16_bits(tmp_path):
    path = save_image(RAMP, tmp_path / "x.png", bits=16)
    values, bits = read_image(path)
    assert bits == 16
    # exactly the 16-bit levels written: an 8-bit reading would be up to 1/510 off
    assert np.array_equal(values, quantise(RAMP, 16))
    assert written_by_refshade(path)


@needs("png")
def test_a_16_bit_grey_png_reads_as_three_equal_channels(tmp_path):
    values, bits = read_image(save_image(RAMP[..., 0], tmp_path / "g.png", bits=16))
    assert values.shape == (5, 7, 3) and np.array_equal(values[..., 0], values[..., 2])


@needs("OpenEXR")
def test_an_exr_keeps_float32_values(tmp_path):
    path = save_image(RAMP, tmp_path / "x.exr")
    values, bits = read_image(path)
    assert bits is None
    assert np.array_equal(values, RAMP.astype(np.float32))    # float32 is EXR's FLOAT channel
    assert written_by_refshade(path)


def test_a_npy_round_trip_is_exact(tmp_path):
    values, bits = read_image(save_image(RAMP, tmp_path / "x.npy"))
    assert bits is None and np.array_equal(values, RAMP)
    assert not written_by_refshade(tmp_path / "x.npy")        # a .npy cannot say who wrote it


def test_a_npy_of_integers_is_refused_with_its_dtype(tmp_path):
    np.save(tmp_path / "x.npy", np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        read_image(tmp_path / "x.npy")


def test_srgb_encoded_png_stores_the_encoded_values(tmp_path):
    values, _ = read_image(save_image(RAMP, tmp_path / "s.png", encoding="srgb"))
    assert np.array_equal(values, quantise(srgb_encode(RAMP), 8))


def test_srgb_decode_inverts_encode():
    assert np.allclose(srgb_decode(srgb_encode(RAMP)), RAMP, atol=1e-12)


def test_srgb_is_continuous_at_the_segment_joins():
    # IEC 61966-2-1's constants make the two pieces meet (to 1e-7, the rounding of 0.0031308)
    assert abs(12.92 * 0.0031308 - (1.055 * 0.0031308 ** (1 / 2.4) - 0.055)) < 1e-7
    assert abs(srgb_decode(0.04045) - 0.04045 / 12.92) < 1e-12


@needs("colour")
def test_srgb_agrees_with_colour_science():
    import colour

    x = np.linspace(0.0, 1.0, 1001)
    assert np.allclose(srgb_encode(x), colour.models.eotf_inverse_sRGB(x), atol=1e-12)
    assert np.allclose(srgb_decode(x), colour.models.eotf_sRGB(x), atol=1e-12)


def test_a_16_bit_tiff_is_refused_rather_than_clipped(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((4, 5), 40000, np.uint16)).save(tmp_path / "x.tif")
    with pytest.raises(ValueError, match="16-bit PNG"):
        read_image(tmp_path / "x.tif")


@needs("OpenEXR")
def test_an_exr_with_separate_half_channels_reads_as_rgb(tmp_path):
    import OpenEXR

    half = RAMP.astype(np.float16)
    channels = {name: OpenEXR.Channel(np.ascontiguousarray(half[..., i])) for i, name in enumerate("RGB")}
    with OpenEXR.File({"compression": OpenEXR.PIZ_COMPRESSION, "type": OpenEXR.scanlineimage},
                      channels) as exr:
        exr.write(str(tmp_path / "h.exr"))
    values, bits = read_image(tmp_path / "h.exr")
    assert bits is None and np.array_equal(values, half.astype(np.float64))


@needs("png")
def test_a_16_bit_png_with_alpha_drops_the_alpha(tmp_path):
    import png

    rgba = np.zeros((3, 4, 4), np.uint16)
    rgba[..., 0], rgba[..., 3] = 65535, 1234
    png.from_array(rgba.reshape(3, -1), "RGBA;16").save(str(tmp_path / "a.png"))
    values, bits = read_image(tmp_path / "a.png")
    assert bits == 16 and values.shape == (3, 4, 3) and np.all(values[..., 0] == 1.0)


@needs("OpenEXR")
def test_a_strided_float32_view_is_written_as_its_values(tmp_path):
    # OpenEXR's bindings read the array's raw buffer: a view with strides must be copied first
    view = RAMP.astype(np.float32)[:, ::2]
    values, _ = read_image(save_image(view, tmp_path / "v.exr"))
    assert np.array_equal(values, view)
