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


@pytest.fixture(scope="module")
def small_failing(die):
    """A 64 x 48 render with a 9-level block wrong: the scene size of a unit test."""
    from refshade._pipeline import with_overrides

    small = with_overrides(die, width=64, height=48)
    image = refshade.to_8bit(refshade.render(small)).astype(int)
    image[15:30, 20:40] += 9
    return check_image(small, np.clip(image, 0, 255).astype(np.uint8))


def _overlap(a, b):
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@pytest.mark.parametrize("name", ["small_failing", "three_levels_off"])
def test_no_label_overlaps_another_or_leaves_the_sheet(request, name):
    from refshade.tools.sheet import _compose

    canvas = _compose(request.getfixturevalue(name))
    width, height = canvas.image.size
    boxes = [box for _, box in canvas.boxes]
    assert len(boxes) >= 8                   # title, panel labels, bar ticks, caption
    for i, a in enumerate(boxes):
        assert a[0] >= 0 and a[1] >= 0 and a[2] <= width and a[3] <= height, canvas.boxes[i]
        for j in range(i + 1, len(boxes)):
            assert not _overlap(a, boxes[j]), (canvas.boxes[i], canvas.boxes[j])


def test_a_small_scene_is_magnified_by_a_whole_factor(small_failing):
    from refshade.tools.sheet import MIN_PANEL, _compose

    canvas = _compose(small_failing)
    sheet = np.asarray(canvas.image)
    assert sheet.shape[1] >= 3 * MIN_PANEL                # three panels of at least 256 px
    assert any(text.endswith("(x4)") for text, _ in canvas.boxes)
    # nearest neighbour: the reference panel is each pixel repeated 4 x 4, exactly
    label_bottom = max(box[3] for text, box in canvas.boxes if text.startswith("refshade"))
    rows = np.flatnonzero((sheet[label_bottom:, :MIN_PANEL] != 255).any(axis=(1, 2)))
    panel = sheet[label_bottom + rows[0]:label_bottom + rows[0] + 4 * 48, :4 * 64]
    np.testing.assert_array_equal(panel, np.repeat(np.repeat(small_failing.reference, 4, 0), 4, 1))


def test_the_numbers_say_which_pixels_they_count(small_failing):
    from refshade.tools.sheet import _compose

    text = " ".join(t for t, _ in _compose(small_failing).boxes)
    assert "over the judged pixels" in text and "over the object" in text and "anywhere" in text
    assert "colour scale +-9 = the 99th percentile of the failing judged pixels" in text
    assert f"{small_failing.max_text} over the object" in text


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
