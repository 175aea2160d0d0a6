"""The scene model: frozen dataclasses whose defaults are OpenGL's, checked when built.

Every default here is the one of the OpenGL 2.1 specification (tables 6.9-6.11,
``glLight``, ``glLightModel``, ``glMaterial``) or of the scene format
(``docs/scene-format.md``). Each class checks its fields in ``__post_init__`` with
the same rules the scene-file loader applies (:mod:`refshade._checks`), so a value
that a file may not hold cannot be built in Python either, and the error reads the
same: ``Light: spot_cutoff: must be in [0, 90] or 180, got 120``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from ._checks import (
    MAX_IMAGE_SIDE,
    MAX_MAGNITUDE,
    MAX_SUPERSAMPLE,
    SceneError,
    boolean,
    checked,
    choice,
    colour,
    instance_of,
    integer,
    join,
    number,
    optional,
    text,
    tuple_of,
    validate_fields,
    vector,
)
from .material import (
    BLACK,
    COLOR_MATERIAL_FACES,
    COLOR_MATERIAL_MODES,
    RGBA,
    WHITE,
    ColorMaterial,
    Material,
    read_color_material,
    read_material,
)
from .shapes import SHAPES
from .transforms import ortho, perspective

__all__ = ["Scene", "ImageSpec", "Camera", "Shading", "LightModel", "Light", "SceneObject",
           "Material", "ColorMaterial", "SceneError", "METHODS", "SPECULAR_MODELS", "FLAT_MODES",
           "CULL_MODES", "MAX_LIGHTS", "COLOR_MATERIAL_FACES", "COLOR_MATERIAL_MODES",
           "default_light"]

Vec3 = tuple[float, float, float]

Method = Literal["exact", "flat", "gouraud", "phong"]
SpecularModel = Literal["blinn", "phong"]
FlatMode = Literal["polygon", "provoking"]
CullMode = Literal["none", "back", "front"]
ColorMode = Literal["rgba", "index"]
EngineName = Literal["auto", "numba", "numpy"]
Precision = Literal["float64", "float32"]
"""The shading options' values as types (the scene format's ``[shading]`` keys); each
tuple below is its type's values, in the order the documents list them."""
METHODS: tuple[Method, ...] = get_args(Method)
SPECULAR_MODELS: tuple[SpecularModel, ...] = get_args(SpecularModel)
FLAT_MODES: tuple[FlatMode, ...] = get_args(FlatMode)
PROJECTIONS = ("perspective", "orthographic")
CULL_MODES: tuple[CullMode, ...] = get_args(CullMode)
COLOR_MODES: tuple[ColorMode, ...] = get_args(ColorMode)
ENGINES: tuple[EngineName, ...] = get_args(EngineName)
PRECISIONS: tuple[Precision, ...] = get_args(Precision)
MAX_LIGHTS = 8


def _position(value: Any, key: str, source: str) -> tuple[float, ...]:
    p = vector(4)(value, key, source)
    if p[3] != 0.0 and abs(p[3]) < 1.0 / MAX_MAGNITUDE:
        raise SceneError(source, f"{key}[3]", f"w must be 0 (directional) or at least "
                                              f"{1 / MAX_MAGNITUDE:g} in magnitude, got {p[3]:g}")
    return p


@dataclass(frozen=True)
class Light:
    """One ``glLight`` (GL_LIGHTi), position and spot direction in world coordinates.

    ``diffuse`` and ``specular`` left as ``None`` take OpenGL's default for the light's
    place in the scene when the :class:`Scene` is built: white for GL_LIGHT0, black
    for the others (OpenGL 2.1, table 6.11), exactly as in a scene file.
    """

    position: tuple[float, float, float, float] = checked((0.0, 0.0, 1.0, 0.0), _position)
    ambient: RGBA = checked(BLACK, colour)
    diffuse: RGBA | None = checked(None, optional(colour))
    specular: RGBA | None = checked(None, optional(colour))
    spot_direction: Vec3 = checked((0.0, 0.0, -1.0), vector(3, nonzero=True))
    spot_exponent: float = checked(0.0, number(0.0, 128.0))
    spot_cutoff: float = checked(180.0, number(0.0, 90.0, also=(180.0,)))
    constant_attenuation: float = checked(1.0, number(0.0))
    linear_attenuation: float = checked(0.0, number(0.0))
    quadratic_attenuation: float = checked(0.0, number(0.0))

    def __post_init__(self) -> None:
        context = validate_fields(self)
        if self.is_positional and not any(self.attenuation):
            raise SceneError(context.source, join(context.path, "constant_attenuation"),
                             "the three attenuation factors cannot all be 0")

    @property
    def attenuation(self) -> tuple[float, float, float]:
        return (self.constant_attenuation, self.linear_attenuation, self.quadratic_attenuation)

    @property
    def is_positional(self) -> bool:
        return self.position[3] != 0.0

    @property
    def is_spot(self) -> bool:
        return self.spot_cutoff != 180.0

    @property
    def is_attenuated(self) -> bool:
        """Whether the attenuation factor can differ from 1 (positional, k != (1, 0, 0))."""
        return self.is_positional and self.attenuation != (1.0, 0.0, 0.0)

    def colour(self, term: str) -> np.ndarray:
        """The light's ``ambient``, ``diffuse`` or ``specular`` RGB as an array (a light in a
        :class:`Scene` has all three; a bare light's unset colours raise ValueError)."""
        value = getattr(self, term)
        if value is None:
            raise ValueError(f"Light.{term} is unset until the light takes its place in a Scene")
        return np.asarray(value[:3], dtype=np.float64)

    def resolved(self, index: int) -> Light:
        """This light as GL_LIGHT<index>: unset diffuse and specular take that light's default."""
        default = WHITE if index == 0 else BLACK
        if self.diffuse is not None and self.specular is not None:
            return self
        return dataclasses.replace(self, diffuse=default if self.diffuse is None else self.diffuse,
                                   specular=default if self.specular is None else self.specular)


def default_light(index: int) -> Light:
    """OpenGL's default for GL_LIGHT<index>: only GL_LIGHT0 has white diffuse and specular."""
    return Light().resolved(index)


@dataclass(frozen=True)
class LightModel:
    """``glLightModel``: global ambient, local viewer, two-sided lighting."""

    ambient: RGBA = checked((0.2, 0.2, 0.2, 1.0), colour)
    local_viewer: bool = checked(False, boolean)
    two_side: bool = checked(False, boolean)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class Camera:
    """``gluLookAt(eye, target, up)`` followed by ``gluPerspective(fovy, aspect, near, far)``,
    or with ``projection = "orthographic"`` by ``glOrtho(-w/2, w/2, -h/2, h/2, near, far)``
    with ``h = height`` (the view volume's full height in eye units; ``fovy`` unused) and
    ``w = h * aspect``. ``light_model.local_viewer`` lights with the direction to the
    eye-coordinate origin under either projection (OpenGL 2.1, 2.14.1)."""

    eye: Vec3 = checked((0.0, 0.0, 5.0), vector(3))
    target: Vec3 = checked((0.0, 0.0, 0.0), vector(3))
    up: Vec3 = checked((0.0, 1.0, 0.0), vector(3, nonzero=True))
    fovy: float = checked(40.0, number(1e-6, 180.0))
    near: float = checked(0.1, number(0.0, lo_open=True))
    far: float = checked(100.0, number(0.0, lo_open=True))
    projection: str = checked("perspective", choice(PROJECTIONS))
    height: float = checked(2.0, number(0.0, lo_open=True))

    @property
    def orthographic(self) -> bool:
        return self.projection == "orthographic"

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """Eye to clip coordinates for an image of ``aspect`` = width / height."""
        if self.orthographic:
            half_h = self.height / 2.0
            return ortho(-half_h * aspect, half_h * aspect, -half_h, half_h, self.near, self.far)
        return perspective(self.fovy, aspect, self.near, self.far)

    def __post_init__(self) -> None:
        context = validate_fields(self)

        def fail(name: str, reason: str) -> SceneError:
            return SceneError(context.source, join(context.path, name), reason)

        forward = np.subtract(self.target, self.eye)
        if not np.any(forward):
            raise fail("target", "must differ from camera.eye")
        if np.linalg.norm(np.cross(forward, self.up)) <= 1e-12 * np.linalg.norm(forward) * \
                np.linalg.norm(self.up):
            raise fail("up", "must not be parallel to the view direction")
        if self.fovy >= 180.0:
            raise fail("fovy", f"must be below 180, got {self.fovy:g}")
        if self.far <= self.near:
            raise fail("far", f"must exceed camera.near ({self.near:g})")


def _background(value: Any, key: str, source: str) -> Vec3:
    rgb = vector(3, 4)(value, key, source)
    return (rgb[0], rgb[1], rgb[2])


@dataclass(frozen=True)
class ImageSpec:
    width: int = checked(640, integer(1, MAX_IMAGE_SIDE))
    height: int = checked(480, integer(1, MAX_IMAGE_SIDE))
    background: Vec3 = checked((0.0, 0.0, 0.0), _background)
    background_index: float = checked(0.0, number())
    """glClearIndex: the index of empty pixels under colour-index lighting."""
    palette: tuple[Vec3, ...] | None = checked(None, optional(tuple_of(_background, limit=1 << 16,
                                                                        what="colours")))
    """The colour map an index image is viewed through (entry = the index's integer part);
    ``None``: a grey ramp from 0 to the largest s_m (:func:`refshade.colorindex.palette_colors`)."""

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class Shading:
    method: Method = checked("phong", choice(METHODS))
    specular: SpecularModel = checked("blinn", choice(SPECULAR_MODELS))
    supersample: int = checked(1, integer(1, MAX_SUPERSAMPLE))
    flat: FlatMode = checked("polygon", choice(FLAT_MODES))
    cull: CullMode = checked("none", choice(CULL_MODES))
    engine: EngineName = checked("auto", choice(ENGINES))
    """``"numpy"`` (the oracle), ``"numba"`` (compiled, in parallel tiles; the same image) or
    ``"auto"``: numba where it is installed."""
    precision: Precision = checked("float64", choice(PRECISIONS))
    """``"float32"``: lighting and interpolation in single precision, as a GPU computes them
    (in the NumPy engine), to see how far float32 moves an image."""
    color_mode: ColorMode = checked("rgba", choice(COLOR_MODES))
    """``"rgba"`` or ``"index"``: colour-index lighting (OpenGL 2.1, section 2.14.5)."""

    def __post_init__(self) -> None:
        validate_fields(self)


def _rotations(value: Any, key: str, source: str) -> tuple[tuple[float, ...], ...]:
    def one(r: Any, k: str, s: str) -> tuple[float, ...]:
        angle_axis = vector(4)(r, k, s)
        if not any(angle_axis[1:]):
            raise SceneError(s, k, "the rotation axis must not be zero")
        return angle_axis

    return tuple_of(one)(value, key, source)


def _nonzero_scale(value: Any, key: str, source: str) -> tuple[float, ...]:
    s = vector(3)(value, key, source)
    if not all(abs(f) >= 1.0 / MAX_MAGNITUDE for f in s):
        raise SceneError(source, key, f"scale factors must be at least {1 / MAX_MAGNITUDE:g} "
                                      "in magnitude (not zero)")
    return s


@dataclass(frozen=True)
class SceneObject:
    """One object: a shape, its modelling transform and its materials.

    ``params`` holds the shape's own keys (``radius``, ``bevel``, ``positions``...):
    the shape (:mod:`refshade.shapes`) checks them and fills in its defaults.
    ``back_material`` defaults to OpenGL's default material, since
    ``glMaterial(GL_FRONT, ...)`` leaves the back face untouched.
    """

    shape: str = checked("die", choice(tuple(SHAPES)))
    translate: Vec3 = checked((0.0, 0.0, 0.0), vector(3))
    rotate: tuple[tuple[float, float, float, float], ...] = checked((), _rotations)
    scale: Vec3 = checked((1.0, 1.0, 1.0), _nonzero_scale)
    material: Material = checked(Material(), instance_of(Material, read_material))
    back_material: Material = checked(Material(), instance_of(Material, read_material))
    color_material: ColorMaterial | None = checked(
        None, optional(instance_of(ColorMaterial, read_color_material)))
    params: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    name: str = checked("", text)

    def __post_init__(self) -> None:
        context = validate_fields(self)
        path = context.path if context.loader else join(context.path, "params")
        object.__setattr__(self, "params", SHAPES[self.shape].read_params(self.params, path,
                                                                          context))


@dataclass(frozen=True)
class Scene:
    image: ImageSpec = checked(ImageSpec(), instance_of(ImageSpec))
    camera: Camera = checked(Camera(), instance_of(Camera))
    shading: Shading = checked(Shading(), instance_of(Shading))
    light_model: LightModel = checked(LightModel(), instance_of(LightModel))
    lights: tuple[Light, ...] = checked((), tuple_of(instance_of(Light), limit=MAX_LIGHTS,
                                                     what="lights (GL_LIGHT0..GL_LIGHT7)"))
    objects: tuple[SceneObject, ...] = checked((), tuple_of(instance_of(SceneObject)))
    source: str = "<dict>"
    name: str = checked("", text)

    def __post_init__(self) -> None:
        validate_fields(self)
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "lights",
                           tuple(light.resolved(i) for i, light in enumerate(self.lights)))

    @property
    def folder(self) -> Path:
        """The folder relative paths in the scene are read from (the working directory
        for a scene not read from a file)."""
        return Path(self.source).parent if not self.source.startswith("<") else Path.cwd()
