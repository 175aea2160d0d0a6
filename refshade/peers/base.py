"""The protocol every peer renderer implements, and the records comparisons produce.

A peer says whether it can draw a scene with a method like for like (and if not,
why), draws it (an image, which pixels it covered, how long it took), and compares
its image with refshade's in rows of ``refshade compare``. Heavy imports (OpenGL,
pyrender, Mitsuba) happen only inside a peer's methods.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from refshade.scene import Scene


@dataclass
class PeerImage:
    """What a peer drew.

    image : (H, W, 3), top row first: uint8 as the peer wrote it, or float64 linear
    covered : (H, W) bool, the pixels a surface covered
    seconds : the render's own time (scene set-up excluded where the peer allows)
    """

    image: np.ndarray
    covered: np.ndarray
    seconds: float = 0.0


@dataclass
class PeerRow:
    """One line of ``refshade compare``: a peer, which comparison, its verdict and numbers."""

    scene: str
    peer: str
    comparison: str
    verdict: str              # "pass", "FAIL", "gap" (model gap: reported, not bounded), "n/a"
    numbers: dict[str, Any] = dataclasses.field(default_factory=dict)
    note: str = ""
    seconds: float | None = None    # the peer's render time
    bounds: dict[str, str] = dataclasses.field(default_factory=dict)   # number -> "≥ 0.999"

    def shown_numbers(self) -> str:
        """Each number, and in brackets the bound it is held to (a "gap" row has none)."""
        def shown(key: str, value: Any) -> str:
            text = f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}"
            return text + (f" ({self.bounds[key]})" if key in self.bounds else "")

        return "  ".join(shown(k, v) for k, v in self.numbers.items())

    def row(self) -> str:
        return (f"{self.scene:<22} {self.peer:<9} {self.comparison:<15} {self.verdict:<5} "
                f"{self.shown_numbers()}" + (f"  ({self.note})" if self.note else ""))


@dataclass
class Kept:
    """What a comparison leaves for a report: the peer's images and difference maps.

    images : caption -> (H, W, 3) image (uint8, or float in [0, 1])
    differences : title -> (H, W) difference in levels of 255
    """

    images: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    differences: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


def scene_label(scene: Scene) -> str:
    return scene.name or scene.source


class Peer(ABC):
    """A renderer refshade is measured against.

    Attributes
    ----------
    name : the ``--with`` value of ``refshade compare``
    model : what the peer computes, in words, and how that differs from the lecture's
        model (shown in the report)
    """

    name: ClassVar[str]
    model: ClassVar[str]

    @abstractmethod
    def unavailable(self) -> str | None:
        """Why the peer cannot run on this machine (what to install), or None."""

    @abstractmethod
    def can_render(self, scene: Scene, method: str) -> str | None:
        """Why the peer cannot draw ``scene`` as refshade's ``method`` would, or None."""

    @abstractmethod
    def render(self, scene: Scene, method: str, **options: Any) -> PeerImage:
        """The peer's drawing of ``scene`` (raises RuntimeError with the reason when it cannot)."""

    @abstractmethod
    def compare(self, scene: Scene, kept: Kept | None = None) -> list[PeerRow]:
        """Rows of ``refshade compare`` for ``scene``; "n/a" rows say why not."""

    def not_applicable(self, scene: Scene, comparison: str, reason: str) -> list[PeerRow]:
        return [PeerRow(scene_label(scene), self.name, comparison, "n/a", note=reason)]
