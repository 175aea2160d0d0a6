"""Issue 34, item 8: the verdict's words agree with its numbers.

A near entry that explains (nearly) all of the difference but is not the cause says why;
"no known mistake explains it" is always followed by the nearest entries or by "nothing in
the catalogue comes near"; a background failure names the pixels that differ, not the most
common colours (which a small block leaves unchanged)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from user_shader import shade_like_a_user, to_levels

import refshade
from refshade.tools.check import check_image
from refshade.tools.words import failure_text, share_text
from refshade.verify.verdict import Explanation


@pytest.fixture(scope="module")
def die():
    return refshade.scene_from_dict({
        "image": {"width": 160, "height": 120, "background": [0.1, 0.1, 0.14]},
        "camera": {"eye": [3.0, 2.5, 4.0]},
        "lights": [{"position": [2.0, 4.0, 3.0, 1.0]}],
        "light_model": {"ambient": [0.3, 0.3, 0.3, 1.0]},
        "objects": [{"shape": "die"}]})


@pytest.mark.parametrize("explained, text", [(1.0, "100"), (0.9996, "99.9+"), (0.996, "99.6"),
                                             (0.95, "95"), (0.0, "0")])
def test_a_share_is_never_rounded_up_to_the_whole(explained, text):
    assert share_text(Explanation("ambient-missing", explained, "")) == text


def test_a_block_on_the_background_is_named_by_its_pixels(die):
    """A 20 x 20 block 6 levels brighter on the background: the most common colour is still
    the scene's, so the words name the 400 pixels, their box and the largest difference."""
    image = to_levels(shade_like_a_user(die)).astype(np.int64)
    image[2:22, 4:24] += 6
    verdict = check_image(die, np.clip(image, 0, 255).astype(np.uint8))
    assert not verdict.passed
    line = next(x for x in verdict.report().splitlines() if x.startswith("background differs"))
    assert "400 pixels off by more than 2 levels in x 4..23, y 2..21, largest 6 levels" in line
    off = json.loads(json.dumps(verdict.as_json()))["background"]["off"]
    assert (off["pixels"], off["x0"], off["y1"], off["max_levels"]) == (400, 4, 21, 6.0)


def test_no_known_mistake_is_always_followed_by_what_comes_near(die):
    """A block on the object no entry draws: the nearest entries, or the sentence that
    nothing comes near; never the sentence alone."""
    image = to_levels(shade_like_a_user(die)).astype(np.int64)
    covered = refshade.render_detailed(die, margins=False).coverage == 1
    ys, xs = np.nonzero(covered)
    y, x = int(np.median(ys)), int(np.median(xs))
    image[y - 10:y + 10, x - 10:x + 10] += 6
    verdict = check_image(die, np.clip(image, 0, 255).astype(np.uint8))
    lines = verdict.diagnosis_lines()
    assert not verdict.passed and not verdict.causes
    assert lines[0].startswith("no known mistake explains it")
    assert len(lines) > 1 or lines[0].endswith("nothing in the catalogue comes near"), lines


def _ambient_missing_with_a_block(die, half, levels):
    image = to_levels(shade_like_a_user(die, "ambient-missing")).astype(np.int64)
    covered = refshade.render_detailed(die, margins=False).coverage == 1
    ys, xs = np.nonzero(covered)
    y, x = int(np.median(ys)), int(np.median(xs))
    image[y - half:y + half, x - half:x + half] += levels
    return check_image(die, np.clip(image, 0, 255).astype(np.uint8))


def test_a_near_entry_that_is_not_the_cause_says_what_still_fails(die):
    """The ambient term missing, and on top a 16 x 16 block 40 levels off: the entry removes
    most of the squared difference (less than 90 %) but a region still fails against its
    image, and the words say so beside its share."""
    verdict = _ambient_missing_with_a_block(die, 8, 40)
    entry = next(e for e in verdict.diagnosis if e.id == "ambient-missing")
    assert 0.5 < entry.explained < 0.9 and not entry.cause and entry.remains
    line = next(x for x in verdict.diagnosis_lines() if "ambient-missing" in x)
    assert f"explains {share_text(entry)} %" in line
    assert "against its image the image still fails: " + failure_text(entry.remains) in line


def test_an_entry_that_explains_most_is_the_cause_of_its_part(die):
    """An 8 x 8 block 20 levels off instead: the entry removes over 90 %, and is named the
    cause of that part, the rest said to fail too (issue 34, item 3)."""
    verdict = _ambient_missing_with_a_block(die, 4, 20)
    first = verdict.causes[0]
    assert first.id == "ambient-missing" and first.partial and first.explained > 0.9
    line = next(x for x in verdict.diagnosis_lines() if "ambient-missing" in x)
    assert line.startswith("cause (lighting): ambient-missing explains")
    assert "the rest fails too: " + failure_text(first.remains) in line
