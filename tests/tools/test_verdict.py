"""``refshade check`` against mistakes made by a shader written in the tests, not by refshade.

``shade_like_a_user`` (``tests/user_shader.py``) is an independent per-pixel implementation
of OpenGL 2.1's lighting (section 2.14.1) with a switch for each classic mistake. Every
mistake that shows in a scene must fail there with its id named as the cause; correct
renders sampled differently must pass.
"""

from pathlib import Path

import numpy as np
import pytest
from user_shader import shade_like_a_user, to_levels

import refshade
from refshade.encoding import srgb_encode
from refshade.tools.check import check_image
from refshade.verify.catalogue import MISTAKES

SCENES = Path(__file__).resolve().parents[2] / "scenes" / "check"
NAMES = ["die", "sphere-two-lights", "spot-card", "backlit"]


@pytest.fixture(scope="module")
def scenes():
    return {name: refshade.load_scene(SCENES / f"{name}.toml") for name in NAMES}



@pytest.mark.parametrize("name", NAMES)
def test_the_users_correct_shader_passes(scenes, name):
    verdict = check_image(scenes[name], to_levels(shade_like_a_user(scenes[name])))
    assert verdict.passed, verdict.report()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("variant", ["float32", "float32-reversed-order", "truncation",
                                     "supersampled-2x2", "supersampled-4x4"])
def test_correct_renders_sampled_differently_pass(scenes, name, variant):
    scene = scenes[name]
    if variant.startswith("float32"):
        image = to_levels(shade_like_a_user(scene, dtype=np.float32,
                                            reverse=variant.endswith("order")))
    elif variant == "truncation":
        image = to_levels(shade_like_a_user(scene), rounding=np.floor)
    else:
        image = refshade.to_8bit(refshade.render(scene, supersample=int(variant[-1])))
    verdict = check_image(scene, image)
    assert verdict.passed, f"{variant}: {verdict.report()}"


@pytest.mark.peers
@pytest.mark.parametrize("path", sorted((SCENES.parent / "opengl").glob("*.toml"))
                         + [SCENES.parent / "die.toml"], ids=lambda p: p.stem)
def test_mesas_own_images_pass(path):
    from refshade.peers import opengl

    if opengl.unavailable():
        pytest.skip(opengl.unavailable())
    scene = opengl.like_for_like(refshade.load_scene(path), "gouraud")
    if opengl.PEER.can_render(scene, "gouraud"):
        pytest.skip(opengl.PEER.can_render(scene, "gouraud"))
    verdict = check_image(scene, opengl.PEER.render(scene, "gouraud").image)
    assert verdict.passed, verdict.report()


CONFUSION = []
VISIBLE_LEVELS = 6
VISIBLE_SHARE = 0.005
"""A mistake is visible in a scene when it moves at least 0.5 % of the object's pixels by
6 levels or more (three times the tolerance, 2.4 % of the range): what a person sees side
by side. Smaller effects may still fail (the verdict is stricter), but need not."""


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("mistake", MISTAKES)
def test_every_visible_mistake_fails_and_is_named_first(scenes, name, mistake):
    scene = scenes[name]
    srgb = mistake.endswith("as-srgb")           # an image that declares sRGB
    correct = shade_like_a_user(scene)
    correct = to_levels(srgb_encode(correct) if srgb else correct).astype(int)
    wrong = to_levels(shade_like_a_user(scene, mistake))
    covered = refshade.render_detailed(scene, margins=False).coverage > 0
    visible = int((np.abs(wrong.astype(int) - correct).max(axis=-1) >= VISIBLE_LEVELS).sum())
    verdict = check_image(scene, wrong, encoding="srgb" if srgb else "linear")
    first = verdict.causes[0].id if verdict.causes else "-"
    CONFUSION.append((name, mistake, visible, "PASS" if verdict.passed else "FAIL", first))
    print(f"\n{name:<18} {mistake:<28} visible {visible:>6}  "
          f"{'PASS' if verdict.passed else 'FAIL'}  first: {first}")
    if visible < VISIBLE_SHARE * covered.sum():
        pytest.skip(f"{mistake} does not show in {name} ({visible} pixels off by "
                    f">= {VISIBLE_LEVELS} levels)")
    assert not verdict.passed, verdict.report()
    assert first == mistake, verdict.report()      # named as the cause, not merely the nearest


@pytest.mark.parametrize("local", [True, False], ids=["local", "infinite"])
def test_under_glortho_the_viewer_is_opengls_and_a_swapped_one_is_named(local):
    """glOrtho with and without a local viewer (OpenGL 2.1, 2.14.1: the view vector to the
    eye-coordinate origin whatever the projection): the user's shader, which lights by GL's
    definition alone, passes, and with the viewers swapped fails with ``viewer-swapped``."""
    scene = refshade.scene_from_dict({
        "image": {"width": 160, "height": 120},
        "camera": {"eye": [1.0, 0.8, 3.0], "projection": "orthographic", "height": 2.6},
        "light_model": {"local_viewer": local},
        "lights": [{"position": [2.0, 3.0, 4.0, 1.0]}],
        "shading": {"method": "phong"},
        "objects": [{"shape": "sphere", "radius": 1.0, "segments": 96, "rings": 48,
                     "material": {"specular": [0.9, 0.9, 0.9], "shininess": 30.0}}]})
    right = check_image(scene, to_levels(shade_like_a_user(scene)))
    assert right.passed, right.report()
    wrong = check_image(scene, to_levels(shade_like_a_user(scene, "viewer-swapped")))
    assert not wrong.passed and wrong.causes and wrong.causes[0].id == "viewer-swapped", \
        wrong.report()
