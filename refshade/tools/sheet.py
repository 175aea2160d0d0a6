"""The difference sheet of a verdict: what a person looks at to see why an image failed.

Every panel is at full resolution (1:1), labelled, with no margins but a thin gap:
refshade's image, yours, the signed difference (the channel with the largest difference at
each pixel, yours - refshade, in levels of 255) with the failing pixels outlined, and
NVIDIA's FLIP error map (LDR, where the ``flip-evaluator`` package is installed). Below the
difference, its colour bar. When the largest failing region is small, it is repeated
magnified (nearest neighbour) beside the panels.

The colour scale is set by the pixels that decided the verdict: those away from edges
(:attr:`refshade.tools.check.Verdict.smooth`), by a robust percentile (the 99th of the
failing ones, or the 99.9th of all where none fails), never under the tolerance plus one
level; the true largest difference anywhere is written beside the bar. Drawn with Pillow
only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

GAP = 4
LABEL = 14
ZOOM_WIDTH = 256
"""The magnified crop of the largest failing region is at most this wide (or the panel's
height, if larger)."""
BACKGROUND = (255, 255, 255)


def signed_largest(difference: np.ndarray) -> np.ndarray:
    """(H, W): at each pixel the channel difference of largest magnitude, with its sign."""
    index = np.abs(difference).argmax(axis=-1)
    return np.take_along_axis(difference, index[..., None], axis=-1)[..., 0]


def colour_scale(verdict: Any) -> float:
    """The level at which the difference map saturates (see the module docstring)."""
    d = np.abs(signed_largest(verdict.difference.astype(np.float64)))
    smooth = verdict.smooth if verdict.smooth is not None else np.ones(d.shape, dtype=bool)
    deciding = d[smooth]
    failing = deciding[deciding > verdict.tolerance]
    if failing.size:
        top = float(np.percentile(failing, 99))
    elif deciding.size:
        top = float(np.percentile(deciding, 99.9))
    else:
        top = 0.0
    return max(top, verdict.tolerance + 1.0)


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


def _font() -> Any:
    from PIL import ImageFont

    return ImageFont.load_default()


def _labelled(image: np.ndarray, label: str) -> Any:
    """The image with its label above it, on white."""
    from PIL import Image, ImageDraw

    h, w = image.shape[:2]
    panel = Image.new("RGB", (w, h + LABEL), BACKGROUND)
    panel.paste(Image.fromarray(image), (0, LABEL))
    ImageDraw.Draw(panel).text((2, 1), label, fill=(0, 0, 0), font=_font())
    return panel


def _colour_bar(width: int, top: float, largest: float, precision: int) -> Any:
    from PIL import Image, ImageDraw

    bar = Image.new("RGB", (width, 30), BACKGROUND)
    ramp = diverging(np.linspace(-1.0, 1.0, width))[None].repeat(10, axis=0)
    bar.paste(Image.fromarray(ramp), (0, 0))
    draw = ImageDraw.Draw(bar)
    draw.text((0, 12), f"-{top:.{precision}f}", fill=(0, 0, 0), font=_font())
    draw.text((width // 2 - 3, 12), "0", fill=(0, 0, 0), font=_font())
    text = f"+{top:.{precision}f} levels"
    draw.text((max(width - 6 * len(text), 0), 12), text, fill=(0, 0, 0), font=_font())
    return bar, f"scale +-{top:.{precision}f} (the judged pixels); largest anywhere {largest:.{precision}f}"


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


def difference_sheet(verdict: Any) -> np.ndarray:
    """The sheet as an (H, W, 3) uint8 image (see the module docstring)."""
    from PIL import Image, ImageDraw

    top = colour_scale(verdict)
    largest = float(np.abs(verdict.difference).max()) if verdict.difference.size else 0.0
    precision = 0 if verdict.bits == 8 else 2
    difference = difference_map(verdict, top)
    panels = [(verdict.reference, "refshade"), (verdict.actual, "yours"),
              (difference, "yours - refshade (largest channel); failing outlined")]
    flip = verdict.flip()
    if flip is not None:
        panels.append((flip[0], f"FLIP (LDR) mean {flip[1]:.4f}"))
    zoomed = _zoom(verdict, [verdict.actual, difference])
    panels += [(image, f"{name} {label}") for name, (image, label) in zip(("yours", "difference"), zoomed)]
    tiles = [_labelled(image, label) for image, label in panels]
    bar, bar_words = _colour_bar(verdict.difference.shape[1], top, largest, precision)
    h, w = verdict.difference.shape[:2]
    per_row = len(tiles) if len(tiles) * (w + GAP) <= 2400 else max(2400 // (w + GAP), 1)
    rows = [tiles[i:i + per_row] for i in range(0, len(tiles), per_row)]
    row_heights = [max(t.size[1] for t in row) for row in rows]
    width = max(sum(t.size[0] + GAP for t in row) - GAP for row in rows)
    head = LABEL + 2
    height = head + sum(row_heights) + GAP * (len(rows) - 1) + bar.size[1] + LABEL
    sheet = Image.new("RGB", (max(width, 320), height), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    first = verdict.causes[0].id if verdict.causes else (
        "no known mistake explains it" if verdict.diagnosed else "diagnosis skipped")
    draw.text((2, 1), ("PASS" if verdict.passed else f"FAIL: {first}")
              + f"; {100 * verdict.share_within:.3f} % within {verdict.tolerance:g} levels, "
                f"max {verdict.max_text}", fill=(0, 0, 0), font=_font())
    y = head
    for row, row_height in zip(rows, row_heights):
        x = 0
        for tile in row:
            sheet.paste(tile, (x, y))
            x += tile.size[0] + GAP
        y += row_height + GAP
    # the colour bar sits under the difference panel (the third tile)
    position = 2 % per_row * (w + GAP)
    sheet.paste(bar, (position, y - GAP))
    draw.text((position, y - GAP + bar.size[1]), bar_words, fill=(0, 0, 0), font=_font())
    return np.asarray(sheet)


def save_difference(verdict: Any, path: Path) -> Path:
    """Write :func:`difference_sheet` as a PNG (atomically, marked as refshade's)."""
    from ..image import save_image

    return save_image(difference_sheet(verdict), path)


__all__ = ["difference_sheet", "save_difference", "colour_scale", "difference_map"]
