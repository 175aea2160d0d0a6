"""Cross-checks against pyrender and Mitsuba 3: the implementation bounded, the model gap shown.

Bounds (the issue): pyrender's own model predicted in NumPy: SSIM >= 0.999 and at most 2
levels on 99 % of interior pixels (pyrender computes in float32 and encodes gamma in
float32: a level or two at 8 bits); refshade's vertex colours rasterised by pyrender: at
most 1 level on 99.9 % of interior pixels (8-bit rounding). Mitsuba against the exact
method box-filtered 8 x 8: mean absolute error <= 0.005, SSIM >= 0.999, mean CIEDE2000
<= 0.5 at 256 samples per pixel (see refshade.peers.mitsuba.SPP for why that count).
"""

from pathlib import Path

import pytest

import refshade
from refshade.peers import pyrender

SCENES = Path(__file__).resolve().parents[2] / "scenes"
DIFFUSE = sorted((SCENES / "diffuse").glob("*.toml"))
PYRENDER_SCENES = DIFFUSE + [SCENES / "die.toml", SCENES / "die-colored.toml",
                             SCENES / "opengl" / "directional-sphere.toml",
                             SCENES / "opengl" / "local-viewer.toml"]

needs_pyrender = pytest.mark.skipif(pyrender.unavailable() is not None,
                                    reason=f"{pyrender.unavailable()}")
pytestmark = pytest.mark.peers



def show(rows):
    print("\n" + "\n".join(r.row() for r in rows))


@needs_pyrender
@pytest.mark.parametrize("path", PYRENDER_SCENES, ids=[p.stem for p in PYRENDER_SCENES])
def test_pyrender_implementation_and_rasterisation(path):
    rows = pyrender.PEER.compare(refshade.load_scene(path))
    show(rows)
    verdicts = {r.comparison: r.verdict for r in rows}
    assert verdicts == {"model gap": "gap", "implementation": "pass", "rasterisation": "pass"}
    gap = rows[0].numbers
    assert gap["mean_abs"] > 0 and gap["ssim"] < 1        # the models do differ


@needs_pyrender
@pytest.mark.parametrize("name,reason", [("opengl/spot", "spot"), ("opengl/two-side", "two-sided"),
                                         ("opengl/color-material", "glColorMaterial"),
                                         ("opengl/emission-ambient", "ambient")])
def test_pyrender_says_what_it_cannot_render(name, reason):
    [row] = pyrender.PEER.compare(refshade.load_scene(SCENES / f"{name}.toml"))
    assert row.verdict == "n/a" and reason in row.note
