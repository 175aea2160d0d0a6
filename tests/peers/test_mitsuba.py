"""Cross-check against Mitsuba 3 on the diffuse scenes, by Monte Carlo.

Bounds: against refshade's exact method box-filtered 8 x 8, mean absolute error <= 0.005,
SSIM >= 0.999 and mean CIEDE2000 <= 0.5 at 256 samples per pixel (see
``refshade.peers.mitsuba.SPP`` for why that count); the error falls as spp^-1/2.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.peers import mitsuba

SCENES = Path(__file__).resolve().parents[2] / "scenes"
DIFFUSE = sorted((SCENES / "diffuse").glob("*.toml"))

pytestmark = [pytest.mark.peers, pytest.mark.skipif(mitsuba.unavailable() is not None,
                                                    reason=f"{mitsuba.unavailable()}")]


@pytest.mark.parametrize("path", DIFFUSE, ids=[p.stem for p in DIFFUSE])
def test_mitsuba_agrees_on_diffuse_scenes(path):
    rows = mitsuba.PEER.compare(refshade.load_scene(path))
    print("\n" + "\n".join(r.row() for r in rows))
    assert [r.verdict for r in rows] == ["pass"]


@pytest.mark.parametrize("name,reason", [("opengl/directional-sphere", "specular"),
                                         ("opengl/spot", "spot"), ("opengl/two-side", "mesh"),
                                         ("opengl/positional-attenuation", "ambient"),
                                         ("die", "1/d^2")])
def test_mitsuba_says_what_it_cannot_render(name, reason):
    [row] = mitsuba.PEER.compare(refshade.load_scene(SCENES / f"{name}.toml"))
    assert row.verdict == "n/a" and reason in row.note, row.note


def test_mitsuba_error_falls_as_one_over_sqrt_spp():
    """On the sphere (no geometry approximation) the only error is Monte Carlo noise:
    RMSE ~ spp^-1/2. A log-log fit over 4..256 spp must give a slope in [-0.6, -0.4]."""
    rows = mitsuba.convergence(refshade.load_scene(SCENES / "diffuse" / "sphere-point.toml"),
                                       spps=(4, 16, 64, 256))
    spp = np.array([r["spp"] for r in rows], float)
    rmse = np.array([r["rmse"] for r in rows])
    slope = np.polyfit(np.log(spp), np.log(rmse), 1)[0]
    print("\n", rows, "slope", slope)
    assert -0.6 <= slope <= -0.4
    assert all(r["seconds"] > 0 for r in rows)


def test_a_kept_scene_renders_what_a_fresh_load_renders():
    """The loaded passes are kept between renders of one scene (a sweep's spp levels): the
    image at a seed is the same as after a fresh load, and a changed scene is loaded anew."""
    scene = refshade.builtin_scene("die-matte")
    scene = dataclasses.replace(scene, image=dataclasses.replace(scene.image, width=32, height=24))
    mitsuba._loaded.clear()
    fresh, _ = mitsuba.render(scene, spp=4, seed=3)
    mitsuba.render(scene, spp=16)
    assert len(mitsuba._loaded) == 1
    kept, _ = mitsuba.render(scene, spp=4, seed=3)
    np.testing.assert_array_equal(kept, fresh)
    brighter = dataclasses.replace(scene, light_model=dataclasses.replace(
        scene.light_model, ambient=(0.5, 0.5, 0.5, 1.0)))
    other, _ = mitsuba.render(brighter, spp=4, seed=3)
    assert len(mitsuba._loaded) == 2 and other.mean() > fresh.mean()
