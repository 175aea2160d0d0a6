"""A pytest helper: the ``refshade check`` verdict inside your own test suite.

    from refshade.testing import assert_matches_reference

    def test_my_shader():
        image = my_renderer.render("scenes/die.toml")
        assert_matches_reference("scenes/die.toml", image)

On failure, as pytest-mpl does, one folder per test (named after the test's node id,
under ``result_dir``, default ``refshade-results/`` in the working directory) receives
the reference, the actual image and the difference, and the assertion message names it.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..image import save_image
from ..scene import Scene
from ..scenefile import load_scene
from .check import DEFAULT_SHARE, DEFAULT_TOLERANCE, check_image, save_difference

__all__ = ["assert_matches_reference", "result_folder"]


def result_folder(result_dir: str | Path, scene: Scene) -> Path:
    """``result_dir/<test node id>``, or ``result_dir/<scene name>`` outside a pytest test.

    The node id (``PYTEST_CURRENT_TEST`` less its phase) keeps two tests of one scene,
    and the parametrised cases of one test, apart.
    """
    current = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" (", 1)[0]
    name = current or scene.name or Path(scene.source).stem or "scene"
    return Path(result_dir) / (re.sub(r"[^A-Za-z0-9_.\[\]-]+", "-", name).strip("-.") or "scene")


def assert_matches_reference(scene: Scene | str | Path, image: Any, *,
                             tolerance: int = DEFAULT_TOLERANCE, share: float = DEFAULT_SHARE,
                             result_dir: str | Path = "refshade-results") -> None:
    """Raise AssertionError unless ``image`` matches refshade's render of ``scene``.

    Parameters
    ----------
    scene : a Scene or the path of a scene file
    image : the other rendering: a PNG path, an (H, W, 3) uint8 array or a float array in [0, 1]
    tolerance, share : as ``refshade check`` (see :data:`refshade.tools.check.TOLERANCE_HELP`)
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    verdict = check_image(scene, image, tolerance, share)
    if verdict.passed:
        return
    folder = result_folder(result_dir, scene)
    folder.mkdir(parents=True, exist_ok=True)
    reference = save_image(verdict.reference, folder / "reference.png")
    actual = save_image((verdict.reference + verdict.difference).astype(np.uint8),
                        folder / "actual.png")
    difference = save_difference(verdict, folder / "difference.png")
    raise AssertionError(f"image does not match the refshade reference: "
                         f"{verdict.report().splitlines()[0]}; see {folder} (reference "
                         f"{reference.name}, actual {actual.name}, difference {difference.name})")
