"""Issue 34, item 6: the lighting conventions of established engines, named.

VTK's OpenGL2 polydata mapper (read in ``vtkOpenGLPolyDataMapper.cxx``) lights with one
colour per light, drops the lights' own ambient, limits exponents to 128 and lights per
pixel whatever interpolation was asked, with (R.V)^s and always a local viewer. Each is
drawn here by the tests' own shader (``tests/user_shader.py``), never by refshade."""

from __future__ import annotations

from pathlib import Path

import pytest
from user_shader import shade_like_a_user, to_levels

import refshade
from refshade._pipeline import with_overrides
from refshade.tools.check import check_image

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def load(name, **overrides):
    scene = refshade.load_scene(SCENES / f"{name}.toml")
    return with_overrides(scene, **overrides) if overrides else scene


def named(scene, image, expected):
    verdict = check_image(scene, image)
    assert not verdict.passed, verdict.report()
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None, verdict.report()
    return first, verdict


LIT = {"image": {"width": 160, "height": 120}, "camera": {"eye": [0.0, 0.6, 3.2]},
       "light_model": {"ambient": [0.15, 0.15, 0.15, 1.0]},
       "lights": [{"position": [2.0, 2.0, 3.0, 1.0], "ambient": [0.25, 0.2, 0.15, 1.0],
                   "diffuse": [0.9, 0.85, 0.8, 1.0], "specular": [0.3, 0.5, 1.0, 1.0]}],
       "shading": {"method": "phong"},
       "objects": [{"shape": "sphere", "radius": 1.0, "segments": 96, "rings": 48,
                    "material": {"ambient": [0.6, 0.5, 0.4, 1.0], "diffuse": [0.7, 0.5, 0.3, 1.0],
                                 "specular": [0.8, 0.8, 0.8, 1.0], "shininess": 25.0}}]}


@pytest.mark.parametrize("mistake", ["specular-from-diffuse", "light-ambient-missing"])
def test_a_light_model_convention_is_named(mistake):
    scene = refshade.scene_from_dict(LIT)
    first, verdict = named(scene, to_levels(shade_like_a_user(scene, mistake)), mistake)
    assert first.id == mistake and first.kind == "lighting", verdict.report()


def test_exponents_clamped_to_128_are_named_where_the_scene_goes_beyond():
    scene = load("stiff/highlight")                         # shininess 1000
    first, verdict = named(scene, to_levels(shade_like_a_user(scene, "exponents-clamped-128")),
                           "exponents-clamped-128")
    assert first.id == "exponents-clamped-128", verdict.report()
    assert "exponents-clamped-128" not in {e.id for e in check_image(
        load("check/die"), to_levels(shade_like_a_user(load("check/die"), "ambient-missing"))
    ).diagnosis}                                            # not offered at shininess 40


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights", "opengl/two-side"])
def test_per_pixel_lighting_where_gouraud_is_asked_is_named(name):
    """The user's shader lights every pixel: on a Gouraud scene that is the mistake."""
    scene = load(name, method="gouraud")
    first, verdict = named(scene, to_levels(shade_like_a_user(scene)), "per-pixel-lighting")
    assert first.id == "per-pixel-lighting" and first.kind == "shading", verdict.report()
    right = check_image(scene, to_levels(shade_like_a_user(scene, "per-vertex-lighting")))
    assert right.passed, right.report()


def test_vtks_phong_with_a_local_viewer_on_a_two_sided_scene_is_the_pair():
    """(R.V)^s where (N.H)^s is asked, and a local viewer where an infinite one is: a pair
    whose parts are both in the catalogue."""
    scene = load("opengl/two-side", specular="blinn")
    image = to_levels(shade_like_a_user(scene, ("phong-blinn-swapped", "viewer-swapped")))
    first, verdict = named(scene, image, None)
    assert first.kind == "pair" and set(first.parts) == {"phong-blinn-swapped", "viewer-swapped"}, \
        verdict.report()


def test_entries_that_draw_the_same_image_are_one_cause_with_the_other_named():
    """On opengl/spot (R.V)^s and the viewer reversed draw images within the tolerance of
    each other everywhere: one cause, the other named beside it, in words and JSON."""
    scene = load("opengl/spot")
    for mistake in ("phong-blinn-swapped", "viewer-reversed"):
        verdict = check_image(scene, to_levels(shade_like_a_user(scene, mistake)))
        assert len(verdict.causes) == 1, verdict.report()
        first = verdict.causes[0]
        assert {first.id, *first.same_image} == {"phong-blinn-swapped", "viewer-reversed"}
        assert "draws the same image in this scene as" in verdict.report()
        assert verdict.as_json()["diagnosis"][0]["same_image"] == list(first.same_image)


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights", "check/spot-card",
                                  "check/backlit"])
def test_three_js_phong_is_named_as_another_lighting_model(name):
    """Issue 34, item 5: three.js's MeshPhongMaterial, reproduced by the tests' shader from
    its published equations (``_three_phong``), on every catalogue scene with a highlight:
    named with the kind ``model``, in words a user porting from three.js recognises."""
    scene = load(name)
    first, verdict = named(scene, to_levels(shade_like_a_user(scene, "three-phong")),
                           "three-phong")
    assert first.id == "three-phong" and first.kind == "model", verdict.report()
    assert "three.js" in verdict.report()


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights", "opengl/two-side"])
def test_lambert_over_pi_is_named_as_another_lighting_model(name):
    scene = load(name, method="gouraud")
    image = to_levels(shade_like_a_user(scene, ("per-vertex-lighting", "lambert-over-pi")))
    first, verdict = named(scene, image, "lambert-over-pi")
    assert first.id == "lambert-over-pi" and first.kind == "model", verdict.report()
