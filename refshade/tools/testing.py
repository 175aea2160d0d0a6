"""A pytest helper: the ``refshade check`` verdict inside your own test suite.

    from refshade.testing import assert_matches_reference

    def test_my_shader(tmp_path):
        image = my_renderer.render("scenes/die.toml")
        assert_matches_reference("scenes/die.toml", image)

On failure the difference image (and the reference) are saved, as pytest-mpl does,
under ``result_dir`` (default ``refshade-results/`` in the working directory) and the
assertion message names them.
"""

from __future__ import annotations

import re
from pathlib import Path

from .._pipeline import render
from ..image import save_image
from ..scene import Scene
from ..scenefile import load_scene
from .check import DEFAULT_SHARE, DEFAULT_TOLERANCE, check_image, save_difference

__all__ = ["assert_matches_reference"]


def assert_matches_reference(scene: Scene | str | Path, image, *, tolerance: int = DEFAULT_TOLERANCE,
                             share: float = DEFAULT_SHARE,
                             result_dir: str | Path = "refshade-results") -> None:
    """Raise AssertionError unless ``image`` matches refshade's render of ``scene``.

    Parameters
    ----------
    scene : a Scene or the path of a scene file
    image : the other rendering: a PNG path, an (H, W, 3) uint8 array or a float array in [0, 1]
    tolerance, share : as ``refshade check`` (see :data:`refshade.checking.TOLERANCE_HELP`)
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    verdict = check_image(scene, image, tolerance, share)
    if verdict.passed:
        return
    folder = Path(result_dir)
    folder.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", scene.name or Path(scene.source).stem) or "scene"
    diff = save_difference(verdict, folder / f"{stem}-difference.png")
    ref = save_image(render(scene), folder / f"{stem}-reference.png")
    raise AssertionError(f"image does not match the refshade reference: "
                         f"{verdict.report().splitlines()[0]}; difference: {diff}, reference: {ref}")
