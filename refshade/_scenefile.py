"""TOML scene files (format 1, ``scene-format.md``) to :class:`~refshade._scene.Scene`.

Validation lives here, next to each key it guards: every key is checked for type,
length and range, every unknown key is refused, and each failure raises
:class:`SceneError` naming the file and the key path (``lights[1].spot_cutoff``).
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._scene import (
    COLOR_MATERIAL_FACES,
    COLOR_MATERIAL_MODES,
    CULL_MODES,
    FLAT_MODES,
    MAX_LIGHTS,
    METHODS,
    SPECULAR_MODELS,
    Camera,
    ColorMaterial,
    ImageSpec,
    Light,
    LightModel,
    Material,
    Scene,
    SceneError,
    SceneObject,
    Shading,
    default_light,
)

MAX_IMAGE_SIDE = 16384
MAX_MAGNITUDE = 1e30
"""Every number in a scene is finite and at most this in magnitude, so that products of
colours, distances and attenuation factors stay finite in float64 (no inf, no inf * 0)."""
MAX_SUPERSAMPLE = 16
MAX_SUBDIVISIONS = 512

Check = Callable[[Any, str, str], Any]
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _Table:
    """A TOML table being read: tracks the keys used so that leftovers are refused."""

    def __init__(self, data: Any, path: str, source: str):
        if not isinstance(data, dict):
            raise SceneError(source, path, f"must be a table, got {_type_name(data)}")
        self.data, self.path, self.source = data, path, source
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        shown = name if _BARE_KEY.match(name) else json.dumps(name)
        return f"{self.path}.{shown}" if self.path else shown

    def get(self, name: str, default: Any, check: Check) -> Any:
        self.used.add(name)
        if name not in self.data:
            return default
        return check(self.data[name], self.key(name), self.source)

    def has(self, name: str) -> bool:
        return name in self.data

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            allowed = ", ".join(sorted(self.used))
            raise SceneError(self.source, self.key(unknown[0]),
                             f"unknown key (allowed here: {allowed})")


# -- value checks: each takes (value, key path, source) ---------------------------

def number(lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
           also: tuple[float, ...] = ()) -> Check:
    """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``), or one of ``also``."""

    def check(value: Any, key: str, source: str) -> float:
        if not _is_number(value):
            raise SceneError(source, key, f"must be a number, got {_type_name(value)}")
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise SceneError(source, key, f"must be finite, got {value}")
        if abs(x) > MAX_MAGNITUDE:
            raise SceneError(source, key, f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {x:g}")
        if x in also:
            return x
        below = x <= lo if lo_open else x < lo
        if below or x > hi:
            left = "(" if lo_open else "["
            extra = "".join(f" or {a:g}" for a in also)
            raise SceneError(source, key, f"must be in {left}{lo:g}, {hi:g}]{extra}, got {value:g}")
        return x

    return check


def integer(lo: int, hi: int) -> Check:
    def check(value: Any, key: str, source: str) -> int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise SceneError(source, key, f"must be an integer, got {_type_name(value)}")
        if not lo <= value <= hi:
            raise SceneError(source, key, f"must be in [{lo}, {hi}], got {value}")
        return value

    return check


def boolean(value: Any, key: str, source: str) -> bool:
    if not isinstance(value, bool):
        raise SceneError(source, key, f"must be true or false, got {_type_name(value)}")
    return value


def text(value: Any, key: str, source: str) -> str:
    if not isinstance(value, str):
        raise SceneError(source, key, f"must be a string, got {_type_name(value)}")
    return value


def choice(options: tuple[str, ...]) -> Check:
    def check(value: Any, key: str, source: str) -> str:
        if not isinstance(value, str) or value not in options:
            shown = json.dumps(value) if isinstance(value, str) else _type_name(value)
            raise SceneError(source, key, f"must be one of {', '.join(options)}; got {shown}")
        return value

    return check


def vector(*lengths: int, nonzero: bool = False) -> Check:
    """A list of finite numbers whose length is one of ``lengths``."""

    def check(value: Any, key: str, source: str) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise SceneError(source, key, f"must be an array of {_lengths(lengths)} numbers, "
                                          f"got {_type_name(value)}")
        if len(value) not in lengths:
            raise SceneError(source, key, f"must have {_lengths(lengths)} numbers, got {len(value)}")
        out = tuple(number()(v, f"{key}[{i}]", source) for i, v in enumerate(value))
        if nonzero and not any(out):
            raise SceneError(source, key, "must not be the zero vector")
        return out

    return check


def _lengths(lengths: tuple[int, ...]) -> str:
    return " or ".join(str(n) for n in lengths)


def colour(value: Any, key: str, source: str) -> tuple[float, float, float, float]:
    """RGB or RGBA, any finite values (OpenGL clamps only the lit result)."""
    rgba = vector(3, 4)(value, key, source)
    return rgba if len(rgba) == 4 else (*rgba, 1.0)


def array_of(shape_tail: tuple[int, ...], dtype: type, *, min_rows: int = 1,
             alt_tail: tuple[int, ...] | None = None) -> Check:
    """A rectangular array (rows of ``shape_tail`` numbers) as a NumPy array.

    With ``alt_tail``, rows may also have that length; they are padded with 1
    (RGB rows of a colour array become RGBA with alpha 1).
    """

    def check(value: Any, key: str, source: str) -> np.ndarray:
        if not isinstance(value, list):
            raise SceneError(source, key, f"must be an array, got {_type_name(value)}")
        if len(value) < min_rows:
            raise SceneError(source, key, f"must have at least {min_rows} rows, got {len(value)}")
        tails = [shape_tail] + ([alt_tail] if alt_tail else [])
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) not in [t[0] for t in tails]:
                want = " or ".join(str(t[0]) for t in tails)
                raise SceneError(source, f"{key}[{i}]", f"must be an array of {want} numbers")
            for j, x in enumerate(row):
                ok = (_is_number(x) and abs(x) <= MAX_MAGNITUDE) if dtype is float else (
                    isinstance(x, int) and not isinstance(x, bool) and abs(x) < 2**62)
                if not ok:
                    kind = (f"a finite number of magnitude at most {MAX_MAGNITUDE:g}"
                            if dtype is float else "an integer")
                    raise SceneError(source, f"{key}[{i}][{j}]", f"must be {kind}, got {x!r}")
        if alt_tail:
            value = [row + [1.0] * (shape_tail[0] - len(row)) for row in value]
        return np.array(value, dtype=np.float64 if dtype is float else np.int64)

    return check


# -- tables -----------------------------------------------------------------------

LECTURE_KEYS = ("color", "ka", "kd", "ks", "n")
OPENGL_KEYS = ("ambient", "diffuse", "specular", "emission", "shininess")
unit = number(0.0, 1.0)
shininess = number(0.0)


def read_material(data: Any, path: str, source: str, default: Material = Material()) -> Material:
    """``glMaterial`` keys, or the lecture's ``color, ka, kd, ks, n`` (never both).

    The lecture's vocabulary (slide "Tükröző visszaverődés") maps onto OpenGL's as
    ambient = ka*Od, diffuse = kd*Od, specular = ks*(1, 1, 1), shininess = n.
    """
    table = _Table(data, path, source)
    lecture = [k for k in LECTURE_KEYS if table.has(k)]
    opengl = [k for k in OPENGL_KEYS if table.has(k)]
    if lecture and opengl:
        raise SceneError(source, table.key(lecture[0]),
                         f"the lecture's keys ({', '.join(LECTURE_KEYS)}) cannot be mixed with "
                         f"OpenGL's ({opengl[0]} is set too)")
    if lecture:
        od = table.get("color", (1.0, 1.0, 1.0), vector(3))
        ka = table.get("ka", 0.2, unit)
        kd = table.get("kd", 0.8, unit)
        ks = table.get("ks", 0.0, unit)
        n = table.get("n", 0.0, shininess)
        table.finish()
        return Material(ambient=(*(ka * c for c in od), 1.0),
                        diffuse=(*(kd * c for c in od), 1.0),
                        specular=(ks, ks, ks, 1.0), emission=(0.0, 0.0, 0.0, 1.0), shininess=n)
    material = Material(
        ambient=table.get("ambient", default.ambient, colour),
        diffuse=table.get("diffuse", default.diffuse, colour),
        specular=table.get("specular", default.specular, colour),
        emission=table.get("emission", default.emission, colour),
        shininess=table.get("shininess", default.shininess, shininess),
    )
    for k in LECTURE_KEYS:
        table.used.add(k)
    table.finish()
    return material


def read_light(data: Any, path: str, source: str, index: int) -> Light:
    table = _Table(data, path, source)
    d = default_light(index)
    light = Light(
        position=table.get("position", d.position, vector(4)),
        ambient=table.get("ambient", d.ambient, colour),
        diffuse=table.get("diffuse", d.diffuse, colour),
        specular=table.get("specular", d.specular, colour),
        spot_direction=table.get("spot_direction", d.spot_direction, vector(3, nonzero=True)),
        spot_exponent=table.get("spot_exponent", d.spot_exponent, number(0.0, 128.0)),
        spot_cutoff=table.get("spot_cutoff", d.spot_cutoff, number(0.0, 90.0, also=(180.0,))),
        constant_attenuation=table.get("constant_attenuation", d.constant_attenuation, number(0.0)),
        linear_attenuation=table.get("linear_attenuation", d.linear_attenuation, number(0.0)),
        quadratic_attenuation=table.get("quadratic_attenuation", d.quadratic_attenuation,
                                        number(0.0)),
    )
    table.finish()
    w = light.position[3]
    if w != 0.0 and abs(w) < 1.0 / MAX_MAGNITUDE:
        raise SceneError(source, table.key("position") + "[3]",
                         f"w must be 0 (directional) or at least {1 / MAX_MAGNITUDE:g} in magnitude, "
                         f"got {w:g}")
    k = (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation)
    if light.is_positional and not any(k):
        raise SceneError(source, table.key("constant_attenuation"),
                         "the three attenuation factors cannot all be 0")
    return light


def read_camera(data: Any, source: str) -> Camera:
    table = _Table(data, "camera", source)
    d = Camera()
    camera = Camera(
        eye=table.get("eye", d.eye, vector(3)),
        target=table.get("target", d.target, vector(3)),
        up=table.get("up", d.up, vector(3, nonzero=True)),
        fovy=table.get("fovy", d.fovy, number(1e-6, 180.0)),
        near=table.get("near", d.near, number(0.0, lo_open=True)),
        far=table.get("far", d.far, number(0.0, lo_open=True)),
    )
    table.finish()
    forward = np.subtract(camera.target, camera.eye)
    if not np.any(forward):
        raise SceneError(source, "camera.target", "must differ from camera.eye")
    if np.linalg.norm(np.cross(forward, camera.up)) <= 1e-12 * np.linalg.norm(forward) * \
            np.linalg.norm(camera.up):
        raise SceneError(source, "camera.up", "must not be parallel to the view direction")
    if camera.fovy >= 180.0:
        raise SceneError(source, "camera.fovy", f"must be below 180, got {camera.fovy:g}")
    if camera.far <= camera.near:
        raise SceneError(source, "camera.far", f"must exceed camera.near ({camera.near:g})")
    return camera


def read_shading(data: Any, source: str) -> Shading:
    table = _Table(data, "shading", source)
    d = Shading()
    shading = Shading(
        method=table.get("method", d.method, choice(METHODS)),
        specular=table.get("specular", d.specular, choice(SPECULAR_MODELS)),
        supersample=table.get("supersample", d.supersample, integer(1, MAX_SUPERSAMPLE)),
        flat=table.get("flat", d.flat, choice(FLAT_MODES)),
        cull=table.get("cull", d.cull, choice(CULL_MODES)),
    )
    table.finish()
    return shading


def _rotations(value: Any, key: str, source: str) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list):
        raise SceneError(source, key, f"must be an array of [angle, x, y, z], got {_type_name(value)}")
    rotations = []
    for i, r in enumerate(value):
        angle, *axis = vector(4)(r, f"{key}[{i}]", source)
        if not any(axis):
            raise SceneError(source, f"{key}[{i}]", "the rotation axis must not be zero")
        rotations.append((angle, *axis))
    return tuple(rotations)


def _nonzero_scale(value: Any, key: str, source: str) -> tuple[float, ...]:
    s = vector(3)(value, key, source)
    if not all(abs(f) >= 1.0 / MAX_MAGNITUDE for f in s):
        raise SceneError(source, key, f"scale factors must be at least {1 / MAX_MAGNITUDE:g} "
                                      "in magnitude (not zero)")
    return s


def read_color_material(data: Any, path: str, source: str) -> ColorMaterial:
    table = _Table(data, path, source)
    d = ColorMaterial()
    cm = ColorMaterial(face=table.get("face", d.face, choice(COLOR_MATERIAL_FACES)),
                       mode=table.get("mode", d.mode, choice(COLOR_MATERIAL_MODES)))
    table.finish()
    return cm


def _shape_params(table: _Table, shape: str) -> dict[str, Any]:
    """Read the keys that belong to ``shape`` (defaults in :mod:`refshade.shapes`)."""
    from .shapes import SHAPE_PARAMETERS

    source, params = table.source, {}
    for name, check in SHAPE_PARAMETERS[shape].items():
        if table.has(name):
            if check == "material":
                params[name] = read_material(table.data[name], table.key(name), source)
            elif check == "materials6":
                params[name] = _six_materials(table.data[name], table.key(name), source)
            else:
                params[name] = table.get(name, None, check)
        table.used.add(name)
    return params


def _six_materials(value: Any, key: str, source: str) -> tuple[Material, ...]:
    if not isinstance(value, list) or len(value) != 6:
        got = f"{len(value)} entries" if isinstance(value, list) else _type_name(value)
        raise SceneError(source, key, f"must be an array of 6 material tables (faces 1..6), got {got}")
    return tuple(read_material(m, f"{key}[{i}]", source) for i, m in enumerate(value))


def read_object(data: Any, path: str, source: str, allow_outside_paths: bool = False) -> SceneObject:
    from .shapes import SHAPE_PARAMETERS, check_shape_params

    table = _Table(data, path, source)
    shape = table.get("shape", "die", choice(tuple(SHAPE_PARAMETERS)))
    obj = SceneObject(
        shape=shape,
        name=table.get("name", "", text),
        translate=table.get("translate", (0.0, 0.0, 0.0), vector(3)),
        rotate=table.get("rotate", (), _rotations),
        scale=table.get("scale", (1.0, 1.0, 1.0), _nonzero_scale),
        material=table.get("material", Material(),
                           lambda v, k, s: read_material(v, k, s)),
        back_material=table.get("back_material", Material(),
                                lambda v, k, s: read_material(v, k, s)),
        color_material=table.get("color_material", None, read_color_material),
        params=_shape_params(table, shape),
    )
    table.finish()
    check_shape_params(obj, path, source, allow_outside_paths)
    return obj


def _table_array(value: Any, key: str, source: str, limit: int | None = None) -> list:
    if not isinstance(value, list):
        raise SceneError(source, key, f"must be an array of tables ([[{key}]]), got {_type_name(value)}")
    if limit is not None and len(value) > limit:
        raise SceneError(source, key, f"at most {limit} entries (GL_LIGHT0..GL_LIGHT{limit - 1}), "
                                      f"got {len(value)}")
    return value


def scene_from_dict(data: Any, source: str = "<dict>", *, allow_outside_paths: bool = False) -> Scene:
    """Build and validate a :class:`Scene` from the structure of a TOML scene file.

    ``allow_outside_paths`` lets a mesh ``path`` leave the scene file's folder
    (refused by default, so that a scene file cannot read arbitrary files).

    Raises
    ------
    SceneError
        On any unknown key, wrong type or length, out-of-range or non-finite value.
    """
    root = _Table(data, "", str(source))
    root.get("format", 1, integer(1, 1))
    name = root.get("name", "", text)
    image_t = _Table(root.get("image", {}, lambda v, k, s: v), "image", source)
    d = ImageSpec()
    image = ImageSpec(
        width=image_t.get("width", d.width, integer(1, MAX_IMAGE_SIDE)),
        height=image_t.get("height", d.height, integer(1, MAX_IMAGE_SIDE)),
        background=image_t.get("background", d.background, vector(3, 4))[:3],
    )
    image_t.finish()
    camera = read_camera(root.get("camera", {}, lambda v, k, s: v), source)
    shading = read_shading(root.get("shading", {}, lambda v, k, s: v), source)
    lm_t = _Table(root.get("light_model", {}, lambda v, k, s: v), "light_model", source)
    lm_d = LightModel()
    light_model = LightModel(
        ambient=lm_t.get("ambient", lm_d.ambient, colour),
        local_viewer=lm_t.get("local_viewer", lm_d.local_viewer, boolean),
        two_side=lm_t.get("two_side", lm_d.two_side, boolean),
    )
    lm_t.finish()
    lights_data = root.get("lights", [], lambda v, k, s: _table_array(v, k, s, MAX_LIGHTS))
    lights = tuple(read_light(l, f"lights[{i}]", source, i) for i, l in enumerate(lights_data))
    objects_data = root.get("objects", [], _table_array)
    objects = tuple(read_object(o, f"objects[{i}]", source, allow_outside_paths)
                    for i, o in enumerate(objects_data))
    root.finish()
    return Scene(image=image, camera=camera, shading=shading, light_model=light_model,
                 lights=lights, objects=objects, source=str(source), name=name)


def load_scene(path: str | Path, *, allow_outside_paths: bool = False) -> Scene:
    """Read a TOML scene file (format 1); see :func:`scene_from_dict` for the options.

    Raises
    ------
    SceneError
        If the file cannot be read, is not UTF-8 TOML, or fails validation; the
        message names the file and the key.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(str(path), "", f"cannot read the file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise SceneError(str(path), "", f"not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(path), "", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(str(path), "", "not valid TOML: nested too deeply") from None
    return scene_from_dict(data, source=str(path), allow_outside_paths=allow_outside_paths)
