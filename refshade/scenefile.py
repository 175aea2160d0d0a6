"""TOML scene files (format 1, ``docs/scene-format.md``) to a :class:`~refshade.scene.Scene`.

The loader only walks the tables and refuses unknown keys; every value is checked by
the dataclass it goes into (:mod:`refshade.scene`, :mod:`refshade.material`, the
shapes), inside :func:`~refshade._checks.checking`, so that each failure names the
file and the key path (``lights[1].spot_cutoff``).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from ._checks import SceneError, checking, choice, integer, join, type_name
from ._paths import MAX_TEXT_BYTES, InputRefused, read_bytes
from .scene import MAX_LIGHTS, Camera, ImageSpec, Light, LightModel, Scene, SceneObject, Shading
from .shapes import SHAPES

__all__ = ["load_scene", "scene_from_dict"]


def _table(value: Any, key: str, source: str, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise SceneError(source, key, f"must be a table, got {type_name(value)}")
    unknown = sorted(str(k) for k in value if k not in allowed)
    if unknown:
        raise SceneError(source, join(key, unknown[0]),
                         f"unknown key (allowed here: {', '.join(sorted(allowed))})")
    return dict(value)


def _keys(cls: type) -> set[str]:
    return {f.name for f in fields(cls)} - {"source", "params"}


def _build(cls: type, value: Any, key: str, source: str) -> Any:
    """``cls`` from a table whose keys are its fields."""
    with checking(source, key):
        return cls(**_table(value, key, source, _keys(cls)))


def _array_of_tables(value: Any, key: str, source: str, limit: int | None = None) -> list[Any]:
    if not isinstance(value, (list, tuple)):
        raise SceneError(source, key, f"must be an array of tables ([[{key}]]), got "
                                      f"{type_name(value)}")
    if limit is not None and len(value) > limit:
        raise SceneError(source, key, f"at most {limit} entries (GL_LIGHT0..GL_LIGHT{limit - 1}), "
                                      f"got {len(value)}")
    return list(value)


def _object(value: Any, key: str, source: str) -> SceneObject:
    """An ``[[objects]]`` table: the object's own keys and its shape's keys side by side."""
    if not isinstance(value, dict):
        raise SceneError(source, key, f"must be a table, got {type_name(value)}")
    default = next(f.default for f in fields(SceneObject) if f.name == "shape")
    shape = SHAPES[choice(tuple(SHAPES))(value.get("shape", default), join(key, "shape"), source)]
    table = _table(value, key, source, _keys(SceneObject) | set(shape.parameters))
    params = {k: table.pop(k) for k in list(table) if k in shape.parameters}
    with checking(source, key):
        return SceneObject(params=params, **table)


def scene_from_dict(data: Any, source: str = "<dict>", *, allow_outside_paths: bool = False) -> Scene:
    """Build and validate a :class:`Scene` from the structure of a TOML scene file.

    ``allow_outside_paths`` lets a mesh ``path`` leave the scene file's folder
    (refused by default, so that a scene file cannot read arbitrary files).

    Raises
    ------
    SceneError
        On any unknown key, wrong type or length, out-of-range or non-finite value.
    """
    source = str(source)
    folder = Path(source).parent if not source.startswith("<") else None
    root = _table(data, "", source, {"format", "name", "image", "camera", "shading", "light_model",
                                     "lights", "objects"})
    integer(1, 1)(root.get("format", 1), "format", source)
    with checking(source, "", allow_outside_paths=allow_outside_paths, folder=folder, loader=True):
        lights = _array_of_tables(root.get("lights", []), "lights", source, MAX_LIGHTS)
        objects = _array_of_tables(root.get("objects", []), "objects", source)
        parts = {
            "image": _build(ImageSpec, root.get("image", {}), "image", source),
            "camera": _build(Camera, root.get("camera", {}), "camera", source),
            "shading": _build(Shading, root.get("shading", {}), "shading", source),
            "light_model": _build(LightModel, root.get("light_model", {}), "light_model", source),
            "lights": tuple(_build(Light, light, f"lights[{i}]", source)
                            for i, light in enumerate(lights)),
            "objects": tuple(_object(obj, f"objects[{i}]", source) for i, obj in enumerate(objects)),
        }
        with checking(source, ""):
            return Scene(source=source, name=root.get("name", ""), **parts)


def load_scene(path: str | os.PathLike[str], *, allow_outside_paths: bool = False) -> Scene:
    """Read a TOML scene file (format 1); see :func:`scene_from_dict` for the options.

    Raises
    ------
    SceneError
        If the file cannot be read, is not UTF-8 TOML, or fails validation; the
        message names the file and the key.
    """
    path = Path(path)
    return scene_from_dict(read_toml(path), source=str(path), allow_outside_paths=allow_outside_paths)


MAX_KEY_PARTS = 64
"""Dotted keys in one TOML key or table header: tomllib's time grows with the square of
their number (100,000 took 26 s), and a scene's deepest key has 3."""


def _deep_keys(text: str) -> int | None:
    """The first line whose key (left of ``=``) or table header has more than
    :data:`MAX_KEY_PARTS` parts, or None."""
    for number, line in enumerate(text.splitlines(), start=1):
        head = line.lstrip()
        key = head if head.startswith("[") else head.split("=", 1)[0]
        if key.count(".") >= MAX_KEY_PARTS:
            return number
    return None


def read_toml(path: Path) -> dict[str, Any]:
    """A UTF-8 TOML file's tables; any failure is a :class:`SceneError` naming the file.

    Only a regular file of at most :data:`refshade._paths.MAX_TEXT_BYTES` is read (a FIFO
    or ``/dev/zero`` given as a scene is refused, never opened for reading)."""
    try:
        raw = read_bytes(path, MAX_TEXT_BYTES, "scene file")
    except InputRefused as exc:
        raise SceneError(str(path), "", f"cannot read the file: {exc}") from None
    try:
        text = raw.decode("utf-8")
        deep = _deep_keys(text)
        if deep is not None:
            raise SceneError(str(path), "", f"line {deep}: a key of more than {MAX_KEY_PARTS} "
                                            "dotted parts is not a scene's")
        return tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise SceneError(str(path), "", f"not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(path), "", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(str(path), "", "not valid TOML: nested too deeply") from None
