"""refshade: the classic lighting and shading equations, as a reference implementation.

The public API is the one of ``scene-format.md``::

    scene = refshade.load_scene("scenes/die.toml")
    image = refshade.render(scene, method="gouraud")
    refshade.save_image(image, "die.png")

The per-term equations live in :mod:`refshade.lighting`.
"""

from ._mesh import Mesh, vertex_normals
from ._scene import (Camera, ColorMaterial, ImageSpec, Light, LightModel, Material, Scene,
                     SceneError, SceneObject, Shading)
from ._scenefile import load_scene, scene_from_dict
from .image import load_image, save_image, to_8bit
from .render import Rendered, render, render_detailed, tessellate
from .scenes import builtin_scene, builtin_scene_path

__all__ = [
    "load_scene", "scene_from_dict", "render", "render_detailed", "Rendered", "tessellate",
    "save_image", "load_image",
    "to_8bit", "builtin_scene", "builtin_scene_path", "vertex_normals", "SceneError",
    "Scene", "Camera", "ImageSpec", "Shading", "LightModel", "Light", "Material",
    "ColorMaterial", "SceneObject", "Mesh",
]
__version__ = "0.1.0"
