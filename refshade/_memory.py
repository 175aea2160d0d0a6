"""The memory limit every guard of refshade's compares its estimates with (a leaf module:
the file readers use it as well as the render's guard in :mod:`refshade._limits`)."""

from __future__ import annotations

import math
import os

from ._checks import SceneError

DEFAULT_LIMIT_GB = 4.0
LIMIT_VARIABLE = "REFSHADE_MEMORY_LIMIT_GB"


def memory_limit_bytes() -> float:
    """The limit: ``REFSHADE_MEMORY_LIMIT_GB`` (GiB) if set and not empty, else 4 GiB.

    Raises
    ------
    SceneError
        Naming the variable, when it is set to anything but a positive finite number.
    """
    value = os.environ.get(LIMIT_VARIABLE, "").strip()
    if not value:
        return DEFAULT_LIMIT_GB * 2**30
    try:
        gb = float(value)
    except ValueError:
        gb = math.nan
    if not (math.isfinite(gb) and gb > 0):
        raise SceneError(LIMIT_VARIABLE, "", f"must be a positive number of GiB, got {value!r}")
    return gb * 2**30


def human_bytes(count: float) -> str:
    """``count`` bytes in GiB, MiB or KiB, whichever shows it with a leading digit."""
    for unit, size in (("GiB", 2**30), ("MiB", 2**20)):
        if count >= size:
            return f"{count / size:.1f} {unit}"
    return f"{count / 2**10:.1f} KiB"


