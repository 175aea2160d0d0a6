"""Colour-index lighting (OpenGL 2.1, section 2.14.5) against values worked by hand."""

import numpy as np
import pytest

import refshade
from refshade.colorindex import color_index, luminance, palette_colors
from refshade.lighting import EyeLight

from helpers import run


def light(position, diffuse=(1.0, 1.0, 1.0), specular=(1.0, 1.0, 1.0), cutoff=180.0,
          direction=(0.0, 0.0, -1.0), attenuation=(1.0, 0.0, 0.0)):
    def vector(v):
        return np.asarray(v, dtype=float)

    return EyeLight(position=vector(position), ambient=np.zeros(3), diffuse=vector(diffuse),
                    specular=vector(specular), spot_direction=vector(direction), spot_exponent=0.0,
                    spot_cutoff=cutoff, attenuation=attenuation)


P = np.array([[0.0, 0.0, -5.0]])
N = np.array([[0.0, 0.0, 1.0]])


def at(lights, indexes=(0.0, 1.0, 1.0), shininess=0.0, n=N, **kw):
    return float(color_index(P, n, np.array([indexes]), np.array([shininess]), lights, **kw)[0])


def test_luminance_uses_the_030_059_011_weights():
    assert luminance([1.0, 0.0, 0.0]) == pytest.approx(0.30)
    assert luminance([0.0, 1.0, 0.0, 0.5]) == pytest.approx(0.59)
    assert luminance([0.2, 0.4, 1.0]) == pytest.approx(0.06 + 0.236 + 0.11)


def test_diffuse_only_worked_by_hand():
    # light at 60 degrees from the normal, no specular: d = lum(0.5, 0.5, 0.5) cos 60 = 0.25
    # c = a_m + d (1 - 0) (d_m - a_m) = 10 + 0.25 * (30 - 10) = 15
    tilted = light([np.sin(np.pi / 3), 0.0, np.cos(np.pi / 3), 0.0], diffuse=(0.5, 0.5, 0.5),
                   specular=(0.0, 0.0, 0.0))
    assert at([tilted], (10.0, 30.0, 40.0)) == pytest.approx(15.0, abs=1e-12)


def test_specular_blends_towards_s_m_and_takes_diffuse_away():
    # light and infinite viewer both along the normal: n.l = n.h = 1
    # d = lum(0.4, 0.4, 0.4) = 0.4; s = lum(0.5, 0.5, 0.5) * 1^8 = 0.5
    # c = 10 + 0.4 * (1 - 0.5) * (30 - 10) + 0.5 * (40 - 10) = 10 + 4 + 15 = 29
    head_on = light([0.0, 0.0, 1.0, 0.0], diffuse=(0.4, 0.4, 0.4), specular=(0.5, 0.5, 0.5))
    assert at([head_on], (10.0, 30.0, 40.0), shininess=8.0) == pytest.approx(29.0, abs=1e-12)


def test_s_prime_is_clamped_to_one_and_the_index_to_s_m():
    # two head-on lights: s = 0.8 + 0.8 = 1.6 -> s' = 1: c = a_m + (s_m - a_m) = s_m
    lights = [light([0.0, 0.0, 1.0, 0.0], specular=(0.8, 0.8, 0.8))] * 2
    assert at(lights, (10.0, 30.0, 40.0), shininess=1.0) == pytest.approx(40.0)
    # d_m above s_m: d = 1.5, s = 0: c = 0 + 1.5 * 50 = 75, clamped to s_m = 20
    strong = light([0.0, 0.0, 1.0, 0.0], diffuse=(1.5, 1.5, 1.5), specular=(0.0, 0.0, 0.0))
    assert at([strong], (0.0, 50.0, 20.0)) == pytest.approx(20.0)


def test_the_default_indexes_0_1_1_give_the_diffuse_share():
    # d = lum(0.3, 0.6, 0.9) * 1 = 0.09 + 0.354 + 0.099 = 0.543; no specular
    plain = light([0.0, 0.0, 1.0, 0.0], diffuse=(0.3, 0.6, 0.9), specular=(0.0, 0.0, 0.0))
    assert at([plain]) == pytest.approx(0.543, abs=1e-12)
    assert refshade.Material().color_indexes == (0.0, 1.0, 1.0)


def test_a_light_behind_the_surface_adds_nothing_and_attenuation_and_spot_apply():
    behind = light([0.0, 0.0, -1.0, 0.0])
    assert at([behind], (5.0, 9.0, 12.0), shininess=1.0) == 5.0            # a_m alone
    # positional light 2 units in front: att = 1 / (0 + 0 + 1 * 2^2) = 0.25; d = 0.25
    near = light([0.0, 0.0, -3.0, 1.0], specular=(0.0, 0.0, 0.0), attenuation=(0.0, 0.0, 1.0))
    assert at([near], (0.0, 8.0, 8.0)) == pytest.approx(2.0)
    # a spot of 10 degrees: towards the point, d = 1 and s = 1 (n.h = 1): the index is s_m;
    # pointing away, the point is outside the cone: a_m alone
    towards = light([0.0, 0.0, -3.0, 1.0], cutoff=10.0)
    assert at([towards], (3.0, 8.0, 9.0)) == pytest.approx(9.0)
    away = light([0.0, 0.0, -3.0, 1.0], cutoff=10.0, direction=(0.0, 0.0, 1.0))
    assert at([away], (3.0, 8.0, 9.0)) == 3.0


def scene(**shading):
    return refshade.scene_from_dict({
        "image": {"width": 40, "height": 30, "background_index": 7.0},
        "camera": {"eye": [0.0, 0.0, 4.0], "fovy": 30.0},
        "shading": {"color_mode": "index", **shading},
        "lights": [{"position": [0.0, 0.0, 1.0, 0.0], "specular": [0.0, 0.0, 0.0, 1.0]}],
        "objects": [{"shape": "sphere", "material": {"color_indexes": [16.0, 48.0, 63.0]}}]})


@pytest.mark.parametrize("method", ["exact", "flat", "gouraud", "phong"])
def test_an_index_image_is_the_formula_at_each_pixel_and_the_clear_index_elsewhere(method):
    indices = refshade.render_color_index(scene(method=method))
    assert indices.shape == (30, 40) and indices[0, 0] == 7.0
    # the sphere's centre faces the head-on light: d = 1, c = 16 + 32 = 48; flat and Gouraud
    # light the tessellation's facets and vertices, whose normals there are a few degrees
    # off the view axis (cos 5 degrees = 0.996: 0.12 of 32 index steps)
    tolerance = 0.05 if method in ("exact", "phong") else 0.5
    assert indices[15, 20] == pytest.approx(48.0, abs=tolerance)
    covered = indices != 7.0
    assert indices[covered].min() >= 16.0 - 1e-9 and indices[covered].max() <= 48.0 + 1e-9


def test_render_shows_the_indices_through_the_palette():
    s = scene(method="phong")
    indices = refshade.render_color_index(s)
    grey = refshade.render(s)
    np.testing.assert_allclose(grey[..., 0], np.clip(indices / 63.0, 0, 1))
    ramp = [[k / 63.0, 0.0, 1.0 - k / 63.0] for k in range(64)]
    mapped = refshade.render(refshade.scene_from_dict({
        "image": {"width": 40, "height": 30, "background_index": 7.0, "palette": ramp},
        "camera": {"eye": [0.0, 0.0, 4.0], "fovy": 30.0}, "shading": {"color_mode": "index"},
        "lights": [{"position": [0.0, 0.0, 1.0, 0.0], "specular": [0.0, 0.0, 0.0, 1.0]}],
        "objects": [{"shape": "sphere", "material": {"color_indexes": [16.0, 48.0, 63.0]}}]}))
    np.testing.assert_allclose(mapped, np.asarray(ramp)[np.floor(indices).astype(int)])


def test_palette_entries_are_the_integer_part_clamped_to_the_table():
    table = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]])
    np.testing.assert_array_equal(palette_colors(np.array([0.99, 1.0, 1.7, 9.0, -2.0]), table, 1.0),
                                  table[[0, 1, 1, 2, 0]])


def test_rgba_rendering_ignores_the_colour_indexes():
    rgba = refshade.scene_from_dict({"lights": [{}], "image": {"width": 20, "height": 15},
                                     "objects": [{"shape": "sphere",
                                                  "material": {"color_indexes": [5, 6, 7]}}]})
    plain = refshade.scene_from_dict({"lights": [{}], "image": {"width": 20, "height": 15},
                                      "objects": [{"shape": "sphere"}]})
    np.testing.assert_array_equal(refshade.render(rgba), refshade.render(plain))


def test_bad_colour_index_keys_name_the_key():
    with pytest.raises(refshade.SceneError, match=r"shading\.color_mode"):
        refshade.scene_from_dict({"shading": {"color_mode": "indexed"}})
    with pytest.raises(refshade.SceneError, match=r"objects\[0\]\.material\.color_indexes"):
        refshade.scene_from_dict({"objects": [{"shape": "sphere", "material": {"color_indexes": [1, 2]}}]})
    with pytest.raises(refshade.SceneError, match=r"image\.palette"):
        refshade.scene_from_dict({"image": {"palette": [[1, 0]]}})


def test_the_command_line_writes_the_palette_view_and_the_indices(tmp_path, capsys):
    path = tmp_path / "ci.toml"
    path.write_text('[image]\nwidth = 32\nheight = 24\n[shading]\ncolor_mode = "index"\n[[lights]]\n'
                    '[[objects]]\nshape = "sphere"\n[objects.material]\ncolor_indexes = [0, 20, 31]\n')
    status, _, err = run(capsys, "render", str(path), "-o", str(tmp_path / "ci.png"), "--aov", "index")
    assert status == 0, err
    indices = np.load(tmp_path / "ci.index.npy")
    assert indices.shape == (24, 32) and 19.0 < indices.max() <= 31.0
    status, _, err = run(capsys, "render", str(path), "-o", str(tmp_path / "t.png"), "--aov", "terms")
    assert status == 2 and "--aov terms" in err and not (tmp_path / "t.png").exists()
