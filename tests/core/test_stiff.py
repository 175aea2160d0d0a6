"""Stiff and extreme cases: finite, clamped, and the analytic value where there is one."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import refshade
from refshade import lighting as L
from refshade._pipeline import render_detailed

STIFF = Path(__file__).resolve().parents[2] / "scenes" / "stiff"
ALL = sorted(STIFF.glob("*.toml"))
METHODS = [("flat", "blinn"), ("gouraud", "blinn"), ("phong", "blinn"), ("phong", "phong"),
           ("gouraud", "phong")]
LEVEL = 1 / 255


def scene(name):
    return refshade.load_scene(STIFF / f"{name}.toml")


def replace_light(s, index=0, **changes):
    lights = list(s.lights)
    lights[index] = dataclasses.replace(lights[index], **changes)
    return dataclasses.replace(s, lights=tuple(lights))


def replace_material(s, **changes):
    obj = s.objects[0]
    return dataclasses.replace(s, objects=(dataclasses.replace(
        obj, material=dataclasses.replace(obj.material, **changes)),) + s.objects[1:])


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
@pytest.mark.parametrize("method,model", METHODS + [("exact", "blinn"), ("exact", "phong")])
def test_every_stiff_scene_renders_finite_and_clamped(path, method, model):
    s = refshade.load_scene(path)
    if method == "exact" and any(o.shape == "mesh" for o in s.objects):
        pytest.skip("a mesh has no exact surface")
    image = refshade.render(s, method=method, specular=model)
    assert np.all(np.isfinite(image)) and image.min() >= 0.0 and image.max() <= 1.0


def exact_sphere_specular(s, model):
    """The specular term at each pixel centre's exact ray-sphere hit (unit sphere, eye on +z)."""
    w, h = s.image.width, s.image.height
    t = np.tan(np.radians(s.camera.fovy) / 2)
    ys, xs = np.mgrid[0:h, 0:w]
    d = L.normalize(np.stack([(2 * (xs + 0.5) / w - 1) * t * w / h, (1 - 2 * (ys + 0.5) / h) * t,
                              -np.ones((h, w))], -1))
    eye = np.array(s.camera.eye)
    b = d @ eye
    disc = b * b - (eye @ eye - 1.0)
    hit = disc > 0
    p = eye + (-b - np.sqrt(np.where(hit, disc, 0)))[..., None] * d
    n = L.normalize(p)
    l = L.normalize(np.array(s.lights[0].position[:3]))
    term = {"blinn": L.blinn_specular, "phong": L.phong_specular}[model]
    value = term(n, l, np.array([0, 0, 1.0]), np.ones(3), np.ones(3), s.objects[0].material.shininess)
    return np.where(hit[..., None], value, 0.0)


@pytest.mark.parametrize("model", ["blinn", "phong"])
@pytest.mark.parametrize("n", [1.0, 20.0, 128.0, 1000.0, 5000.0])
def test_phong_shading_peak_matches_the_analytic_peak(model, n, engine):
    """Interpolated normals of a 256 x 128 sphere are within eps ~ 1e-4 rad of the true ones
    (the sagitta of a 1.4 degree chord). At the peak pixel, at angle theta off the mirror
    direction with value v = cos(theta)^n, d v / v = n tan(theta) eps, and n theta is at
    most sqrt(2 n ln(1/v)): the tolerance is that times eps."""
    s = replace_material(scene("highlight"), shininess=n)
    image = refshade.render(s, engine=engine, method="phong", specular=model)
    exact = exact_sphere_specular(s, model)
    v = exact.max()
    tolerance = 1e-4 * v * (np.sqrt(2 * n * np.log(1 / v)) + 1)
    assert abs(image.max() - v) <= tolerance
    assert v > 0.8      # a pixel centre falls near the mirror direction (n = 5000: 0.84)


def test_shininess_zero_gives_the_full_specular_where_lit(engine):
    s = replace_material(scene("highlight"), shininess=0.0)
    image, coverage = (lambda r: (r.image, r.coverage))(render_detailed(s, engine=engine,
                                                                       method="phong"))
    n_dot_l_positive = exact_sphere_specular(s, "blinn")[..., 0] > 0   # 0^0 = 1 where lit
    lit = coverage.astype(bool) & n_dot_l_positive
    assert np.all(image[lit] == 1.0)


def test_gouraud_cannot_exceed_its_brightest_vertex(engine):
    """The documented limit: with n = 1000 the highlight is narrower than a polygon of
    this sphere, so Gouraud shows only what its vertices caught."""
    s = replace_material(scene("highlight"), shininess=1000.0)
    image = refshade.render(s, engine=engine, method="gouraud")
    mesh = refshade.tessellate(s)[0]
    l = L.normalize(np.array(s.lights[0].position[:3]))
    vertex = L.blinn_specular(mesh.normals, l, np.array([0, 0, 1.0]), np.ones(3), np.ones(3), 1000.0)
    assert image.max() <= vertex.max() + 1e-12


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_grazing_light_is_continuous_except_for_blinns_gate(method, engine):
    """N.L = +-1e-8: Lambert and the lecture's Phong term are continuous through N.L = 0.
    OpenGL's Blinn term is not: f_i cuts (n.h)^s from its value to 0 at the terminator,
    and the jump is exactly that value (here h is 45 degrees off n: 0.707^5 = 0.177)."""
    above = scene("grazing")
    below = replace_light(above, position=(1.0, 0.0, -1e-8, 0.0))
    for model in ("blinn", "phong"):
        a = render_detailed(above, engine=engine, method=method, specular=model)
        b = render_detailed(below, engine=engine, method=method, specular=model)
        covered = a.coverage == 1
        jump = a.image[covered] - b.image[covered]
        if model == "phong":
            assert np.abs(jump).max() <= LEVEL
        else:
            h = L.half_vector(L.normalize(np.array([1.0, 0.0, 1e-8])), np.array([0, 0, 1.0]))
            np.testing.assert_allclose(jump, h[2] ** 5, rtol=1e-6)


def test_light_on_the_surface_clamps_at_the_light_and_falls_off(engine):
    """k = (0, 0, 1) and d -> 0: the light's ambient (0.5 * 0.2 / d^2) saturates near it."""
    s = scene("light-on-surface")
    image = refshade.render(s, engine=engine, method="phong")
    ndc = 0.25 / (3 * np.tan(np.radians(30)))
    col, row = int((ndc + 1) * 32), int((1 - ndc) * 32)
    assert image[row, col].min() == 1.0
    ys, xs = np.mgrid[0:64, 0:64]
    far = (np.hypot(ys - row, xs - col) > 20) & (image.max(axis=2) > 0)
    assert image[far].max() < 0.04 + 0.1 / 0.5**2 and np.all(np.isfinite(image))


def test_light_inside_the_sphere_gives_attenuated_ambient_only(engine):
    s = scene("light-inside")
    for method in ("flat", "gouraud", "phong"):
        r = render_detailed(s, engine=engine, method=method)
        covered = r.coverage == 1
        # n.l < 0 everywhere outside: emission 0 + global 0.2*0.2 + att (1/r^2 = 1) * 0.3*0.2;
        # exact at the vertices (Gouraud). Flat and Phong light points on the chords, which lie
        # up to 1 - cos(7.5 deg / 2) = 0.2 % inside the sphere: att up to 1.004, 2.6e-4 more.
        tolerance = 1e-9 if method == "gouraud" else 6e-4
        np.testing.assert_allclose(r.image[covered], 0.04 + 0.06, rtol=0, atol=tolerance)


@pytest.mark.parametrize("exponent", [0.0, 128.0])
def test_spot_cutoff_180_ignores_the_exponent(exponent, engine):
    s = replace_light(scene("spot-cone"), spot_cutoff=180.0, spot_exponent=exponent)
    no_spot = replace_light(scene("spot-cone"), spot_cutoff=180.0, spot_exponent=0.0)
    np.testing.assert_array_equal(refshade.render(s, engine=engine),
                                  refshade.render(no_spot, engine=engine))


@pytest.mark.parametrize("exponent", [0.0, 128.0])
def test_spot_cutoff_0_lights_nothing_off_axis(exponent, engine):
    s = replace_light(scene("spot-cone"), spot_cutoff=0.0, spot_exponent=exponent)
    dark = replace_light(scene("spot-cone"), diffuse=(0, 0, 0, 1), specular=(0, 0, 0, 1))
    diff = np.abs(refshade.render(s, engine=engine, method="phong")
                  - refshade.render(dark, engine=engine, method="phong"))
    assert (diff.max(axis=2) > 0).sum() <= 1     # at most the pixel on the axis itself


@pytest.mark.parametrize("exponent", [0.0, 128.0])
def test_spot_cutoff_90_lights_the_half_space(exponent, engine):
    s = replace_light(scene("spot-cone"), spot_cutoff=90.0, spot_exponent=exponent)
    r = render_detailed(s, engine=engine, method="phong")
    lit = r.image.max(axis=2) > 0.04 + 1e-9
    if exponent == 0.0:
        assert np.all(lit[r.coverage == 1])                 # the whole floor is below the light
    else:
        assert lit.sum() < (r.coverage == 1).sum()          # cos^128 falls off


def test_a_point_exactly_on_the_cone_is_inside():
    """-l.s == cos(cutoff) exactly (a 90 degree cone, points in the light's plane)."""
    l = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    np.testing.assert_array_equal(L.spot(l, np.array([0.0, 0.0, -1.0]), 90.0, 0.0), [1.0, 1.0])
    np.testing.assert_array_equal(L.spot(l, np.array([0.0, 0.0, -1.0]), 90.0, 128.0), [0.0, 0.0])


def scaled(s, k):
    cam = s.camera
    camera = dataclasses.replace(cam, eye=tuple(k * np.array(cam.eye)),
                                 target=tuple(k * np.array(cam.target)), near=cam.near * k,
                                 far=cam.far * k)
    lights = tuple(dataclasses.replace(l, position=(*(k * np.array(l.position[:3])), l.position[3])
                                       if l.position[3] else l.position) for l in s.lights)
    objects = tuple(dataclasses.replace(o, translate=tuple(k * np.array(o.translate)),
                                        scale=tuple(k * np.array(o.scale))) for o in s.objects)
    return dataclasses.replace(s, camera=camera, lights=lights, objects=objects)


@pytest.mark.parametrize("k", [1e-6, 1e6])
@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_uniform_rescaling_changes_nothing_without_attenuation(k, method):
    base = refshade.builtin_scene()
    assert not any(l.is_attenuated for l in base.lights)
    a = refshade.render(base, method=method, width=160, height=120, supersample=1)
    b = refshade.render(scaled(base, k), method=method, width=160, height=120, supersample=1)
    # window coordinates, hence coverage, do not depend on the scale; colours only through
    # float64 rounding of positions ~1e6 or 1e-6 (relative 1e-16), measured below 1e-12
    assert np.abs(a - b).max() < 1e-9


def test_near_plane_at_1e_4_of_the_scene_changes_nothing():
    base = refshade.builtin_scene()
    near = dataclasses.replace(base, camera=dataclasses.replace(base.camera, near=2e-4))
    a = refshade.render(base, width=160, height=120, supersample=1)
    b = refshade.render(near, width=160, height=120, supersample=1)
    assert np.abs(a - b).max() < 1e-9


def test_degenerate_triangles_draw_nothing_and_break_nothing():
    s = scene("degenerate")
    only_degenerate = dataclasses.replace(s, objects=(dataclasses.replace(
        s.objects[0], params={**s.objects[0].params, "faces": s.objects[0].params["faces"][:3]}),))
    r = render_detailed(only_degenerate)
    assert r.coverage.sum() <= 64          # the sliver may touch a row of pixel centres, no more
    normals = refshade.tessellate(s)[0].normals
    assert np.all(np.isfinite(normals))


def test_cancelling_normals_leave_emission_and_ambient():
    s = scene("cancel-normals")
    for method in ("gouraud", "phong"):
        r = render_detailed(s, method=method)
        np.testing.assert_allclose(r.image[r.coverage == 1], [[0.1 + 0.04, 0.04, 0.04]] * int(
            (r.coverage == 1).sum()))


def test_overbright_light_clamps_to_one():
    r = render_detailed(scene("overbright"), method="phong")
    assert np.all(r.image[r.coverage == 1] == 1.0)


def test_camera_inside_an_object_sees_it_everywhere():
    r = render_detailed(scene("camera-inside"), method="phong")
    assert np.all(r.coverage == 1)
    assert r.image[..., 2].min() > 0.1       # the blue back material, lit from the eye


# -- properties -------------------------------------------------------------------------

unit_float = st.floats(0.0, 1.0)
colour = st.tuples(unit_float, unit_float, unit_float).map(lambda c: (*c, 1.0))


@settings(max_examples=40, deadline=None)
@given(diffuse=colour, specular=colour, ambient=colour, shininess=st.floats(0, 200),
       gain=st.floats(1.0, 50.0), positional=st.booleans(),
       method=st.sampled_from(["flat", "gouraud", "phong"]), model=st.sampled_from(["blinn", "phong"]))
def test_a_brighter_light_never_darkens_a_pixel(diffuse, specular, ambient, shininess, gain,
                                                positional, method, model):
    s = refshade.scene_from_dict({
        "image": {"width": 32, "height": 32}, "camera": {"eye": [0, 0, 4.0]},
        "lights": [{"position": [1.0, 2.0, 3.0, 1.0 if positional else 0.0], "diffuse": list(diffuse),
                    "specular": list(specular), "ambient": list(ambient),
                    "quadratic_attenuation": 0.1}],
        "objects": [{"shape": "sphere", "segments": 16, "rings": 8,
                     "material": {"specular": [0.5, 0.5, 0.5], "shininess": shininess}}]})
    l = s.lights[0]
    brighter = replace_light(s, diffuse=(*(gain * np.array(l.diffuse[:3])), 1.0),
                             specular=(*(gain * np.array(l.specular[:3])), 1.0),
                             ambient=(*(gain * np.array(l.ambient[:3])), 1.0))
    a = refshade.render(s, method=method, specular=model)
    b = refshade.render(brighter, method=method, specular=model)
    assert np.all(b >= a - 1e-12)


@settings(max_examples=200, deadline=None)
@given(direction=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
       t1=st.floats(0.01, 10), extra=st.floats(0.0, 10), k=st.tuples(st.floats(0, 2), st.floats(0, 2),
                                                                     st.floats(0.01, 2)),
       model=st.sampled_from(["blinn", "phong"]), local=st.booleans(),
       cutoff=st.sampled_from([30.0, 90.0, 180.0]))
def test_a_light_moved_away_along_its_ray_never_brightens_the_point(direction, t1, extra, k, model,
                                                                    local, cutoff):
    p = np.array([[0.2, -0.1, -3.0]])
    n = L.normalize(np.array([[0.3, 0.4, 1.0]]))
    u = L.normalize(np.array(direction))
    material = L.SurfaceMaterial(*(np.full(3, 0.5) for _ in range(4)), np.asarray(30.0))

    def colour_with_light_at(t):
        position = np.append(p[0] + t * u, 1.0)
        light = L.EyeLight(position, np.full(3, 0.3), np.ones(3), np.ones(3), -u, 2.0, cutoff,
                           tuple(k))
        return L.shade(p, n, material, [light], np.zeros(3), local_viewer=local,
                       specular_model=model, clamp=False)

    near, far = colour_with_light_at(t1), colour_with_light_at(t1 + extra)
    assert np.all(far <= near * (1 + 1e-12) + 1e-300)
