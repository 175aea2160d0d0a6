"""The difference sheet of a verdict: what a person looks at to see why an image failed.

Every panel is labelled, with no margins but a thin gap: refshade's image, yours, the
signed difference (the channel with the largest difference at each pixel, yours -
refshade, in levels of 255) with the failing pixels outlined, and NVIDIA's FLIP error map
(LDR, where the ``flip-evaluator`` package is installed). Panels are at full resolution
(1:1), or magnified by a whole factor (nearest neighbour, every pixel a square) where the
image is narrower than :data:`MIN_PANEL`, so that a 64 x 48 scene can be read. Below the
difference, its colour bar. When the largest failing region is small, it is repeated
magnified beside the panels.

The colour scale is set by the pixels that decided the verdict: those away from edges
(:attr:`refshade.tools.check.Verdict.smooth`), by a robust percentile (the 99th of the
failing ones, or the 99.9th of all where none fails), never under the tolerance plus one
level. The caption says which pixels each number counts: the largest difference over the
judged pixels, over the object, and anywhere, and the scale's rule. Every label is wrapped
to the width it has, so none overlaps another. Drawn with Pillow only.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from .words import DIAGNOSIS_SKIPPED, NO_CAUSE

GAP = 4
MIN_PANEL = 256
"""Panels of an image narrower than this are magnified by a whole factor to reach it."""
FONT_SIZE = 13
ZOOM_WIDTH = 256
"""The magnified crop of the largest failing region is at most this wide (or the panel's
height, if larger)."""
BACKGROUND = (255, 255, 255)
INK = (0, 0, 0)


def signed_largest(difference: np.ndarray) -> np.ndarray:
    """(H, W): at each pixel the channel difference of largest magnitude, with its sign."""
    index = np.abs(difference).argmax(axis=-1)
    return np.take_along_axis(difference, index[..., None], axis=-1)[..., 0]


def _judged(verdict: Any) -> np.ndarray:
    """The largest channel difference (levels) at each judged pixel."""
    d = np.abs(signed_largest(verdict.difference.astype(np.float64)))
    return d[verdict.smooth] if verdict.smooth is not None else d.ravel()


def _scale(verdict: Any) -> tuple[float, str]:
    """The colour scale's end and the rule that chose it (see the module docstring)."""
    deciding = _judged(verdict)
    failing = deciding[deciding > verdict.tolerance]
    if failing.size:
        top, rule = float(np.percentile(failing, 99)), "the 99th percentile of the failing judged pixels"
    elif deciding.size:
        top, rule = float(np.percentile(deciding, 99.9)), "the 99.9th percentile of the judged pixels"
    else:
        top, rule = 0.0, ""
    floor = verdict.tolerance + 1.0
    if top < floor:
        top, rule = floor, f"the tolerance + 1 (at least; {rule or 'no judged pixels'} is under it)"
    return top, rule


def colour_scale(verdict: Any) -> float:
    """The level at which the difference map saturates (see the module docstring)."""
    return _scale(verdict)[0]


def diverging(t: np.ndarray) -> np.ndarray:
    """t in [-1, 1] to RGB uint8: blue (yours darker) through white to red (yours brighter)."""
    t = np.clip(t, -1.0, 1.0)
    r = 1.0 - 0.8 * np.maximum(-t, 0.0)
    g = 1.0 - 0.8 * np.abs(t)
    b = 1.0 - 0.8 * np.maximum(t, 0.0)
    return np.rint(np.stack([r, g, b], axis=-1) * 255.0).astype(np.uint8)


def difference_map(verdict: Any, top: float) -> np.ndarray:
    """The signed difference in colour, the failing pixels outlined in black."""
    from ..image import dilate_square

    shown = diverging(signed_largest(verdict.difference.astype(np.float64)) / top)
    failing = verdict.failing
    shown[dilate_square(failing) & ~failing] = 0
    return shown


@functools.lru_cache(maxsize=1)
def _font() -> Any:
    """Pillow's own font at :data:`FONT_SIZE` (FreeType), or its bitmap font without it."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=FONT_SIZE)
    except (TypeError, OSError, ImportError):
        return ImageFont.load_default()


def _measure(text: str) -> tuple[int, int]:
    """The width and line height of ``text`` in :func:`_font`."""
    left, top, right, bottom = _font().getbbox(text or " ")
    return int(np.ceil(right - min(left, 0))), int(np.ceil(bottom - min(top, 0))) + 3


def _wrap(text: str, width: int) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` pixels (a word longer
    than that is broken at a character)."""
    lines: list[str] = []
    for word in text.split(" "):
        candidate = f"{lines[-1]} {word}" if lines else word
        if lines and _measure(candidate)[0] <= width:
            lines[-1] = candidate
            continue
        while _measure(word)[0] > width and len(word) > 1:
            cut = max(k for k in range(1, len(word) + 1) if _measure(word[:k])[0] <= width or k == 1)
            lines.append(word[:cut])
            word = word[cut:]
        lines.append(word)
    return lines


class _Canvas:
    """A white sheet that keeps the box of every text it draws (none may overlap)."""

    def __init__(self, width: int, height: int):
        from PIL import Image, ImageDraw

        self.image = Image.new("RGB", (width, height), BACKGROUND)
        self.draw = ImageDraw.Draw(self.image)
        self.boxes: list[tuple[str, tuple[int, int, int, int]]] = []

    def text(self, x: int, y: int, lines: list[str]) -> int:
        """Draw ``lines`` from (x, y); returns the y under them."""
        for line in lines:
            width, height = _measure(line)
            self.draw.text((x, y), line, fill=INK, font=_font())
            self.boxes.append((line, (x, y, x + width, y + height)))
            y += height
        return y

    def paste(self, image: np.ndarray, x: int, y: int) -> None:
        from PIL import Image

        self.image.paste(Image.fromarray(image), (x, y))


def _lines_height(lines: list[str]) -> int:
    return sum(_measure(line)[1] for line in lines)


def _zoom(verdict: Any, panels: list[np.ndarray]) -> list[tuple[np.ndarray, str]]:
    """The largest failing region, with a margin, magnified to about :data:`ZOOM_WIDTH`
    by nearest neighbour, from each of ``panels``; none when it is already large."""
    if not verdict.regions:
        return []
    region = verdict.regions[0]
    h, w = verdict.failing.shape
    margin = 4
    x0, x1 = max(region.x0 - margin, 0), min(region.x1 + margin, w - 1)
    y0, y1 = max(region.y0 - margin, 0), min(region.y1 + margin, h - 1)
    cw, ch = x1 - x0 + 1, y1 - y0 + 1
    factor = min(ZOOM_WIDTH // cw, max(h, ZOOM_WIDTH) // ch)
    if factor < 2:
        return []
    return [(np.repeat(np.repeat(p[y0:y1 + 1, x0:x1 + 1], factor, axis=0), factor, axis=1),
             f"x{factor}: x {x0}..{x1}, y {y0}..{y1}") for p in panels]


def _magnified(image: np.ndarray, factor: int) -> np.ndarray:
    return image if factor == 1 else np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


def _numbers(verdict: Any, top: float, rule: str) -> str:
    """The caption: which pixels each number counts, in the image's precision (whole levels
    for 8 bits, three decimals otherwise: :attr:`Verdict.max_text`'s rule)."""
    digits = 0 if verdict.bits == 8 else 3
    judged = _judged(verdict)
    anywhere = float(np.abs(verdict.difference).max()) if verdict.difference.size else 0.0
    over_judged = float(judged.max()) if judged.size else 0.0
    return (f"largest difference {over_judged:.{digits}f} levels over the judged pixels (the "
            f"object's, away from edges), {verdict.max_text} over the object, "
            f"{anywhere:.{digits}f} anywhere (edges and background included); colour scale "
            f"+-{top:.{digits}f} = {rule}")


def _compose(verdict: Any) -> _Canvas:
    """The sheet, with the box of every text on it."""
    top, rule = _scale(verdict)
    h, w = verdict.difference.shape[:2]
    factor = max(1, -(-MIN_PANEL // max(w, 1))) if w < MIN_PANEL else 1
    difference = difference_map(verdict, top)
    panels = [(verdict.reference, "refshade"), (verdict.actual, "yours"),
              (difference, "yours - refshade (largest channel); failing outlined")]
    flip = verdict.flip()
    if flip is not None:
        panels.append((flip[0], f"FLIP (LDR) mean {flip[1]:.4f}"))
    panels = [(_magnified(image, factor), label + (f" (x{factor})" if factor > 1 else ""))
              for image, label in panels]
    zoomed = _zoom(verdict, [verdict.actual, difference])
    panels += [(image, f"{name} {label}") for name, (image, label) in zip(("yours", "difference"), zoomed)]
    pw = w * factor
    per_row = len(panels) if len(panels) * (pw + GAP) <= 2400 else max(2400 // (pw + GAP), 1)
    rows = [panels[i:i + per_row] for i in range(0, len(panels), per_row)]
    labels = [[_wrap(label, image.shape[1]) for image, label in row] for row in rows]
    label_heights = [max(_lines_height(lines) for lines in row) for row in labels]
    image_heights = [max(image.shape[0] for image, _ in row) for row in rows]
    width = max(max(sum(image.shape[1] + GAP for image, _ in row) - GAP for row in rows), 320)

    first = verdict.causes[0].id if verdict.causes else (
        NO_CAUSE if verdict.diagnosed else DIAGNOSIS_SKIPPED)
    title = _wrap(("PASS" if verdict.passed else f"FAIL: {first}")
                  + f"; {100 * verdict.share_within:.3f} % of the judged pixels within "
                    f"{verdict.tolerance:g} levels", width - 4)
    bar_height = 10
    ticks = _measure("0")[1]
    caption = _wrap(_numbers(verdict, top, rule), width - 4)
    height = (_lines_height(title) + 2 + sum(label_heights) + sum(image_heights)
              + GAP * len(rows) + bar_height + ticks + 2 + _lines_height(caption) + 2)
    canvas = _Canvas(width, height)
    y = canvas.text(2, 1, title) + 2
    for row, row_labels, label_height, image_height in zip(rows, labels, label_heights, image_heights):
        x = 0
        for (image, _), lines in zip(row, row_labels):
            canvas.text(x + 1, y, lines)
            canvas.paste(image, x, y + label_height)
            x += image.shape[1] + GAP
        y += label_height + image_height + GAP
    # the colour bar sits under the difference panel (the third), as wide as it
    x = 2 % per_row * (pw + GAP)
    canvas.paste(diverging(np.linspace(-1.0, 1.0, pw))[None].repeat(bar_height, axis=0), x, y - GAP)
    y += bar_height - GAP
    digits = 0 if verdict.bits == 8 else 3
    low, high = f"-{top:.{digits}f}", f"+{top:.{digits}f} levels"
    canvas.text(x, y, [low])
    canvas.text(x + pw - _measure(high)[0], y, [high])
    zero = _measure("0")[0]
    if _measure(low)[0] + 4 < pw // 2 - zero and _measure(high)[0] + 4 < pw // 2 - zero:
        canvas.text(x + pw // 2 - zero // 2, y, ["0"])
    canvas.text(2, y + ticks + 2, caption)
    return canvas


def difference_sheet(verdict: Any) -> np.ndarray:
    """The sheet as an (H, W, 3) uint8 image (see the module docstring)."""
    return np.asarray(_compose(verdict).image)


def save_difference(verdict: Any, path: Path) -> Path:
    """Write :func:`difference_sheet` as a PNG (atomically, marked as refshade's)."""
    from ..image import save_image

    return save_image(difference_sheet(verdict), path)


__all__ = ["difference_sheet", "save_difference", "colour_scale", "difference_map"]
