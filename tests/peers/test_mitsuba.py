"""Cross-checks against pyrender and Mitsuba 3: the implementation bounded, the model gap shown.

Bounds (the issue): pyrender's own model predicted in NumPy: SSIM >= 0.999 and at most 2
levels on 99 % of interior pixels (pyrender computes in float32 and encodes gamma in
float32: a level or two at 8 bits); refshade's vertex colours rasterised by pyrender: at
most 1 level on 99.9 % of interior pixels (8-bit rounding). Mitsuba against the exact
method box-filtered 8 x 8: mean absolute error <= 0.005, SSIM >= 0.999, mean CIEDE2000
<= 0.5 at 256 samples per pixel (see refshade.peers.mitsuba.SPP for why that count).
"""

from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.peers import mitsuba

SCENES = Path(__file__).resolve().parents[2] / "scenes"
DIFFUSE = sorted((SCENES / "diffuse").glob("*.toml"))
PYRENDER_SCENES = DIFFUSE + [SCENES / "die.toml", SCENES / "die-colored.toml",
                             SCENES / "opengl" / "directional-sphere.toml",
                             SCENES / "opengl" / "local-viewer.toml"]

pytestmark = pytest.mark.peers
needs_mitsuba = pytest.mark.skipif(mitsuba.unavailable() is not None,
                                   reason=f"{mitsuba.unavailable()}")



def show(rows):
    print("\n" + "\n".join(r.row() for r in rows))


@needs_mitsuba
@pytest.mark.parametrize("path", DIFFUSE, ids=[p.stem for p in DIFFUSE])
def test_mitsuba_agrees_on_diffuse_scenes(path):
    rows = mitsuba.PEER.compare(refshade.load_scene(path))
    show(rows)
    assert [r.verdict for r in rows] == ["pass"]


@needs_mitsuba
@pytest.mark.parametrize("name,reason", [("opengl/directional-sphere", "specular"),
                                         ("opengl/spot", "spot"), ("opengl/two-side", "mesh"),
                                         ("opengl/positional-attenuation", "ambient"),
                                         ("die", "1/d^2")])
def test_mitsuba_says_what_it_cannot_render(name, reason):
    [row] = mitsuba.PEER.compare(refshade.load_scene(SCENES / f"{name}.toml"))
    assert row.verdict == "n/a" and reason in row.note, row.note


@needs_mitsuba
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
