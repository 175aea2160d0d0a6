"""Cross-check against pyrender: the implementation bounded, the model gap shown.

Bounds: pyrender's own model predicted in NumPy: SSIM >= 0.999 and at most 2 levels on
99 % of interior pixels (pyrender computes in float32 and encodes gamma in float32: a
level or two at 8 bits); refshade's vertex colours rasterised by pyrender: at most 1
level on 99.9 % of interior pixels (8-bit rounding).
"""

from pathlib import Path

import pytest

import refshade
from refshade.peers import pyrender

SCENES = Path(__file__).resolve().parents[2] / "scenes"
PYRENDER_SCENES = sorted((SCENES / "diffuse").glob("*.toml")) + [
    SCENES / "die.toml", SCENES / "die-colored.toml", SCENES / "opengl" / "directional-sphere.toml",
    SCENES / "opengl" / "local-viewer.toml"]

pytestmark = [pytest.mark.peers, pytest.mark.skipif(pyrender.unavailable() is not None,
                                                    reason=f"{pyrender.unavailable()}")]


@pytest.mark.parametrize("path", PYRENDER_SCENES, ids=[p.stem for p in PYRENDER_SCENES])
def test_pyrender_implementation_and_rasterisation(path):
    rows = pyrender.PEER.compare(refshade.load_scene(path))
    print("\n" + "\n".join(r.row() for r in rows))
    verdicts = {r.comparison: r.verdict for r in rows}
    assert verdicts == {"model gap": "gap", "implementation": "pass", "rasterisation": "pass"}
    gap = rows[0].numbers
    assert gap["mean_abs"] > 0 and gap["ssim"] < 1        # the models do differ


@pytest.mark.parametrize("name,reason", [("opengl/spot", "spot"), ("opengl/two-side", "two-sided"),
                                         ("opengl/color-material", "glColorMaterial"),
                                         ("opengl/emission-ambient", "ambient")])
def test_pyrender_says_what_it_cannot_render(name, reason):
    [row] = pyrender.PEER.compare(refshade.load_scene(SCENES / f"{name}.toml"))
    assert row.verdict == "n/a" and reason in row.note
