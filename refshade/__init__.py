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
from .tools.export import export

__all__ = [
    "load_scene", "scene_from_dict", "render", "render_detailed", "render_color_index", "Rendered",
    "tessellate",
    "matrices", "export",
    "save_image", "load_image", "RefshadeWarning",
    "to_8bit", "builtin_scene", "builtin_scene_path", "vertex_normals", "SceneError",
    "Scene", "Camera", "ImageSpec", "Shading", "LightModel", "Light", "Material",
    "ColorMaterial", "SceneObject", "Mesh", "__version__",
]
