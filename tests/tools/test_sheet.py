"""The difference sheet people read, and the inputs ``check`` refuses or resolves (issue 27)."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import refshade
from refshade.tools.check import check_image
from refshade.tools.sheet import colour_scale, difference_sheet

from helpers import needs, one_error_line, run

SCENES = Path(__file__).resolve().parents[2] / "scenes"


@pytest.fixture(scope="module")
def die():
    return refshade.load_scene(SCENES / "check" / "die.toml")


@pytest.fixture(scope="module")
def three_levels_off(die):
    """A 3-level failure inside the object (a renderer's typical small bug), 8-bit."""
    image = refshade.to_8bit(refshade.render(die)).astype(int)
    image[40:80, 60:110] += 3
    return check_image(die, np.clip(image, 0, 255).astype(np.uint8))


def test_the_colour_scale_ends_near_the_deciding_difference(three_levels_off):
    verdict = three_levels_off
    assert not verdict.passed
    deciding = np.abs(verdict.difference).max(axis=-1)[verdict.failing & verdict.smooth].max()
    top = colour_scale(verdict)
    # within 2x of the difference that decided the verdict (not the +-240 of a silhouette)
    assert deciding / 2 <= top <= 2 * deciding


def test_the_sheet_shows_every_panel_at_full_resolution(three_levels_off):
    sheet = difference_sheet(three_levels_off)
    h, w = three_levels_off.difference.shape[:2]
    # at least three panels (refshade, yours, difference) side by side at 1:1, and labels
    assert sheet.shape[0] >= h and sheet.shape[1] >= 3 * w
    # the failing pixels are outlined in black on the difference panel
    assert (sheet == 0).all(axis=-1).sum() >= three_levels_off.failing.sum() // 4


@needs("flip_evaluator")
def test_flip_is_a_number_in_the_json_and_a_panel(tmp_path, die, three_levels_off, capsys):
    image = tmp_path / "x.png"
    refshade.save_image(three_levels_off.actual, image)
    rc, _, _ = run(capsys, "check", SCENES / "check" / "die.toml", image, "--json",
                   tmp_path / "v.json", "--no-diff")
    data = json.loads((tmp_path / "v.json").read_text())
    assert rc == 1 and 0.0 < data["flip"] < 0.1
    assert check_image(die, refshade.to_8bit(refshade.render(die))).flip()[1] == 0.0


def test_a_jpeg_is_refused_in_one_line(tmp_path, die, capsys):
    Image.fromarray(refshade.to_8bit(refshade.render(die))).save(tmp_path / "x.jpg", quality=95)
    rc, out, err = run(capsys, "check", SCENES / "check" / "die.toml", tmp_path / "x.jpg")
    assert rc == 2 and out == "" and "x.jpg: a JPEG" in one_error_line(err)


def _transparent(tmp_path, die):
    rendered = refshade.render_detailed(die)
    levels = refshade.to_8bit(rendered.image)
    alpha = np.where(rendered.coverage > 0, 255, 0).astype(np.uint8)
    rgba = np.dstack([np.where(alpha[..., None] > 0, levels, 0), alpha])
    Image.fromarray(rgba, "RGBA").save(tmp_path / "rgba.png")
    return tmp_path / "rgba.png"


def test_a_transparent_background_is_composited_with_a_note(tmp_path, die, capsys):
    path = _transparent(tmp_path, die)
    rc, out, _ = run(capsys, "check", SCENES / "check" / "die.toml", path, "--no-diff")
    assert rc == 0 and "note: alpha composited over the scene's clear colour" in out
    rc, out, _ = run(capsys, "check", SCENES / "check" / "die.toml", path, "--no-diff",
                     "--alpha", "ignore")
    assert rc == 1 and "note: alpha ignored" in out and "background differs" in out
    rc, _, err = run(capsys, "check", SCENES / "check" / "die.toml", path, "--alpha", "refuse")
    assert rc == 2 and "transparent" in one_error_line(err)


def test_no_diagnosis_says_it_was_skipped(die):
    image = refshade.to_8bit(np.clip(refshade.render(die) * 0.8, 0, 1))
    report = check_image(die, image, diagnose=False).report()
    assert "diagnosis skipped" in report and "no known mistake" not in report


def test_the_term_split_is_left_out_beside_a_cause(die):
    import dataclasses

    scene = dataclasses.replace(die, light_model=dataclasses.replace(
        die.light_model, ambient=(0.0, 0.0, 0.0, 1.0)))
    without_ambient = refshade.to_8bit(refshade.render(scene))
    verdict = check_image(die, without_ambient)
    assert verdict.causes and verdict.causes[0].id == "ambient-missing"
    assert verdict.term_words() == [] and "by terms" not in verdict.report()
