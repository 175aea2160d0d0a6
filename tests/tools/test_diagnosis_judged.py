"""Issue 34, item 1: the diagnosis's shares are taken over the pixels the verdict judges.

Another rasteriser covers outlines differently (which the verdict allows and does not
judge); an image that is a mistake's image everywhere else is named by that mistake, and
outline pixels alone never make a rasterisation cause. The images come from the tests'
own shader (``tests/user_shader.py``), their outlines from a render half a pixel off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from user_shader import shade_like_a_user, to_levels

import refshade
from refshade.image import silhouette_band
from refshade.tools.check import check_image
from refshade.tools.words import failure_text
from refshade.verify.catalogue import KINDS

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def with_other_outlines(scene, mistake):
    """The user's image with ``mistake`` made, its outline pixels (the silhouette band of
    refshade's coverage, widened by one pixel) taken from a correct render that a
    rasteriser half a pixel off draws: the situation of a real renderer."""
    wrong = to_levels(shade_like_a_user(scene, mistake))
    shifted = to_levels(shade_like_a_user(scene, "half-pixel-shift"))
    band = silhouette_band(refshade.render_detailed(scene, margins=False).coverage, width=2)
    return np.where(band[..., None], shifted, wrong), int(band.sum())


@pytest.mark.parametrize("path, mistake", [("check/die.toml", "viewer-reversed"),
                                           ("check/sphere-two-lights.toml", "viewer-reversed"),
                                           ("stiff/degenerate.toml", "ambient-missing"),
                                           ("check/die.toml", "ambient-missing")])
def test_a_mistake_drawn_with_another_rasterisers_outlines_is_named_alone(path, mistake):
    scene = refshade.load_scene(SCENES / path)
    image, outline = with_other_outlines(scene, mistake)
    verdict = check_image(scene, image)
    assert not verdict.passed
    assert verdict.causes and verdict.causes[0].id == mistake, verdict.report()
    # the outline's differences are reported apart, never as a rasterisation cause
    assert not any("rasterisation" in e.kinds for e in verdict.causes), verdict.report()
    pass


def test_outline_differences_alone_are_not_a_cause():
    """A correct image whose outlines another rasteriser drew passes, or fails without a
    rasterisation cause: coverage along outlines is not judged."""
    scene = refshade.load_scene(SCENES / "check" / "die.toml")
    image, _ = with_other_outlines(scene, None)
    verdict = check_image(scene, image)
    assert verdict.passed or not any(KINDS.get(p) == "rasterisation"
                                     for e in verdict.causes for p in (e.parts or (e.id,))), \
        verdict.report()


def _without_ambient(data):
    import dataclasses

    lights = [dataclasses.replace(light, ambient=np.zeros(3)) for light in data.lights]
    return dataclasses.replace(data, global_ambient=np.zeros(3), lights=lights)


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights"])
def test_a_lighting_mistake_drawn_by_a_rasteriser_that_also_deviates_is_the_cause_of_its_part(name):
    """Issue 34, item 3: the tests' model rasteriser truncating window coordinates to half
    pixels (1 sub-pixel bit, cut: a deviation no catalogue entry draws) with the ambient
    term left out: the ambient's entry is named as the cause of most of the difference, and
    the rest is said to fail on its own, in the words and in the JSON."""
    from model_raster import model_render

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    image = refshade.to_8bit(model_render(scene, bits=1, rounding="floor",
                                          change=_without_ambient))
    verdict = check_image(scene, image)
    assert not verdict.passed
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None and first.id == "ambient-missing" and first.partial, verdict.report()
    line = next(x for x in verdict.diagnosis_lines() if x.startswith("cause (lighting)"))
    assert "the rest fails too: " + failure_text(first.remains) in line
    entry = verdict.as_json()["diagnosis"][0]
    assert entry["cause"] is True and entry["partial"] is True and "rest" in entry
    assert entry["explained"] >= 0.9


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights"])
def test_the_half_pixel_truncating_rasteriser_alone_names_no_lighting_cause(name):
    """The same rasteriser with the lighting right: no lighting entry becomes a cause of a
    part (what is wrong is the rasterisation, which no entry explains by 90 %)."""
    from model_raster import model_render

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    verdict = check_image(scene, refshade.to_8bit(model_render(scene, bits=1, rounding="floor")))
    assert not verdict.passed
    assert not any(e.cause and e.kind == "lighting" for e in verdict.diagnosis), verdict.report()


SCENE_NAMES = ["check/die", "check/sphere-two-lights", "check/spot-card"]


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_window_coordinates_truncated_to_whole_pixels_are_named(name):
    """Issue 34, item 4: a rasteriser that casts window coordinates to int (the model
    rasteriser with 0 sub-pixel bits, truncated) is named, beside the rounded
    snapped-to-pixels."""
    from model_raster import model_render

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    verdict = check_image(scene, refshade.to_8bit(model_render(scene, bits=0, rounding="floor")))
    assert verdict.causes and verdict.causes[0].id == "truncated-to-pixels", verdict.report()


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_two_rasterisation_mistakes_together_are_one_rasteriser(name):
    """Truncated to pixels and the viewport half a pixel short: the pair of two
    rasterisation entries, and with the ambient left out, the lighting mistake beside it."""
    from model_raster import model_render

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    w, h = scene.image.width, scene.image.height
    short = ((w - 0.5) / w, (h - 0.5) / h)
    verdict = check_image(scene, refshade.to_8bit(model_render(
        scene, bits=0, rounding="floor", viewport=short)))
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None and set(first.parts) == {"truncated-to-pixels",
                                                      "viewport-off-by-half"}, verdict.report()
    assert first.kinds == ["rasterisation", "rasterisation"]
    verdict = check_image(scene, refshade.to_8bit(model_render(
        scene, bits=0, rounding="floor", change=_without_ambient)))
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None and set(first.parts) == {"truncated-to-pixels", "ambient-missing"}, \
        verdict.report()


GOURAUD_SCENES = ["diffuse/sphere-point", "opengl/directional-sphere",
                  "opengl/positional-attenuation"]


def _gouraud(name):
    """A catalogue scene lit per vertex at one sample per pixel, as the software
    rasterisers that step colour in fixed point draw it."""
    from refshade._pipeline import with_overrides

    return with_overrides(refshade.load_scene(SCENES / f"{name}.toml"), method="gouraud",
                          supersample=1, width=320, height=240)


@pytest.mark.parametrize("name", GOURAUD_SCENES)
def test_colour_stepped_in_fixed_point_along_spans_is_named_with_its_bits(name):
    """Issue 34, item 4: the model rasteriser walks each triangle's row span from its left
    end with the colour's step truncated to whole levels (0 fraction bits): the staircase
    is named as the cause with the bits that draw it; alone, and beside a lighting
    mistake as the pair's second part."""
    from model_raster import model_render

    scene = _gouraud(name)
    verdict = check_image(scene, refshade.to_8bit(model_render(scene, span_bits=0)))
    assert verdict.causes and verdict.causes[0].id == "fixed-point-spans", verdict.report()
    assert "0 fraction bits" in verdict.causes[0].description
    verdict = check_image(scene, refshade.to_8bit(model_render(
        scene, span_bits=0, change=_without_ambient)))
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None and set(first.parts) == {"fixed-point-spans", "ambient-missing"}, \
        verdict.report()


@pytest.mark.parametrize("name", GOURAUD_SCENES)
def test_truncated_coordinates_with_stepped_colour_are_one_rasteriser(name):
    """Window coordinates cast to int and colour stepped in whole levels (a small software
    GL's rasteriser): the pair of the two rasterisation entries, though the staircase's
    runs start elsewhere than either alone draws them."""
    from model_raster import model_render

    scene = _gouraud(name)
    verdict = check_image(scene, refshade.to_8bit(model_render(
        scene, span_bits=0, bits=0, rounding="floor")))
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None and set(first.parts) == {"fixed-point-spans",
                                                      "truncated-to-pixels"}, verdict.report()


def test_fewer_fraction_bits_are_fitted_and_tinygls_eight_pass():
    """On the spot-lit card's large triangles 2 and 4 fraction bits fail and are named
    with their own bits; 8 (TinyGL's 8.8 colour) keeps every step's error under the
    tolerance of 2 levels over these spans, and passes (GL converts colours to fixed point
    too, 2.14.9)."""
    from model_raster import model_render

    from refshade._pipeline import with_overrides

    scene = with_overrides(refshade.load_scene(SCENES / "check/spot-card.toml"),
                           method="gouraud", supersample=1)
    for bits in (2, 4):
        verdict = check_image(scene, refshade.to_8bit(model_render(scene, span_bits=bits)))
        assert verdict.causes and verdict.causes[0].id == "fixed-point-spans", verdict.report()
        assert f"{bits} fraction bits" in verdict.causes[0].description
    for name in ["check/spot-card", *GOURAUD_SCENES]:
        scene = _gouraud(name)
        assert check_image(scene, refshade.to_8bit(model_render(scene, span_bits=8))).passed
