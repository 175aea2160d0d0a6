"""``refshade check`` on the images engines write: 16-bit PNG, EXR, .npy, sRGB, another size."""

import json
import re

import numpy as np
import pytest

import refshade
from refshade.encoding import srgb_encode
from refshade.image import save_image
from refshade.tools.check import check_image

from helpers import needs, one_error_line, run, small_scene

pytestmark = needs("scipy")


@pytest.fixture
def scene(tmp_path):
    return small_scene(tmp_path)


@needs("png")
def test_a_perfect_16_bit_render_is_compared_in_16_bits(tmp_path, scene):
    image = save_image(refshade.render(scene), tmp_path / "x.png", bits=16)
    verdict = check_image(refshade.load_scene(scene), image)
    # read as 8 bits it would be up to a level off with a bias of -0.3; in 16 bits the
    # difference is exactly zero (the same rounding of the same float64 render)
    assert verdict.passed and verdict.bits == 16
    assert verdict.max_levels == 0.0 and verdict.bias == (0.0, 0.0, 0.0)


@needs("png")
def test_a_16_bit_image_one_8_bit_level_off_reads_as_one_level(tmp_path, scene):
    rendered = refshade.render(scene)
    image = save_image(np.clip(rendered + 1 / 255, 0, 1), tmp_path / "x.png", bits=16)
    verdict = check_image(refshade.load_scene(scene), image, diagnose=False, strict=True)
    assert 0.99 < verdict.max_levels < 1.01        # 1/255 = 257 16-bit steps, to one step


@pytest.mark.parametrize("suffix", [pytest.param(".exr", marks=needs("OpenEXR")), ".npy"])
def test_float_images_are_compared_unrounded(tmp_path, scene, suffix):
    rendered = refshade.render(scene)
    verdict = check_image(refshade.load_scene(scene), save_image(rendered, tmp_path / f"x{suffix}"))
    assert verdict.passed and verdict.bits is None
    assert verdict.max_levels < 255 * 1e-7          # float32 (EXR) rounding at most


def test_a_float_array_is_not_rounded_to_8_bits(scene):
    rendered = refshade.render(scene)
    verdict = check_image(refshade.load_scene(scene), rendered + 0.4 / 255, diagnose=False,
                          strict=True)
    # rounded to 8 bits, 0.4 of a level would vanish on some pixels and become 1 on others
    assert verdict.passed and abs(verdict.bias[0] - 0.4) < 1e-9


def test_an_srgb_encoded_image_passes_with_encoding_srgb_and_fails_without(tmp_path, scene, capsys):
    image = save_image(refshade.render(scene), tmp_path / "engine.png", encoding="srgb")
    rc, out, _ = run(capsys, "check", scene, image, "--encoding", "srgb", "--no-diff")
    assert rc == 0 and out.strip().endswith("PASS")
    rc, out, _ = run(capsys, "check", scene, image, "--no-diff")
    assert rc == 1 and "srgb-encoded" in out        # the diagnosis says what is wrong


def test_the_srgb_comparison_is_in_the_encoded_levels(scene):
    rendered = refshade.render(scene)
    encoded = np.rint(srgb_encode(rendered) * 255).astype(np.uint8)
    verdict = check_image(refshade.load_scene(scene), encoded, encoding="srgb")
    assert verdict.max_levels == 0                  # the same levels an engine writes


def test_size_image_renders_at_the_image_s_size(tmp_path, scene, capsys):
    image = save_image(refshade.render(scene, width=48, height=36), tmp_path / "big.png")
    rc, _, err = run(capsys, "check", scene, image, "--no-diff")
    assert rc == 2 and "--size image" in one_error_line(err)
    rc, out, _ = run(capsys, "check", scene, image, "--size", "image", "--json", "-")
    verdict = json.loads(out)
    assert rc == 0 and verdict["image"]["width"] == 48 and verdict["image"]["height"] == 36


def test_size_wxh_overrides_the_scene(tmp_path, scene, capsys):
    image = save_image(refshade.render(scene, width=40, height=30), tmp_path / "b.png")
    rc, _, _ = run(capsys, "check", scene, image, "--size", "40x30", "--no-diff")
    assert rc == 0


def test_a_broken_exr_is_one_line(tmp_path, scene, capsys):
    (tmp_path / "x.exr").write_bytes(b"not an exr")
    rc, _, err = run(capsys, "check", scene, tmp_path / "x.exr")
    assert rc == 2 and "x.exr: not a readable image" in one_error_line(err)


# -- render's formats ---------------------------------------------------------------------

@needs("png", "OpenEXR")
@pytest.mark.parametrize("suffix, bits", [(".png", 8), (".png", 16), (".exr", None), (".npy", None)])
def test_render_writes_each_format_and_check_reads_it_back(tmp_path, scene, capsys, suffix, bits):
    out = tmp_path / f"die{suffix}"
    flags = ["--bits", str(bits)] if bits else []
    rc, _, _ = run(capsys, "render", scene, "-o", out, *flags, "--aov", "depth,normal,terms", "-q")
    assert rc == 0
    for name in ("depth", "normal", "emission", "ambient", "diffuse", "specular"):
        assert (tmp_path / f"die.{name}{suffix}").is_file()
    rc, out_text, _ = run(capsys, "check", scene, out, "--json", "-")
    assert rc == 0 and json.loads(out_text)["image"]["precision"] == (f"{bits}-bit" if bits else "float")


def test_terms_sum_to_the_image(tmp_path, scene, capsys):
    # every term is linear in the material and the scene's colours stay below 1: no clipping
    run(capsys, "render", scene, "-o", tmp_path / "s.npy", "--aov", "terms", "-q")
    background = np.asarray(refshade.load_scene(scene).image.background)
    image = np.load(tmp_path / "s.npy")
    terms = sum(np.load(tmp_path / f"s.{t}.npy") - background
                for t in ("emission", "ambient", "diffuse", "specular"))
    covered = np.any(image != background, axis=-1)
    assert np.abs(terms + background - image)[covered].max() < 1e-9


def test_a_shift_along_the_edges_alone_is_no_bias():
    """The die at 48 x 36 is mostly edges (pip outlines, creases): an image two levels
    brighter on every pixel near a jump, and exact elsewhere, is within the tolerance
    everywhere and has no failing region; its mean over the whole object is shifted by
    more than the bound, over the pixels away from the jumps not at all (issue 25, item 2)."""
    from pathlib import Path

    from refshade.image import silhouette_band
    from refshade.verify.judge import BIAS_LEVELS, jumps

    path = Path(__file__).resolve().parents[2] / "scenes" / "check" / "die.toml"
    scene = refshade._pipeline.with_overrides(refshade.load_scene(path), width=48, height=36)
    rendered = refshade.render_detailed(scene, margins=False)
    ours = refshade.to_8bit(rendered.image)
    near_jumps = jumps(ours)
    theirs = np.clip(ours.astype(int) + 2 * near_jumps[..., None], 0, 255).astype(np.uint8)
    obj = (rendered.coverage > 0) & ~silhouette_band(rendered.coverage)
    whole_object = (theirs.astype(float) - ours)[obj].mean(axis=0)
    assert whole_object.min() > BIAS_LEVELS            # what the bound would have read before
    verdict = check_image(scene, theirs)
    assert verdict.passed, verdict.reasons
    assert verdict.bias == (0.0, 0.0, 0.0)
    # the same shift away from the edges fails, as before
    shifted = np.clip(ours.astype(int) + 1 * ~near_jumps[..., None], 0, 255).astype(np.uint8)
    assert not check_image(scene, shifted, diagnose=False).passed


def test_every_mistake_has_a_kind_and_the_json_and_the_docs_say_it(tmp_path):
    """Issue 25, item 4: each catalogue entry is lighting, shading, rasterisation or encoding
    (or the one hint, which is a setting, not a mistake)."""
    from pathlib import Path

    from refshade.verify.catalogue import KINDS, MISTAKES

    assert set(KINDS) == set(MISTAKES)
    assert set(KINDS.values()) == {"lighting", "shading", "rasterisation", "encoding", "model",
                                   "hint"}
    docs = (Path(__file__).resolve().parents[2] / "docs" / "check.md").read_text()
    for mistake in MISTAKES:
        assert f"| `{mistake}` | {KINDS[mistake]} |" in docs, mistake
    # the docs' table of entries is the catalogue's, in its order: none missing, none stale
    listed = re.findall(r"^\| `([a-z0-9.+-]+)` \| (?:lighting|shading|rasterisation|encoding|"
                        r"model|hint) \|", docs, flags=re.M)
    assert listed == list(MISTAKES)
    scene = refshade.load_scene(small_scene(tmp_path))
    verdict = check_image(scene, srgb_encode(refshade.render(scene)))
    first = verdict.as_json()["diagnosis"][0]
    assert (first["id"], first["kind"], first["cause"]) == ("srgb-encoded", "encoding", True)
    # same_image, where another entry draws the same image in this small scene (gamma 2.2)
    assert set(first) - {"same_image"} == {"id", "kind", "explained", "cause", "description"}
    assert "cause (encoding): srgb-encoded explains" in verdict.report()
