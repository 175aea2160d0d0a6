"""Each term of the lecture / OpenGL 2.1 section 2.14.1 against an analytic value."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from refshade import lighting as L

Z = np.array([0.0, 0.0, 1.0])


def unit(angle_deg, axis=0):
    """Unit vector at ``angle_deg`` from +z, tilted towards +x (axis 0) or +y (axis 1)."""
    a = np.radians(angle_deg)
    v = np.zeros(3)
    v[axis], v[2] = np.sin(a), np.cos(a)
    return v


def test_lambert_at_60_degrees_is_half():
    kd, ip = np.array([0.8, 0.6, 0.4]), np.array([1.0, 0.5, 2.0])
    got = L.lambert(Z, unit(60), kd, ip)
    np.testing.assert_allclose(got, 0.5 * kd * ip, rtol=1e-12)


def test_lambert_is_zero_behind_the_surface():
    assert np.all(L.lambert(Z, unit(120), [1, 1, 1], [1, 1, 1]) == 0.0)


def test_emission_and_ambient_terms():
    np.testing.assert_array_equal(L.emission([0.1, 0.2, 0.3]), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(L.global_ambient([0.2, 0.4, 0.6], [0.5, 0.5, 1.0]), [0.1, 0.2, 0.6])
    np.testing.assert_allclose(L.light_ambient([0.2, 0.4, 0.6], [1.0, 0.0, 2.0]), [0.2, 0.0, 1.2])


def test_attenuation_opengl_and_lecture_forms():
    d = np.array([0.5, 1.0, 2.0, 4.0])
    np.testing.assert_allclose(L.attenuation(d, 1.0, 0.5, 0.25), 1 / (1 + 0.5 * d + 0.25 * d * d))
    np.testing.assert_allclose(L.attenuation(d, 0.0, 0.0, 1.0), 1 / d**2)   # lecture f_att = 1/d^2
    np.testing.assert_array_equal(L.attenuation(d, 1.0, 0.0, 0.0), 1.0)


def test_attenuation_of_a_light_on_the_surface_is_finite():
    assert np.isfinite(L.attenuation(np.array([0.0]), 0.0, 0.0, 1.0)).all()


def test_spot_inside_30_degree_cone_with_exponent_2_is_cos_squared():
    s = -Z                                  # spot points down -z; the point lies below the light
    l = unit(20)                            # 20 degrees off the axis, inside a 30 degree cone
    np.testing.assert_allclose(L.spot(l, s, 30.0, 2.0), np.cos(np.radians(20)) ** 2, rtol=1e-12)
    assert L.spot(unit(40), s, 30.0, 2.0) == 0.0                            # outside the cone
    assert L.spot(unit(40), s, 180.0, 2.0) == 1.0                           # no spot
    assert L.spot(unit(30 - 1e-9), s, 30.0, 0.0) == 1.0                     # exponent 0 inside


def test_blinn_specular_with_shininess_0_is_the_full_product_where_lit():
    s_cm, s_cl = np.array([0.5, 0.25, 1.0]), np.array([1.0, 2.0, 0.5])
    lit = L.blinn_specular(Z, unit(80), unit(-70), s_cm, s_cl, 0.0)
    np.testing.assert_allclose(lit, s_cm * s_cl)
    unlit = L.blinn_specular(Z, unit(95), Z, s_cm, s_cl, 0.0)              # f_i = 0 behind
    np.testing.assert_array_equal(unlit, 0.0)


def test_blinn_specular_analytic():
    # l at 40 degrees, v at -20 degrees in the same plane: h at 10 degrees from n
    got = L.blinn_specular(Z, unit(40), unit(-20), [1, 1, 1], [1, 1, 1], 20.0)
    np.testing.assert_allclose(got, np.cos(np.radians(10)) ** 20, rtol=1e-12)


def test_phong_specular_analytic():
    # R is l mirrored: at -40 degrees; v at -20 degrees, so alpha = 20 degrees
    np.testing.assert_allclose(L.reflect(unit(40), Z), unit(-40), atol=1e-15)
    got = L.phong_specular(Z, unit(40), unit(-20), [0.5, 0.5, 0.5], [1, 1, 1], 100.0)
    np.testing.assert_allclose(got, 0.5 * np.cos(np.radians(20)) ** 100, rtol=1e-12)


def test_phong_and_blinn_peak_at_the_mirror_direction():
    for term in (L.phong_specular, L.blinn_specular):
        np.testing.assert_allclose(term(Z, unit(30), unit(-30), [1, 1, 1], [1, 1, 1], 800.0), 1.0)


@pytest.mark.parametrize("shape", [(5,), (2, 3), (2, 3, 4)])
def test_terms_accept_any_leading_shape(shape):
    g = np.random.default_rng(1)
    n = L.normalize(g.normal(size=shape + (3,)))
    l = L.normalize(g.normal(size=shape + (3,)))
    v = L.normalize(g.normal(size=shape + (3,)))
    c = g.uniform(size=shape + (3,))
    flat = lambda a: a.reshape(-1, a.shape[-1])  # noqa: E731
    for term in (L.blinn_specular, L.phong_specular):
        got = term(n, l, v, c, c, 10.0)
        assert got.shape == shape + (3,)
        np.testing.assert_allclose(flat(got), term(flat(n), flat(l), flat(v), flat(c), flat(c), 10.0))
    assert L.lambert(n, l, c, c).shape == shape + (3,)
    assert L.spot(l, np.array([0, 0, -1.0]), 45.0, 3.0).shape == shape
    assert L.attenuation(np.abs(g.normal(size=shape)), 1.0, 0.1, 0.01).shape == shape


finite = st.floats(-1e3, 1e3, allow_nan=False)
vec = arrays(np.float64, (4, 3), elements=finite)


@settings(max_examples=200, deadline=None)
@given(n=vec, l=vec, v=vec, shininess=st.floats(0, 1000), cutoff=st.floats(0, 90),
       exponent=st.floats(0, 128))
def test_no_nan_from_finite_input(n, l, v, shininess, cutoff, exponent):
    n, l, v = L.normalize(n), L.normalize(l), L.normalize(v)   # zero vectors stay zero
    c = np.ones(3)
    for out in (L.lambert(n, l, c, c), L.blinn_specular(n, l, v, c, c, shininess),
                L.phong_specular(n, l, v, c, c, shininess), L.spot(l, Z, cutoff, exponent),
                L.half_vector(l, v), L.normalize(np.zeros((2, 3)))):
        assert np.all(np.isfinite(out))


def _eye_light(position, diffuse=(1, 1, 1), specular=(1, 1, 1), ambient=(0, 0, 0),
               attenuation=(1.0, 0.0, 0.0), spot_direction=(0, 0, -1), cutoff=180.0, exponent=0.0):
    return L.EyeLight(np.asarray(position, float), np.asarray(ambient, float),
                      np.asarray(diffuse, float), np.asarray(specular, float),
                      np.asarray(spot_direction, float), exponent, cutoff, attenuation)


def _material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(0, 0, 0), emission=(0, 0, 0), n=0.0):
    return L.SurfaceMaterial(*(np.asarray(x, float) for x in (ambient, diffuse, specular, emission)),
                             np.asarray(n, float))


def test_shade_sums_every_term_per_channel():
    """e + a_cm a_cs + att spot (a_cm a_cl + lambert + specular), coloured light per channel."""
    p, n = np.array([[0.0, 0.0, -2.0]]), np.array([[0.0, 0.0, 1.0]])
    light = _eye_light([0, 0, 0, 1], diffuse=(0.5, 1.0, 0.2), specular=(1, 1, 1),
                       ambient=(0.1, 0.2, 0.3), attenuation=(0.0, 0.0, 1.0))
    m = _material(ambient=(0.5, 0.5, 0.5), diffuse=(0.4, 0.4, 0.4), specular=(0.2, 0.1, 0.0),
                  emission=(0.01, 0.02, 0.03), n=10.0)
    got = L.shade(p, n, m, [light], np.array([0.2, 0.2, 0.2]), clamp=False)
    att = 1 / 4.0                        # d = 2, k = (0, 0, 1)
    # infinite viewer: h = normalize((0,0,1) + (0,0,1)) = n, so (n.h)^10 = 1
    expected = (np.array([0.01, 0.02, 0.03]) + 0.5 * 0.2
                + att * (0.5 * np.array([0.1, 0.2, 0.3]) + 0.4 * np.array([0.5, 1.0, 0.2])
                         + np.array([0.2, 0.1, 0.0])))
    np.testing.assert_allclose(got[0], expected, rtol=1e-12)


def test_shade_sums_lights_and_clamps():
    p, n = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    m = _material(diffuse=(0.5, 0.5, 0.5))
    lights = [_eye_light([0, 0, 1, 0], diffuse=(0.5, 0.5, 0.5)) for _ in range(8)]
    np.testing.assert_allclose(L.shade(p, n, m, lights[:3], np.zeros(3), clamp=False), [[0.75] * 3])
    np.testing.assert_allclose(L.shade(p, n, m, lights, np.zeros(3)), [[1.0] * 3])   # 2.0 clamped


def test_local_viewer_uses_the_direction_to_the_eye():
    p, n = np.array([[1.0, 0.0, -1.0]]), np.array([[0.0, 0.0, 1.0]])
    light = _eye_light([0, 0, 1, 0], diffuse=(0, 0, 0))
    m = _material(specular=(1, 1, 1), n=50.0)
    infinite = L.shade(p, n, m, [light], np.zeros(3), local_viewer=False)
    local = L.shade(p, n, m, [light], np.zeros(3), local_viewer=True)
    np.testing.assert_allclose(infinite, 1.0)                     # h = n
    h = L.normalize(np.array([0, 0, 1.0]) + L.normalize(-p[0]))
    np.testing.assert_allclose(local[0], h[2] ** 50, rtol=1e-12)


def test_spot_and_attenuation_only_scale_positional_lights():
    p, n = np.array([[0.0, 0.0, -3.0]]), np.array([[0.0, 0.0, 1.0]])
    m = _material(diffuse=(1, 1, 1))
    directional = _eye_light([0, 0, 1, 0], attenuation=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(L.shade(p, n, m, [directional], np.zeros(3)), 1.0)
    spot = _eye_light([0, 0, 0, 1], spot_direction=(0, 0, -1), cutoff=10.0, exponent=4.0)
    np.testing.assert_allclose(L.shade(p, n, m, [spot], np.zeros(3)), 1.0)   # on the axis
    off = np.array([[3.0, 0.0, -3.0]])                                        # 45 degrees off
    np.testing.assert_array_equal(L.shade(off, n, m, [spot], np.zeros(3)), 0.0)


def test_matte_scene_evaluates_no_power_no_attenuation_no_spot(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("evaluated a term the inputs cannot use")

    for name in ("blinn_specular", "phong_specular", "attenuation", "spot"):
        monkeypatch.setattr(L, name, forbidden)
    p, n = np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1))
    m = _material(ambient=(0.2,) * 3, diffuse=(0.8,) * 3)   # no specular
    light = _eye_light([0, 0, 1, 0])                        # directional, no spot
    for model in ("blinn", "phong"):
        L.shade(p, n, m, [light], np.full(3, 0.2), specular_model=model)
