"""The scene model: frozen dataclasses whose defaults are OpenGL's.

Every default here is the one of the OpenGL 2.1 specification (tables 6.9-6.11,
``glLight``, ``glLightModel``, ``glMaterial``) or of ``scene-format.md``; the
file loader in :mod:`refshade._scenefile` fills these from TOML and validates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

RGBA = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

BLACK: RGBA = (0.0, 0.0, 0.0, 1.0)
WHITE: RGBA = (1.0, 1.0, 1.0, 1.0)

METHODS = ("exact", "flat", "gouraud", "phong")
SPECULAR_MODELS = ("blinn", "phong")
FLAT_MODES = ("polygon", "provoking")
CULL_MODES = ("none", "back", "front")
COLOR_MATERIAL_FACES = ("front", "back", "front_and_back")
COLOR_MATERIAL_MODES = ("emission", "ambient", "diffuse", "specular", "ambient_and_diffuse")
MAX_LIGHTS = 8


class SceneError(ValueError):
    """Bad scene input: names the file and the key path of the offending value.

    Attributes
    ----------
    source : str
        The scene file (or ``"<dict>"`` for :func:`refshade.scene_from_dict`).
    key : str
        Dotted key path such as ``lights[1].spot_cutoff``; empty for file-level errors.
    reason : str
        What is wrong, in words.
    """

    def __init__(self, source: str, key: str, reason: str):
        self.source, self.key, self.reason = str(source), key, reason
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Material:
    """``glMaterial`` for one face (OpenGL 2.1, table 6.10 defaults)."""

    ambient: RGBA = (0.2, 0.2, 0.2, 1.0)
    diffuse: RGBA = (0.8, 0.8, 0.8, 1.0)
    specular: RGBA = BLACK
    emission: RGBA = BLACK
    shininess: float = 0.0


@dataclass(frozen=True)
class Light:
    """One ``glLight`` (GL_LIGHTi), position and spot direction in world coordinates.

    The defaults are GL_LIGHT0's; :func:`default_light` gives those of the others.
    """

    position: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 0.0)
    ambient: RGBA = BLACK
    diffuse: RGBA = WHITE
    specular: RGBA = WHITE
    spot_direction: Vec3 = (0.0, 0.0, -1.0)
    spot_exponent: float = 0.0
    spot_cutoff: float = 180.0
    constant_attenuation: float = 1.0
    linear_attenuation: float = 0.0
    quadratic_attenuation: float = 0.0

    @property
    def is_positional(self) -> bool:
        return self.position[3] != 0.0

    @property
    def is_spot(self) -> bool:
        return self.spot_cutoff != 180.0

    @property
    def is_attenuated(self) -> bool:
        """Whether the attenuation factor can differ from 1 (positional, k != (1, 0, 0))."""
        k = (self.constant_attenuation, self.linear_attenuation, self.quadratic_attenuation)
        return self.is_positional and k != (1.0, 0.0, 0.0)


def default_light(index: int) -> Light:
    """OpenGL's default for GL_LIGHT<index>: only GL_LIGHT0 has white diffuse and specular."""
    return Light() if index == 0 else Light(diffuse=BLACK, specular=BLACK)


@dataclass(frozen=True)
class LightModel:
    """``glLightModel``: global ambient, local viewer, two-sided lighting."""

    ambient: RGBA = (0.2, 0.2, 0.2, 1.0)
    local_viewer: bool = False
    two_side: bool = False


@dataclass(frozen=True)
class Camera:
    """``gluLookAt(eye, target, up)`` followed by ``gluPerspective(fovy, aspect, near, far)``."""

    eye: Vec3 = (0.0, 0.0, 5.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fovy: float = 40.0
    near: float = 0.1
    far: float = 100.0


@dataclass(frozen=True)
class ImageSpec:
    width: int = 640
    height: int = 480
    background: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Shading:
    method: str = "phong"
    specular: str = "blinn"
    supersample: int = 1
    flat: str = "polygon"
    cull: str = "none"


@dataclass(frozen=True)
class ColorMaterial:
    """``glColorMaterial(face, mode)``; present on an object means GL_COLOR_MATERIAL is enabled."""

    face: str = "front_and_back"
    mode: str = "ambient_and_diffuse"


@dataclass(frozen=True)
class SceneObject:
    """One object: a shape, its modelling transform and its materials.

    ``params`` holds the shape's own keys (``radius``, ``bevel``, ``positions``...),
    already validated; ``back_material`` defaults to OpenGL's default material,
    since ``glMaterial(GL_FRONT, ...)`` leaves the back face untouched.
    """

    shape: str = "die"
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: tuple[tuple[float, float, float, float], ...] = ()
    scale: Vec3 = (1.0, 1.0, 1.0)
    material: Material = Material()
    back_material: Material = Material()
    color_material: ColorMaterial | None = None
    params: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    name: str = ""


@dataclass(frozen=True)
class Scene:
    image: ImageSpec = ImageSpec()
    camera: Camera = Camera()
    shading: Shading = Shading()
    light_model: LightModel = LightModel()
    lights: tuple[Light, ...] = ()
    objects: tuple[SceneObject, ...] = ()
    source: str = "<dict>"
    name: str = ""
