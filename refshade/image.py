"""Image conventions: 8-bit quantisation as OpenGL's, and PNG writing that never leaves half a file."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ._files import atomic_save
from ._version import __version__


def to_8bit(image: np.ndarray) -> np.ndarray:
    """``round(clip(c, 0, 1) * 255)`` as uint8: OpenGL's conversion of a colour to an
    8-bit fixed-point framebuffer value (OpenGL 2.1, section 2.14.9, round to nearest)."""
    image = np.asarray(image, dtype=np.float64)
    if not np.all(np.isfinite(image)):
        raise ValueError("image holds NaN or infinite values")
    return np.rint(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)


SOFTWARE = "refshade"
"""The PNG ``Software`` text of every image refshade writes: how it recognises its own files."""


def levels(image: np.ndarray) -> np.ndarray:
    """An image as 8-bit levels: a float array is linear colour, rounded by :func:`to_8bit`;
    a uint8 array already holds levels and is taken as it is; any other integer or boolean
    array is refused (TypeError), since its scale is unknown."""
    array = np.asarray(image)
    if array.dtype == np.uint8:
        return array
    if array.dtype.kind in "biu":
        raise TypeError(f"an image of dtype {array.dtype.name}: give floats in [0, 1] (linear) "
                        "or uint8 levels")
    return to_8bit(array)


def save_image(image: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write an (H, W, 3) image as an 8-bit RGB PNG, atomically.

    Floats are linear colour in [0, 1] (clipped, rounded to levels as OpenGL does);
    a uint8 array is written as the levels it holds; other integer arrays are refused.
    The PNG is written to a temporary file beside ``path`` and renamed over it, so an
    interrupted or failed write leaves no partial or zero-byte file; it carries the text
    ``Software: refshade`` so that refshade knows it may replace it.
    """
    from PIL import Image, PngImagePlugin

    path = Path(path)
    pixels = levels(image)
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {pixels.shape}")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"{SOFTWARE} {__version__}")
    return atomic_save(path, lambda f: Image.fromarray(pixels, "RGB").save(f, format="PNG",
                                                                          pnginfo=info))


def written_by_refshade(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a PNG that :func:`save_image` wrote."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            return str(getattr(im, "text", {}).get("Software", "")).startswith(SOFTWARE)
    except Exception:  # not an image, unreadable: not ours
        return False


def neighbours(image: np.ndarray) -> Iterator[np.ndarray]:
    """The image shifted to each of a pixel's 8 neighbours (edges repeated), as int16."""
    h, w = image.shape[:2]
    padded = np.pad(image.astype(np.int16), ((1, 1), (1, 1), (0, 0)), mode="edge")
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                yield padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]


def level_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel, the largest channel difference of two 8-bit images (H, W, C), in levels."""
    return np.abs(np.asarray(a).astype(np.int16) - np.asarray(b).astype(np.int16)).max(axis=-1)


def load_image(path: str | os.PathLike[str]) -> np.ndarray:
    """Read an 8-bit PNG as (H, W, 3) float64 in [0, 1] (alpha dropped)."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0


def interior_mask(*coverages: np.ndarray, border: int = 2) -> np.ndarray:
    """Pixels fully covered in every coverage map and ``border`` pixels away from any
    pixel that is not: renderers sample silhouettes differently, interiors alike."""
    inside = np.ones_like(np.asarray(coverages[0]), dtype=bool)
    for c in coverages:
        inside &= np.asarray(c) >= 1.0
    for _ in range(border):
        inside = _erode(inside)
    return inside


def _erode(mask: np.ndarray) -> np.ndarray:
    """One step of 4-neighbour erosion; the image border counts as outside."""
    out = mask.copy()
    out[1:] &= mask[:-1]
    out[:-1] &= mask[1:]
    out[:, 1:] &= mask[:, :-1]
    out[:, :-1] &= mask[:, 1:]
    out[0, :] = out[-1, :] = out[:, 0] = out[:, -1] = False
    return out


def silhouette_band(coverage: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels within ``width`` pixels of an outline: where coverage is partial or changes
    between 4-neighbours."""
    c = np.asarray(coverage)
    band = (c > 0) & (c < 1)
    edge = np.zeros_like(band)
    edge[1:] |= c[1:] != c[:-1]
    edge[:-1] |= c[1:] != c[:-1]
    edge[:, 1:] |= c[:, 1:] != c[:, :-1]
    edge[:, :-1] |= c[:, 1:] != c[:, :-1]
    band |= edge
    for _ in range(width - 1):
        band = ~_erode(~band)
    return band
