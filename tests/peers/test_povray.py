"""Cross-check against POV-Ray 3.7: method "exact" and the lecture's (R.V)^n on true surfaces.

Bound (see ``refshade.peers.povray.WITHIN``): POV-Ray computes in float32 and writes 16
bits, so a correct match is within 1e-5 (half a 16-bit step is 7.6e-6) on 99.9 % of the
interior pixels and within a level of 255 anywhere.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.peers import povray

pytestmark = [pytest.mark.peers,
              pytest.mark.skipif(povray.unavailable() is not None, reason=f"{povray.unavailable()}")]

SCENES = Path(__file__).resolve().parents[2] / "scenes"
EXPRESSIBLE = sorted((SCENES / "povray").glob("*.toml")) + [SCENES / "opengl" / "cylinder.toml",
                                                           SCENES / "opengl" / "local-viewer.toml"]


@pytest.mark.parametrize("path", EXPRESSIBLE, ids=[p.stem for p in EXPRESSIBLE])
def test_povray_agrees_with_the_exact_method(path):
    [row] = povray.PEER.compare(refshade.load_scene(path))
    print("\n" + row.row())
    assert row.verdict == "pass", row.row()
    assert row.numbers["max abs"] <= 1e-5          # measured: every pixel, edges included


def test_the_catalogue_covers_both_highlights_spots_fading_and_every_primitive():
    scenes = [refshade.load_scene(p) for p in EXPRESSIBLE]
    assert {s.shading.specular for s in scenes} == {"blinn", "phong"}
    assert {o.shape for s in scenes for o in s.objects} >= {"sphere", "cube", "cylinder", "die"}
    assert {o.params["bevel"] > 0 for s in scenes for o in s.objects if o.shape == "die"} == {
        True, False}                                  # the rounded and the sharp die
    lights = [light for s in scenes for light in s.lights]
    assert any(light.is_spot for light in lights)
    assert any(light.linear_attenuation for light in lights)
    assert any(light.quadratic_attenuation for light in lights)
    assert any(o.material.shininess >= 1000 for s in scenes for o in s.objects)


def test_the_bound_sees_the_other_highlight():
    """Blinn's (N.H)^s against POV-Ray's (R.V)^n: far outside the bound, so it can fail."""
    scene = refshade.load_scene(SCENES / "povray" / "sphere-phong.toml")
    theirs = povray.PEER.render(scene).image
    blinn = refshade.render(scene, specular="blinn")
    assert np.abs(theirs - blinn).max() > 1000 * povray.WITHIN


@pytest.mark.parametrize("change,reason", [
    (lambda s: dataclasses.replace(s, light_model=dataclasses.replace(s.light_model,
                                                                      local_viewer=False)),
     "infinite viewer"),
    (lambda s: dataclasses.replace(s, lights=(dataclasses.replace(s.lights[0],
                                                                  ambient=(0.1, 0.1, 0.1, 1.0)),)),
     "own ambient"),
    (lambda s: dataclasses.replace(s, lights=(dataclasses.replace(s.lights[0],
                                                                  specular=(0.5, 0.5, 0.5, 1.0)),)),
     "one colour"),
    (lambda s: dataclasses.replace(s, objects=(dataclasses.replace(
        s.objects[0], material=dataclasses.replace(s.objects[0].material,
                                                   specular=(0.5, 0.2, 0.2, 1.0))),)),
     "coloured specular"),
    (lambda s: dataclasses.replace(s, lights=(dataclasses.replace(
        s.lights[0], linear_attenuation=0.1, quadratic_attenuation=0.1),)),
     "linear and quadratic"),
    (lambda s: dataclasses.replace(s, camera=dataclasses.replace(s.camera, eye=(0.0, 0.0, 0.5))),
     "inside"),
])
def test_povray_says_what_it_cannot_express(change, reason):
    scene = change(refshade.load_scene(SCENES / "povray" / "sphere-phong.toml"))
    assert reason in povray.PEER.can_render(scene, "exact")
    [row] = povray.PEER.compare(scene)
    assert row.verdict == "n/a" and reason in row.note


def test_povray_checks_only_the_exact_method():
    scene = refshade.load_scene(SCENES / "povray" / "sphere-phong.toml")
    assert "exact" in povray.PEER.can_render(scene, "phong")
    mesh = refshade.scene_from_dict({"light_model": {"local_viewer": True}, "objects": [
        {"shape": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "faces": [[0, 1, 2]]}]})
    assert "no POV-Ray primitive" in povray.PEER.can_render(mesh, "exact")
