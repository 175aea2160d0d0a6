"""``refshade check``: is somebody else's rendering of a scene right, and if not, why?

The other image (a PNG from a shader, an engine, a GL port) is compared with refshade's
render of the same scene, in levels of 255, over the object's pixels and the background
apart, leaving out the pixels within one pixel of an outline (where rasterisers
legitimately sample silhouettes differently). The object passes by the three rules of
:mod:`refshade.verify.judge` (the share within the tolerance away from jumps, no region
that survives erosion, the bias), against the conformance envelope where refshade's own
render is not enough (:mod:`refshade.verify.envelope`).

Each bound is measured (``tests/tools/test_verdict.py``): renders sampled differently
(one sample against 2 x 2 or 4 x 4 supersampling, float32 arithmetic, truncation instead
of rounding, another interpolation order, Mesa's own images) pass, and every classic
mistake that shows in a scene fails. A failure is then diagnosed
(:mod:`refshade.verify.diagnose`): the catalogue's mistakes ranked by how much of the
difference each explains, and the least-squares split onto the terms.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._pipeline import Rendered, Sampled, sample, with_overrides
from .._progress import part
from ..encoding import Encoding, decode, encode
from ..engines.lifecycle import ready, start_compiled_engine
from ..image import (
    erode_square,
    read_alpha,
    read_image,
    silhouette_band,
    to_8bit,
)
from ..scene import Scene
from ..verify import verdict as verdict_records
from ..verify.envelope import Envelope, envelope, stored
from ..verify.judge import (
    DEFAULT_SHARE,
    DEFAULT_TOLERANCE,
    Suspect,
    judge,
    jumps,
)
from ..verify.tiles import OnTiles, on_tiles
from ..verify.verdict import BackgroundFailure, BackgroundOff, Failure, most_common
from . import words
from .options import ALPHA_CHOICES, AlphaMode
from .options import CheckError as CheckError  # re-exported: the check's error, as before


@dataclass(frozen=True)
class Verdict(verdict_records.Verdict):
    """The verdict (:class:`refshade.verify.verdict.Verdict`'s records) with its words
    (:mod:`refshade.tools.words`): ``reasons``, :meth:`report`, :meth:`as_json`, and NVIDIA's
    FLIP on request."""

    @property
    def reasons(self) -> list[str]:
        """Each rule the image breaks, in words (``failures``, typed)."""
        return words.reasons(self)

    @property
    def max_text(self) -> str:
        return words.max_text(self)

    def report(self) -> str:
        return words.report(self)

    def diagnosis_lines(self) -> list[str]:
        return words.diagnosis_lines(self)

    def term_words(self) -> list[str]:
        return words.term_words(self)

    def as_json(self) -> dict[str, Any]:
        """The verdict for machines; the schema is in ``docs/check.md``."""
        computed = self.__dict__.get("_flip")
        return words.as_json(self, None if computed is None else computed[1])

    def flip(self) -> tuple[np.ndarray, float] | None:
        """NVIDIA's FLIP (LDR) between refshade's image and the image as displayed: the
        error map as magma colours (H, W, 3) uint8 and the mean error; None without the
        ``flip-evaluator`` package. Computed once, on request: the verdict does not use it."""
        computed = self.__dict__.get("_flip")
        if computed is None:
            try:
                import flip_evaluator
            except ImportError:
                return None
            error, mean, _ = flip_evaluator.evaluate(
                self.reference.astype(np.float32) / 255.0, self.actual.astype(np.float32) / 255.0,
                "LDR", applyMagma=True)
            computed = (np.rint(np.clip(error, 0.0, 1.0) * 255.0).astype(np.uint8), float(mean))
            self.__dict__["_flip"] = computed        # a cache beside the frozen fields
        return computed


@dataclass
class OtherImage:
    """The image under test as stored: values in [0, 1] in its encoding, and its precision."""

    values: np.ndarray            # (H, W, 3) float64
    bits: int | None              # 8 or 16 for integer levels, None for floats
    name: str                     # the path, or "image" for an array
    alpha: np.ndarray | None = None   # (H, W) in [0, 1] where the image has transparency

    @property
    def size(self) -> tuple[int, int]:
        return self.values.shape[1], self.values.shape[0]


JPEG_SIGNATURE = b"\xff\xd8\xff"


FAILING_BYTES_PER_PIXEL = 450
FAILING_BYTES_PER_SAMPLE = 200
"""What a failing check holds beyond its own render: the conformance envelope's renders and
the diagnosis's mistaken images (traced by tracemalloc on the die at 640 x 480, 1 to 3
samples a side: 582, 1198 and 1975 bytes a pixel with the envelope; 534, 917 and 1412 with
``strict``), rounded up."""


THUMBNAIL = 4
"""The guess of :func:`_likely_failing` is drawn at 1 / THUMBNAIL of the image's size."""


def _likely_failing(scene: Scene, values: np.ndarray, encoding: str, bits: int | None) -> bool:
    """A guess, before refshade's render, of whether the stored image ``values`` fails: a
    thumbnail (a quarter of the size each way, one sample a pixel, NumPy: a few tens of ms)
    against the image's 4 x 4 means, off by more than 6 levels on a twentieth of the pixels
    inside the object's outline and away from its colour jumps. It only decides when the
    compiled engine starts (a wrong guess costs its start, never a verdict): a correct
    image differs from a thumbnail by the shading's change across a block, a level or two
    away from edges and highlights (no correct 640 x 480 render of the catalogue's 38
    scenes is guessed failing)."""
    from .._pipeline import render_detailed

    height, width = values.shape[0] // THUMBNAIL, values.shape[1] // THUMBNAIL
    if min(height, width) < 48:                    # a block would span the object's features
        return False
    small = with_overrides(scene, width=width, height=height, supersample=1, engine="numpy")
    thumbnail = render_detailed(small, margins=False)
    blocks = values[:height * THUMBNAIL, :width * THUMBNAIL, :3].reshape(
        height, THUMBNAIL, width, THUMBNAIL, 3).mean(axis=(1, 3))
    inside = erode_square(thumbnail.coverage >= 1.0) & ~jumps(to_8bit(thumbnail.image))
    if inside.sum() < 64:
        return False
    off = np.abs(blocks - stored(thumbnail.image, encoding, bits)).max(axis=-1) * 255.0 > 6.0
    return bool(off[inside].mean() > 0.05)


def _room_for_a_failing_check(scene: Scene, enveloped: bool) -> None:
    """CheckError, before the envelope and the diagnosis run, where what they hold would
    pass the memory limit; what the verdict needs instead is said (nothing was written)."""
    from .._memory import LIMIT_VARIABLE, human_bytes, memory_limit_bytes

    pixels = scene.image.width * scene.image.height
    need = pixels * (FAILING_BYTES_PER_PIXEL + FAILING_BYTES_PER_SAMPLE * scene.shading.supersample**2)
    limit = memory_limit_bytes()
    if need > limit:
        what = "the conformance envelope and the diagnosis" if enveloped else "the diagnosis"
        raise CheckError(f"the image fails against refshade's render, and {what} of a "
                         f"{scene.image.width}x{scene.image.height} scene would need about "
                         f"{human_bytes(need)}, over the memory limit of {human_bytes(limit)} "
                         f"(set {LIMIT_VARIABLE}; or --strict --no-diagnosis for the verdict alone)")


def _refuse_other_size(path: Path, expected: tuple[int, int]) -> None:
    """The image file's declared size against the scene's, before it is decoded (an 8000^2
    PNG of 378 KiB takes a minute to decode for a 64 x 48 scene)."""
    from ..image import declared_size

    try:
        found = declared_size(path, path.suffix.lower())
    except ValueError as exc:
        raise CheckError(f"{path}: not a readable image ({_one_line(str(exc))})") from None
    if found is not None and found != expected:
        raise CheckError(f"{path}: {found[0]}x{found[1]} pixels, the scene is "
                         f"{expected[0]}x{expected[1]} (render at the image's size with "
                         "--size image)")


def read_other_image(image: Any, expected: tuple[int, int] | None = None) -> OtherImage:
    """A path (PNG of 8 or 16 bits, EXR, ``.npy``), a uint8 array of levels or a float array;
    a JPEG is refused (lossy), an alpha channel kept apart (:func:`with_alpha`). A file
    whose declared size is not ``expected`` is refused before it is decoded."""
    if isinstance(image, (str, os.PathLike)):
        from .._paths import regular_file_error

        error = regular_file_error(Path(image))
        if error:                  # never opened: a FIFO would block, a device never end
            raise CheckError(f"{image}: {error}")
        try:
            with open(image, "rb") as f:
                lossy = f.read(3) == JPEG_SIGNATURE
        except OSError:
            lossy = False
        if lossy:
            raise CheckError(f"{image}: a JPEG: its compression moves colours by several levels, "
                             "so a verdict at a few levels cannot hold; write a PNG (8 or 16 "
                             "bits), an EXR or a .npy")
        if expected is not None:
            _refuse_other_size(Path(image), expected)
        try:
            values, bits = read_image(image)
            alpha = read_alpha(image)
        except FileNotFoundError:
            raise CheckError(f"{image}: no such file") from None
        except ImportError as exc:
            raise CheckError(f"{image}: reading it needs {exc.name} (pip install "
                             "'refshade[images]')") from None
        except Exception as exc:       # Pillow, pypng and OpenEXR raise several types
            detail = str(exc) if isinstance(exc, ValueError) and str(exc) else type(exc).__name__
            raise CheckError(f"{image}: not a readable image ({_one_line(detail)})") from None
        if bits is None:
            _plausible_floats(values, str(image))
        return OtherImage(values, bits, str(image), alpha)
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise CheckError(f"image: expected an (H, W, 3) array, got shape {array.shape}")
    if array.dtype == np.uint8:
        alpha = array[..., 3] / 255.0 if array.shape[2] == 4 else None
        return OtherImage(array[..., :3] / 255.0, 8, "image", alpha)
    if array.dtype.kind != "f":
        raise CheckError(f"image: an array of dtype {array.dtype.name}: give floats in [0, 1] "
                         "or uint8 levels")
    _plausible_floats(array[..., :3], "image")
    alpha = np.clip(array[..., 3], 0.0, 1.0).astype(np.float64) if array.shape[2] == 4 else None
    return OtherImage(np.asarray(array[..., :3], dtype=np.float64), None, "image", alpha)



MAX_FLOAT_VALUE = 1e6
"""A float image's colours lie within this of zero (a million times white): beyond it no
renderer's output is meant, and the differences in levels would overflow float64."""


def _plausible_floats(values: np.ndarray, name: str) -> None:
    """CheckError naming ``name`` for NaN, infinite or implausibly large float colours."""
    if not np.all(np.isfinite(values)):
        raise CheckError(f"{name}: holds NaN or infinite values")
    if values.size and float(np.abs(values).max()) > MAX_FLOAT_VALUE:
        raise CheckError(f"{name}: holds values of magnitude {float(np.abs(values).max()):.3g}, "
                         f"beyond {MAX_FLOAT_VALUE:g} (linear colours are near [0, 1])")


def with_alpha(theirs: OtherImage, clear: np.ndarray, mode: str) -> tuple[OtherImage, str | None]:
    """The image with its transparency resolved by ``mode`` (:data:`ALPHA_CHOICES`), and a
    note saying what was done (None for an opaque image). ``composite``: over the scene's
    clear colour ``clear`` (stored as the image stores colour), as GL's blending with
    (SRC_ALPHA, ONE_MINUS_SRC_ALPHA) over a cleared framebuffer would (OpenGL 2.1, 4.1.8),
    rounded to the image's precision."""
    if theirs.alpha is None or (theirs.alpha >= 1.0).all():
        return theirs, None
    seen = 100.0 * float(np.mean(theirs.alpha < 1.0))
    if mode == "refuse":
        raise CheckError(f"{theirs.name}: {seen:.1f} % of its pixels are transparent; write it "
                         "opaque, or pass --alpha composite (over the scene's clear colour) or "
                         "--alpha ignore")
    if mode == "ignore":
        return theirs, f"alpha ignored ({seen:.1f} % of the pixels are not opaque)"
    a = theirs.alpha[..., None]
    values = a * theirs.values + (1.0 - a) * clear
    if theirs.bits is not None:
        top = float((1 << theirs.bits) - 1)
        values = np.rint(values * top) / top
    return (OtherImage(values, theirs.bits, theirs.name),
            f"alpha composited over the scene's clear colour ({seen:.1f} % of the pixels are "
            "not opaque; --alpha ignore or refuse to change this)")


def _one_line(text: str) -> str:
    return " ".join(text.split())


def check_image(scene: Scene, image: Any, tolerance: float = DEFAULT_TOLERANCE,
                share: float = DEFAULT_SHARE, *, diagnose: bool = True,
                ignore_background: bool = False, encoding: Encoding = "linear",
                size: tuple[int, int] | str | None = None,
                reference: Rendered | None = None, strict: bool = False,
                alpha: AlphaMode = "composite") -> Verdict:
    """Compare ``image`` with refshade's render of ``scene`` (see the module docstring).

    Parameters
    ----------
    image : a path (PNG of 8 or 16 bits, EXR, ``.npy``) or an array (uint8 levels, floats)
    encoding : how ``image`` stores colour, ``"linear"`` or ``"srgb"``; refshade's render
        is encoded the same way and kept in the image's precision (8 or 16 bits, or
        floats), so that the comparison is in the image's own levels
    size : render the scene at (width, height), or at the image's size (``"image"``)
    reference : refshade's render, when it is already at hand (a stored reference; the
        envelope's spread is still rendered, around it)
    strict : compare with refshade's one render only; otherwise an image that fails against
        it is compared with the conformance envelope (:mod:`refshade.verify.envelope`)
    alpha : what to do with a transparent image (:func:`with_alpha`): ``"composite"`` over
        the scene's clear colour (the default, said in a note), ``"ignore"``, ``"refuse"``
    """
    if alpha not in ALPHA_CHOICES:
        raise CheckError(f"alpha: one of {', '.join(ALPHA_CHOICES)}, not {alpha!r}")
    declared = None if isinstance(size, str) else (scene.image.width, scene.image.height) \
        if size is None else (int(size[0]), int(size[1]))
    theirs = read_other_image(image, declared)
    theirs, alpha_note = with_alpha(theirs, encode(np.asarray(scene.image.background), encoding),
                                    alpha)
    if isinstance(size, str) and size != "image":
        raise CheckError(f'size: "image" or (width, height), not {size!r}')
    if size is not None:
        width, height = theirs.size if isinstance(size, str) else size
        scene = with_overrides(scene, width=width, height=height)
    expected = (scene.image.width, scene.image.height)
    if theirs.size != expected:
        raise CheckError(f"{theirs.name}: {theirs.size[0]}x{theirs.size[1]} pixels, the scene is "
                         f"{expected[0]}x{expected[1]} (render at the image's size with "
                         "--size image)")
    if scene.shading.engine == "auto" and not ready() and reference is None \
            and (diagnose or not strict) and _likely_failing(scene, theirs.values, encoding,
                                                              theirs.bits):
        # a failing check is 20 to 50 shading passes: the compiled engine, started before
        # refshade's render, draws them all (see below for a check that passes)
        start_compiled_engine(warm=False)
    sampled: Sampled | None = None
    stored_reference = reference
    if reference is None:
        with part(0.0, 0.1):
            sampled = sample(scene)           # found once: the diagnosis shades the same samples
            reference = sampled.shade()
    if reference.image.shape[:2] != theirs.values.shape[:2]:
        raise CheckError(f"{theirs.name}: the stored reference is {reference.image.shape[1]}x"
                         f"{reference.image.shape[0]} pixels")
    ours = stored(reference.image, encoding, theirs.bits)
    display = to_8bit(ours)
    band = silhouette_band(reference.coverage)
    obj = (reference.coverage > 0) & ~band
    background = (reference.coverage == 0) & ~band
    n = int(obj.sum())
    smooth = obj & ~jumps(display)
    # refshade's own render is one image OpenGL allows: an image within it needs no envelope
    bounds = Envelope(ours, ours, 1, [])
    judged = judge(theirs.values, bounds, theirs.bits, obj, smooth, tolerance, share)
    enveloped = not strict and not judged.passed
    if enveloped or (diagnose and not judged.passed):
        _room_for_a_failing_check(scene, enveloped)
        # a failing check is 20 to 50 shading passes: worth the compiled engine's start
        # (started without warming: each kernel loads when first called, so a single check
        # loads only its scene's), which a passing one, a render and a comparison, is not
        # (``auto``'s own choice draws it); the samples are found again by that engine
        if scene.shading.engine == "auto" and not ready() and start_compiled_engine(warm=False) \
                and sampled is not None:
            sampled = sample(scene)
    tiled: OnTiles | None = None
    if enveloped:
        with part(0.1, 0.2):
            if sampled is None:
                sampled = sample(scene)
            own = reference.image if stored_reference is None else sampled.shade().image
            onto = None if stored_reference is None else ours
            # a clearly failing image: the envelope (and the diagnosis) on tiles alone
            tiled = on_tiles(sampled, own, ours, theirs.values, encoding, theirs.bits, obj,
                             smooth, tolerance, share, judged, onto)
            if tiled is None:
                bounds = envelope(sampled, own, encoding, theirs.bits, theirs.values, onto=onto)
                judged = judge(theirs.values, bounds, theirs.bits, obj, smooth, tolerance, share)
            else:
                bounds = tiled.bounds
    difference, levels = judged.difference, judged.levels
    failures: list[Failure] = list(judged.failures if tiled is None else tiled.failures)
    nb = int(background.sum())
    background_within = float(np.mean(levels[background] <= tolerance)) if nb else 1.0
    scene_background = tuple(int(v) for v in to_8bit(encode(scene.image.background, encoding)))
    actual = to_8bit(theirs.values)
    theirs_background = most_common(actual[background]) if nb else scene_background
    background_off = BackgroundOff.of(background & (levels > tolerance), levels, actual) \
        if nb and background_within < 1.0 else None
    if nb and background_within < share and not ignore_background:
        failures.append(BackgroundFailure())
    linear_difference = difference[obj] / 255.0
    outline = band | (obj & ~smooth)
    verdict = Verdict(
        failures=tuple(failures), object_pixels=n,
        share_within=judged.within if tiled is None else tiled.within,
        max_levels=float(levels[obj].max()) if n else 0.0,
        bias=judged.bias if tiled is None else tiled.bias,
        regions=judged.regions, background_pixels=nb, background_share_within=background_within,
        background_theirs=theirs_background,
        background_scene=scene_background, background_off=background_off,
        outline_pixels=int(outline.sum()), outline_off=int((outline & (levels > tolerance)).sum()),
        tolerance=tolerance, share=share, difference=difference,
        reference=display, actual=actual, failing=judged.failing,
        rmse=float(np.sqrt(np.mean(linear_difference ** 2))) if n else 0.0,
        mean_abs=float(np.mean(np.abs(linear_difference))) if n else 0.0,
        smooth_pixels=int(smooth.sum()), bits=theirs.bits, encoding=encoding, size=expected,
        renders=bounds.renders, freedoms=tuple(bounds.freedoms), strict=strict,
        enveloped=enveloped, notes=(alpha_note,) if alpha_note else (), smooth=smooth,
        estimated=None if tiled is None else tiled.estimate)
    if diagnose and verdict.object_failed:
        from ..verify.diagnose import diagnose as rank
        from ..verify.passes import Passes
        from ..verify.terms import term_split

        theirs_linear = decode(theirs.values, encoding)
        if tiled is None:
            passes = Passes(scene, sampled)
            suspect = Suspect(theirs.values, bounds, ours, encoding, theirs.bits, obj, smooth,
                              tolerance, share, judged)
            own, judged_obj = reference.image, obj
        else:
            passes = Passes(scene, sampled, tiled.tiles)
            suspect = Suspect(tiled.values, bounds, tiled.ours, encoding, theirs.bits, tiled.obj,
                              tiled.smooth, tolerance, share, tiled.judged)
            own, judged_obj = tiled.own, tiled.obj
            theirs_linear = tiled.tiles.mosaic(theirs_linear)
        with part(0.2, 0.35):
            terms = term_split(scene, own, theirs_linear, judged_obj, passes)
        with part(0.35, 1.0):
            diagnosis = rank(scene, own, passes, suspect, terms=terms)
        verdict = dataclasses.replace(verdict, terms=terms, diagnosis=tuple(diagnosis),
                                      diagnosed=True)
    return verdict


def write_json(verdict: Verdict, path: Path | None) -> None:
    """The verdict as JSON to ``path`` (atomically), or to standard output for None."""
    from .outputs import json_text

    verdict.flip()                  # the FLIP number, where flip-evaluator is installed
    text = json_text({"written_by": "refshade", **verdict.as_json()})
    if path is None:
        print(text, end="")
        return
    from .outputs import write_text_file

    write_text_file(path, text, "--json")


RESULT_FILES = ("reference.png", "actual.png", "difference.png", "verdict.json",
                "difference-map.png")


def write_results(verdict: Verdict, folder: Path, tool: str, *, force: bool = False) -> Path:
    """A folder for one comparison, as pytest-mpl leaves one per test: ``reference.png``
    (refshade's render, in the image's encoding), ``actual.png`` (the image checked),
    ``difference.png`` (:func:`refshade.tools.sheet.save_difference`), ``difference-map.png``
    (the signed difference alone, for thumbnails) and
    ``verdict.json``. The PNGs are 8-bit views; the numbers in the JSON are measured in the
    image's own precision. Written through :func:`refshade.tools.outputs.building`: a
    folder of the user's is never written into."""
    from ..image import save_image
    from .outputs import building
    from .sheet import colour_scale, difference_map, save_difference

    with building(folder, tool, force=force) as tmp:
        save_image(verdict.reference, tmp / RESULT_FILES[0])
        save_image(verdict.actual, tmp / RESULT_FILES[1])
        save_difference(verdict, tmp / RESULT_FILES[2])
        write_json(verdict, tmp / RESULT_FILES[3])
        save_image(difference_map(verdict, colour_scale(verdict)), tmp / RESULT_FILES[4])
    return folder
