"""Colour encodings of stored images: linear values, or the sRGB transfer function.

refshade computes linear colour, as OpenGL's fixed function does (no framebuffer
encoding: OpenGL 2.1 has no sRGB framebuffers). Most engines write sRGB-encoded PNGs;
``encoding="srgb"`` converts between the two with the transfer functions of
IEC 61966-2-1:1999, section 5.2 (piecewise: a linear segment near black, a 2.4 power
above it). colour-science implements the same pair as ``colour.models.eotf_inverse_sRGB``
and ``eotf_sRGB``; the tests check these against it.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

Encoding = Literal["linear", "srgb"]
ENCODINGS: tuple[Encoding, ...] = get_args(Encoding)


def srgb_encode(linear: ArrayLike) -> np.ndarray:
    """Linear colour to sRGB-encoded values (the inverse EOTF, IEC 61966-2-1, 5.2).

    Parameters
    ----------
    linear : array of any shape, linear values (clipped to [0, 1])

    Returns
    -------
    V' = 12.92 L for L <= 0.0031308, else 1.055 L^(1/2.4) - 0.055, float64.
    """
    L = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(L <= 0.0031308, 12.92 * L, 1.055 * np.power(L, 1.0 / 2.4) - 0.055)


def srgb_decode(encoded: ArrayLike) -> np.ndarray:
    """sRGB-encoded values to linear colour (the EOTF, IEC 61966-2-1, 5.2).

    Parameters
    ----------
    encoded : array of any shape, encoded values V' (clipped to [0, 1])

    Returns
    -------
    L = V' / 12.92 for V' <= 0.04045, else ((V' + 0.055) / 1.055)^2.4, float64.
    """
    V = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(V <= 0.04045, V / 12.92, np.power((V + 0.055) / 1.055, 2.4))


def encode(linear: ArrayLike, encoding: str) -> np.ndarray:
    """Linear colour as stored in an image of ``encoding`` (``"linear"`` or ``"srgb"``)."""
    if encoding == "srgb":
        return srgb_encode(linear)
    _known(encoding)
    return np.asarray(linear, dtype=np.float64)


def decode(stored: ArrayLike, encoding: str) -> np.ndarray:
    """The linear colour of values stored in an image of ``encoding``."""
    if encoding == "srgb":
        return srgb_decode(stored)
    _known(encoding)
    return np.asarray(stored, dtype=np.float64)


def _known(encoding: str) -> None:
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown encoding {encoding!r} (known: {', '.join(ENCODINGS)})")
