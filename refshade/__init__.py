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

from importlib.metadata import PackageNotFoundError, version

from ._checks import SceneError
from ._pipeline import Rendered, render, render_detailed, tessellate
from .image import load_image, save_image, to_8bit
from .material import ColorMaterial, Material
from .mesh import Mesh, vertex_normals
from .scene import Camera, ImageSpec, Light, LightModel, Scene, SceneObject, Shading
from .scenefile import load_scene, scene_from_dict
from .scenes import builtin_scene, builtin_scene_path

try:
    __version__ = version("refshade")
except PackageNotFoundError:          # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "load_scene", "scene_from_dict", "render", "render_detailed", "Rendered", "tessellate",
    "save_image", "load_image",
    "to_8bit", "builtin_scene", "builtin_scene_path", "vertex_normals", "SceneError",
    "Scene", "Camera", "ImageSpec", "Shading", "LightModel", "Light", "Material",
    "ColorMaterial", "SceneObject", "Mesh", "__version__",
]
