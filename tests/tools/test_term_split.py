"""The term split (issue 25, item 6): ``theirs - ours`` fitted as a combination of the
lighting terms' images, terms that look alike over the object grouped, each factor with its
standard error.

The images under test are refshade's own terms recombined with known factors, so the factor
the split must report is known exactly; the tolerances are the fit's own (a noise-free
least-squares fit returns the factors to rounding, 1e-6 leaves room for the float64 sums of a
few thousand pixels).
"""

from pathlib import Path

import pytest

import refshade
from refshade.tools.words import split_words
from refshade.verify.passes import Passes
from refshade.verify.terms import term_images, term_split

SCENES = Path(__file__).resolve().parents[2] / "scenes" / "check"


def _split(scene, changed):
    """The split of refshade's render with each term in ``changed`` scaled by its factor."""
    passes = Passes(scene)
    ours = refshade.render(scene)
    terms = term_images(scene, passes)
    theirs = ours + sum((factor - 1.0) * terms[name] for name, factor in changed.items())
    return term_split(scene, ours, theirs, ours.any(axis=-1), passes)


def _group_of(split, term):
    return next(g for g in split.groups if term in g.terms)


@pytest.fixture(scope="module")
def two_lights():
    return refshade.load_scene(SCENES / "sphere-two-lights.toml")


def test_a_missing_light_comes_out_near_zero_not_one(two_lights):
    split = _split(two_lights, {"light 2 diffuse": 0.0})
    missing = _group_of(split, "light 2 diffuse")
    assert missing.separable
    assert abs(missing.factor) < 1e-6
    assert abs(_group_of(split, "light 1 diffuse").factor - 1.0) < 1e-6
    assert split_words(split)[0] == "light 2 diffuse missing"


def test_a_scaled_term_is_reported_with_its_factor_and_error(two_lights):
    split = _split(two_lights, {"light 1 diffuse": 0.6})
    group = _group_of(split, "light 1 diffuse")
    assert group.separable and abs(group.factor - 0.6) < 1e-6
    # a noise-free fit leaves no residual: the standard error is at rounding
    assert group.uncertainty < 1e-6
    assert split.explained > 1.0 - 1e-9
    assert split_words(split)[0].startswith("light 1 diffuse x 0.60 +- 0.00")


def test_terms_that_look_alike_are_grouped_not_given_wild_factors():
    """Grey global ambient and a grey light's ambient light the sphere in the same
    proportion everywhere: no fit can tell them apart, and the split must say so rather
    than print two factors of opposite sign."""
    scene = refshade.scene_from_dict({
        "format": 1, "image": {"width": 120, "height": 90},
        "light_model": {"ambient": [0.2, 0.2, 0.2]},
        "lights": [{"position": [1.0, 1.0, 1.0, 0.0], "ambient": [0.1, 0.1, 0.1],
                    "diffuse": [0.6, 0.5, 0.4]}],
        "objects": [{"shape": "sphere",
                     "material": {"ambient": [0.5, 0.4, 0.3], "diffuse": [0.5, 0.4, 0.3],
                                  "specular": [0.0, 0.0, 0.0]}}]})
    split = _split(scene, {"global ambient": 1.5})
    group = _group_of(split, "global ambient")
    assert set(group.terms) == {"global ambient", "light 1 ambient"}
    assert not group.separable
    # 0.5 x global ambient = (f - 1) x (global + light ambient), light ambient half of global
    assert abs(group.factor - (1.0 + 0.5 / 1.5)) < 1e-6
    assert _group_of(split, "light 1 diffuse").separable
    assert abs(_group_of(split, "light 1 diffuse").factor - 1.0) < 1e-6
    assert split_words(split)[0].endswith("together (not separable in this scene)")


def test_a_difference_of_another_shape_is_not_put_into_terms():
    """A spot cone ignored is no combination of the terms: a fit exists, but its factors
    are not findings and must not be printed."""
    from user_shader import shade_like_a_user

    scene = refshade.load_scene(SCENES / "spot-card.toml")
    passes = Passes(scene)
    ours = refshade.render(scene)
    theirs = shade_like_a_user(scene, "spot-ignored")
    split = term_split(scene, ours, theirs, ours.any(axis=-1), passes)
    assert split.explained < 0.95
    assert split_words(split) == []
