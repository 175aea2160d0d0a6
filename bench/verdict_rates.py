"""False fails and false passes of ``refshade check`` over the catalogue (issue 25).

    .venv/bin/python bench/verdict_rates.py [--quick] [--csv reports/verdict-rates.csv]
                                            [--size 640x480] [--whole]

Conformant renders: every catalogue scene (check, opengl, stiff, diffuse, povray) that the
test suite's independent model rasteriser (``tests/model_raster.py``) can draw, in its own
method and as GL_FLAT, under each freedom OpenGL 2.1 leaves open (4 sub-pixel bits rounded
or truncated, the mirrored tie rule, screen-linear interpolation, all together), and
supersampled on a rotated pattern. Each is judged against the conformance envelope and,
as the verdict did before issue 25, against refshade's one render (``--strict``).

Mistaken renders: every mistake the tests' hand-written shader (``tests/user_shader.py``)
makes, on the four check scenes, where it shows (0.5 % of the object's pixels off by 6
levels or more). Counted: passes (false passes), a cause other than the mistake, no cause;
"before" is the first entry by share alone (the rule before issue 25), "after" the cause.

Issue 34: lighting mistakes drawn by the model rasteriser truncating window coordinates to
half pixels (a deviation no entry draws: the lighting mistake must be named as the cause
of its part); the model truncating to whole pixels, alone and with the viewport half a
pixel short, and a span walker stepping colour in whole levels, alone, with truncated
window coordinates and with the ambient left out (the rasterisers people write); and each
check scene asked in Gouraud drawn per pixel (an engine's convention). A cause that draws
the same image in the scene as the mistake counts as it.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from model_raster import ROTATED, model_render  # noqa: E402
from user_shader import shade_like_a_user, to_levels  # noqa: E402

import refshade  # noqa: E402
from refshade._pipeline import with_overrides  # noqa: E402
from refshade.tools.check import check_image as _check_image  # noqa: E402
from refshade.verify.catalogue import MISTAKES  # noqa: E402

FREEDOMS = {
    "exact": {}, "4-bit-nearest": {"bits": 4}, "4-bit-truncated": {"bits": 4, "rounding": "floor"},
    "mirrored-ties": {"tie": "left-up"}, "screen-linear": {"linear": True},
    "all-together": {"bits": 4, "rounding": "floor", "tie": "left-up", "linear": True},
    "depth-16-bit": {"depth_bits": 16},
}
FOLDERS = ("check", "opengl", "stiff", "diffuse", "povray")
CHECK_SCENES = ("die", "sphere-two-lights", "spot-card", "backlit")
GOURAUD_SCENES = ("diffuse/sphere-point", "opengl/directional-sphere",
                  "opengl/positional-attenuation", "check/spot-card")
"""Scenes lit per vertex at 320 x 240, one sample per pixel: the span walkers' cases."""


VERDICTS: list[dict] = []
"""Every verdict of the run (``--json``): what a refactoring must leave as it is."""


def _rounded(value):
    if isinstance(value, float):
        return round(value, 4)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def check_image(scene, image, **options):
    """:func:`refshade.tools.check.check_image`, each verdict kept for ``--json``."""
    verdict = _check_image(scene, image, **options)
    VERDICTS.append({"scene": scene.name, "options": sorted(options), "json": _rounded(
        verdict.as_json()), "report": verdict.report()})
    return verdict


def named(verdict, mistake: str) -> str:
    """The first cause's id, ``mistake`` where the first cause draws the same image in the
    scene as ``mistake`` does (reported beside it), "-" for none."""
    if not verdict.causes:
        return "-"
    first = verdict.causes[0]
    return mistake if mistake in first.same_image else first.id


def _ambient_missing(data):
    import dataclasses

    return dataclasses.replace(data, global_ambient=np.zeros(3), lights=[
        dataclasses.replace(light, ambient=np.zeros(3)) for light in data.lights])


def _specular_from_diffuse(data):
    import dataclasses

    return dataclasses.replace(data, lights=[dataclasses.replace(light, specular=light.diffuse)
                                             for light in data.lights])


LIGHTING_CHANGES = {"ambient-missing": _ambient_missing,
                    "specular-from-diffuse": _specular_from_diffuse}
"""Lighting mistakes written here as changes of the inputs the model rasteriser is given."""


def conformant_cases(quick: bool):
    for folder in FOLDERS:
        for path in sorted((ROOT / "scenes" / folder).glob("*.toml")):
            scene = refshade.load_scene(path)
            if scene.shading.method == "exact" or scene.shading.color_mode != "rgba":
                continue
            variants = {"own": scene}
            if scene.shading.method != "flat" and not quick:
                variants["gl-flat"] = with_overrides(scene, method="flat", flat="provoking")
            for label, variant in variants.items():
                for freedom, options in FREEDOMS.items():
                    yield f"{folder}/{path.stem}", label, freedom, variant, options
            if not quick:
                yield (f"{folder}/{path.stem}", "supersampled-2", "rotated-pattern",
                       with_overrides(scene, supersample=2),
                       {"pattern": ROTATED, "bits": 4, "tie": "left-up", "linear": True})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="own method, no supersampling")
    parser.add_argument("--csv", type=Path, help="write each case's row here")
    parser.add_argument("--json", type=Path, help="write every verdict's JSON and words here "
                        "(shares to 4 decimals): to compare before and after a change")
    parser.add_argument("--size", help="WxH: the check scenes at this size, the conformant set "
                        "left out (at 640x480 a clearly failing image is judged on tiles)")
    parser.add_argument("--whole", action="store_true", help="judge every image whole, never "
                        "on tiles (refshade.verify.tiles): to compare the two")
    args = parser.parse_args()
    if args.whole:
        import refshade.tools.check as check_module

        check_module.on_tiles = lambda *arguments, **options: None

    def load_check(path):
        scene = refshade.load_scene(path)
        if args.size:
            width, height = (int(v) for v in args.size.lower().split("x"))
            scene = with_overrides(scene, width=width, height=height)
        return scene

    rows = []
    start = time.perf_counter()
    counts: Counter[str] = Counter()
    for name, label, freedom, scene, options in [] if args.size else conformant_cases(args.quick):
        try:
            image = refshade.to_8bit(model_render(scene, **options))
        except AssertionError:            # a vertex behind the eye: the model draws none
            continue
        envelope = check_image(scene, image, diagnose=False)
        strict = check_image(scene, image, diagnose=False, strict=True)
        counts["conformant"] += 1
        counts["false fail, envelope"] += not envelope.passed
        counts["false fail, strict (before)"] += not strict.passed
        rows.append({"set": "conformant", "scene": name, "variant": label, "case": freedom,
                     "envelope": "PASS" if envelope.passed else "FAIL",
                     "strict": "PASS" if strict.passed else "FAIL", "cause": "", "first": ""})
    for name in CHECK_SCENES:
        scene = load_check(ROOT / "scenes" / "check" / f"{name}.toml")
        correct = to_levels(shade_like_a_user(scene)).astype(int)
        for mistake in MISTAKES:
            srgb = mistake.endswith("as-srgb")
            wrong = to_levels(shade_like_a_user(scene, mistake))
            if srgb:
                from refshade.encoding import srgb_encode
                reference = to_levels(srgb_encode(shade_like_a_user(scene))).astype(int)
            else:
                reference = correct
            covered = int((refshade.render_detailed(scene, margins=False).coverage > 0).sum())
            visible = int((np.abs(wrong.astype(int) - reference).max(axis=-1) >= 6).sum())
            if visible < 0.005 * covered:
                continue
            verdict = check_image(scene, wrong, encoding="srgb" if srgb else "linear")
            first = max(verdict.diagnosis, key=lambda e: e.explained).id if verdict.diagnosis else "-"
            cause = named(verdict, mistake)
            counts["mistaken"] += 1
            counts["false pass"] += verdict.passed
            counts["first entry wrong (before)"] += first != mistake
            counts["cause wrong or missing (after)"] += cause != mistake
            rows.append({"set": "mistaken", "scene": f"check/{name}", "variant": "user shader",
                         "case": mistake, "envelope": "PASS" if verdict.passed else "FAIL",
                         "strict": "", "cause": cause, "first": first})
    for name in CHECK_SCENES:                # issue 34: the rest fails on its own account
        scene = load_check(ROOT / "scenes" / "check" / f"{name}.toml")
        # a half-pixel grid, cut (1 sub-pixel bit, truncated): a deviation no entry draws
        truncated = refshade.to_8bit(model_render(scene, bits=1, rounding="floor")).astype(int)
        covered = int((refshade.render_detailed(scene, margins=False).coverage > 0).sum())
        for mistake, change in LIGHTING_CHANGES.items():
            image = refshade.to_8bit(model_render(scene, bits=1, rounding="floor", change=change))
            if (np.abs(image.astype(int) - truncated).max(axis=-1) >= 6).sum() < 0.005 * covered:
                continue                                        # the mistake does not show
            verdict = check_image(scene, image)
            cause = named(verdict, mistake)
            counts["lighting + truncating rasteriser"] += 1
            counts["false pass (remainder)"] += verdict.passed
            counts["cause of its part wrong or missing"] += cause != mistake
            rows.append({"set": "remainder", "scene": f"check/{name}",
                         "variant": "model, truncated to half pixels", "case": mistake,
                         "envelope": "PASS" if verdict.passed else "FAIL", "strict": "",
                         "cause": cause, "first": ""})
        w, h = scene.image.width, scene.image.height
        for case, options, expected in (
                ("truncated", {}, "truncated-to-pixels"),
                ("truncated, viewport short", {"viewport": ((w - 0.5) / w, (h - 0.5) / h)},
                 "truncated-to-pixels+viewport-off-by-half")):
            verdict = check_image(scene, refshade.to_8bit(model_render(
                scene, bits=0, rounding="floor", **options)))
            cause = named(verdict, expected)
            if cause != expected and verdict.causes and set(verdict.causes[0].parts) == set(
                    expected.split("+")):
                cause = expected                               # the pair in the other order
            counts["rasterisers people write"] += 1
            counts["cause wrong or missing (rasterisers)"] += cause != expected
            rows.append({"set": "rasteriser", "scene": f"check/{name}", "variant": case,
                         "case": expected, "envelope": "PASS" if verdict.passed else "FAIL",
                         "strict": "", "cause": cause, "first": ""})
        gouraud = with_overrides(scene, method="gouraud")      # an engine that lights per pixel
        verdict = check_image(gouraud, to_levels(shade_like_a_user(gouraud)))
        cause = named(verdict, "per-pixel-lighting")
        counts["per-pixel where Gouraud is asked"] += 1
        counts["cause wrong or missing (conventions)"] += cause != "per-pixel-lighting"
        rows.append({"set": "convention", "scene": f"check/{name}", "variant": "gouraud",
                     "case": "per-pixel-lighting", "envelope": "PASS" if verdict.passed else "FAIL",
                     "strict": "", "cause": cause, "first": ""})
    for name in GOURAUD_SCENES:
        scene = with_overrides(load_check(ROOT / "scenes" / f"{name}.toml"), method="gouraud",
                               supersample=1, **({} if args.size else {"width": 320, "height": 240}))
        for case, options, expected in (
                ("stepped in whole levels", {"span_bits": 0}, "fixed-point-spans"),
                ("stepped, truncated", {"span_bits": 0, "bits": 0, "rounding": "floor"},
                 "fixed-point-spans+truncated-to-pixels"),
                ("stepped, ambient missing", {"span_bits": 0, "change": _ambient_missing},
                 "ambient-missing+fixed-point-spans")):
            verdict = check_image(scene, refshade.to_8bit(model_render(scene, **options)))
            cause = named(verdict, expected)
            if cause != expected and verdict.causes and set(verdict.causes[0].parts) == set(
                    expected.split("+")):
                cause = expected
            counts["rasterisers people write"] += 1
            counts["cause wrong or missing (rasterisers)"] += cause != expected
            rows.append({"set": "rasteriser", "scene": name, "variant": case,
                         "case": expected, "envelope": "PASS" if verdict.passed else "FAIL",
                         "strict": "", "cause": cause, "first": ""})
    print(f"{'count':<34} value")
    for key in ("conformant", "false fail, envelope", "false fail, strict (before)", "mistaken",
                "false pass", "first entry wrong (before)", "cause wrong or missing (after)",
                "lighting + truncating rasteriser", "false pass (remainder)",
                "cause of its part wrong or missing", "rasterisers people write",
                "cause wrong or missing (rasterisers)", "per-pixel where Gouraud is asked",
                "cause wrong or missing (conventions)"):
        print(f"{key:<34} {counts[key]}")
    print(f"({time.perf_counter() - start:.0f} s)")
    for row in rows:
        if (row["set"] == "conformant" and row["envelope"] == "FAIL") or (
                row["set"] != "conformant" and row["cause"] != row["case"]):
            print("  ", row)
    if args.json:
        import json

        args.json.write_text("\n".join(json.dumps(v, sort_keys=True) for v in VERDICTS) + "\n")
    if args.csv:
        with args.csv.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
