"""refshade: the classic lighting and shading equations, as a reference implementation.

The public API is the one of the scene format (``docs/api.md``)::

    scene = refshade.load_scene("scenes/die.toml")
    image = refshade.render(scene, method="gouraud")
    refshade.save_image(image, "die.png")

The per-term equations live in :mod:`refshade.lighting`, the shading methods in
:mod:`refshade.shading`, the shapes in :mod:`refshade.shapes`. The core needs NumPy and
Pillow only; :mod:`refshade.tools` (command line, checking, reports) and
:mod:`refshade.peers` (other renderers) are imported only when used.
"""

import os
from pathlib import Path
from typing import Any

from ._checks import SceneError
from ._pipeline import Rendered, matrices, render, render_color_index, render_detailed, tessellate
from ._version import __version__
from ._warnings import RefshadeWarning
from .image import load_image, save_image, to_8bit
from .material import ColorMaterial, Material
from .mesh import Mesh, vertex_normals
from .scene import Camera, ImageSpec, Light, LightModel, Scene, SceneObject, Shading
from .scenefile import load_scene, scene_from_dict
from .scenes import builtin_scene, builtin_scene_path


def export(scene: Scene | str | os.PathLike[str] | dict[str, Any], folder: str | os.PathLike[str],
           **options: Any) -> list[Path]:
    """Write everything another renderer needs to draw ``scene`` as refshade does (the GL
    state, the meshes raw and as glTF, the reference image, the lit vertices) into
    ``folder``: :func:`refshade.tools.export.export`, loaded on first use so that
    ``import refshade`` stays free of the tools (docs/integrate.md)."""
    from .tools.export import export as write_export

    return write_export(scene, Path(folder), **options)


__all__ = [
    "load_scene", "scene_from_dict", "render", "render_detailed", "render_color_index", "Rendered",
    "tessellate",
    "matrices", "export",
    "save_image", "load_image", "RefshadeWarning",
    "to_8bit", "builtin_scene", "builtin_scene_path", "vertex_normals", "SceneError",
    "Scene", "Camera", "ImageSpec", "Shading", "LightModel", "Light", "Material",
    "ColorMaterial", "SceneObject", "Mesh", "__version__",
]
