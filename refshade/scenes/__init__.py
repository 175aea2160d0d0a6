"""Scenes shipped with the package (``scenes/die.toml`` in the repository is this file)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..scene import Scene


def builtin_scene_path(name: str = "die") -> Path:
    """Path of a built-in scene file, e.g. ``"die"`` or ``"die-colored"``."""
    return Path(str(resources.files(__package__).joinpath(f"{name}.toml")))


def builtin_scene(name: str = "die") -> Scene:
    """The built-in scene ``name``, loaded (``refshade render`` with no scene uses ``"die"``)."""
    from ..scenefile import load_scene

    return load_scene(builtin_scene_path(name))
