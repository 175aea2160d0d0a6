"""The check as public API: ``refshade.check_image(scene, image, **options)`` (docs/api.md)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import refshade

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "check" / "sphere-two-lights.toml"


def test_a_scene_path_and_its_own_render_pass_and_a_brighter_image_is_diagnosed():
    ours = refshade.render(SCENE)
    assert refshade.check_image(SCENE, ours).passed
    assert refshade.check_image(str(SCENE), refshade.to_8bit(ours)).passed
    verdict = refshade.check_image(refshade.load_scene(SCENE), np.clip(ours * 1.25, 0.0, 1.0))
    assert not verdict.passed and verdict.diagnosis
    assert verdict.as_json()["passed"] is False
    quiet = refshade.check_image(SCENE, np.clip(ours * 1.25, 0.0, 1.0), diagnose=False)
    assert not quiet.passed and not quiet.diagnosis


def test_render_overrides_draw_the_scene_as_the_flag_would():
    """An image lit per face passes against the scene drawn flat, not against its own method."""
    flat = refshade.render(SCENE, method="flat")
    assert refshade.check_image(SCENE, flat, method="flat").passed
    assert not refshade.check_image(SCENE, flat, diagnose=False).passed


@pytest.mark.parametrize("options, named", [
    ({"tolerence": 3}, "tolerence: unknown option (did you mean 'tolerance'?)"),
    ({"encoding": "gamma"}, "encoding: must be one of linear, srgb"),
    ({"share": 2.0}, "share:"),
    ({"method": "raytrace"}, "method:"),
    ({"diagnose": "yes"}, "diagnose: must be true or false"),
])
def test_a_bad_option_is_one_error_naming_it(options, named):
    with pytest.raises(refshade.SceneError) as caught:
        refshade.check_image(SCENE, np.zeros((4, 4, 3)), **options)
    assert str(caught.value).startswith("check_image: ") and named in str(caught.value)


def test_import_refshade_does_not_load_the_check():
    """The check is loaded on first use: a plain render imports none of the tools."""
    code = ("import sys, refshade; print(any(m.startswith('refshade.tools') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_lit_vertices_are_judged_from_a_file(tmp_path):
    """refshade's own lit vertices pass; with every colour 20 % darker they fail."""
    from refshade.tools.export import lit_vertices

    scene = refshade.load_scene(SCENE)
    colours = lit_vertices(scene)[:, 0]
    np.save(tmp_path / "ours.npy", colours)
    np.save(tmp_path / "dark.npy", colours * 0.8)
    assert refshade.check_vertices(SCENE, tmp_path / "ours.npy").passed
    verdict = refshade.check_vertices(SCENE, tmp_path / "dark.npy")
    assert not verdict.passed and "FAIL" in verdict.report()
    with pytest.raises(refshade.SceneError, match="check_vertices: share:"):
        refshade.check_vertices(SCENE, tmp_path / "ours.npy", share=3.0)


def test_only_a_failing_check_starts_the_compiled_engine():
    """Without the ahead-of-time build: a passing check is one render and a comparison,
    drawn by ``auto``'s own choice; a failing one (the envelope and the diagnosis: tens of
    passes) starts numba. In a fresh process, as a command-line check runs."""
    pytest.importorskip("numba")
    code = """
import numpy as np, refshade
from refshade.engines import lifecycle
from refshade.tools.check import check_image
lifecycle.auto_start(False)
scene = refshade.builtin_scene("die")
image = refshade.render(scene, width=160, height=120)
from refshade._pipeline import with_overrides
scene = with_overrides(scene, width=160, height=120)
assert check_image(scene, image).passed
print(lifecycle.started())
assert not check_image(scene, np.clip(image * 1.2, 0, 1)).passed
print(lifecycle.started())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "REFSHADE_KERNELS": "jit"})
    assert out.stdout.split() == ["False", "True"], out.stderr


def test_the_guess_that_starts_the_engine_early_tells_a_wrong_die_from_a_right_one():
    """The thumbnail guess (it only decides when numba starts) is false for refshade's own
    die, stored in 8 bits, and true for the die 10 % too bright or with its ambient gone
    (a twentieth of the inside off by more than 6 levels)."""
    from refshade.tools.check import _likely_failing

    die = refshade.builtin_scene("die")
    ours = refshade.render(die)
    assert not _likely_failing(die, np.rint(ours * 255) / 255, "linear", 8)
    assert _likely_failing(die, np.clip(ours * 1.1, 0, 1), "linear", 8)
    assert _likely_failing(die, np.clip(ours - 0.05, 0, 1), "linear", 8)
