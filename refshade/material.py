"""``glMaterial`` and ``glColorMaterial``: the surface's colours, checked where they are made.

Defaults are OpenGL 2.1's (table 6.10). A material table in a scene file may use
OpenGL's names or the lecture's vocabulary (:func:`read_material`); both become a
:class:`Material`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ._checks import (
    SceneError,
    checked,
    checking,
    choice,
    colour,
    join,
    number,
    type_name,
    validate_fields,
    vector,
)

RGBA = tuple[float, float, float, float]
BLACK: RGBA = (0.0, 0.0, 0.0, 1.0)
WHITE: RGBA = (1.0, 1.0, 1.0, 1.0)

COLOR_MATERIAL_FACES = ("front", "back", "front_and_back")
COLOR_MATERIAL_MODES = ("emission", "ambient", "diffuse", "specular", "ambient_and_diffuse")


@dataclass(frozen=True)
class Material:
    """``glMaterial`` for one face (OpenGL 2.1, table 6.10 defaults).

    Colours are RGB or RGBA of any finite values; shininess is any finite number >= 0
    (OpenGL accepts 0..128, the lecture's exponents reach 1000).
    """

    ambient: RGBA = checked((0.2, 0.2, 0.2, 1.0), colour)
    diffuse: RGBA = checked((0.8, 0.8, 0.8, 1.0), colour)
    specular: RGBA = checked(BLACK, colour)
    emission: RGBA = checked(BLACK, colour)
    shininess: float = checked(0.0, number(0.0))
    color_indexes: tuple[float, float, float] = checked((0.0, 1.0, 1.0), vector(3))
    """GL_COLOR_INDEXES ``(a_m, d_m, s_m)``: used by colour-index lighting only (OpenGL 2.1,
    section 2.14.5; :mod:`refshade.colorindex`)."""

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class ColorMaterial:
    """``glColorMaterial(face, mode)``; present on an object means GL_COLOR_MATERIAL is enabled."""

    face: str = checked("front_and_back", choice(COLOR_MATERIAL_FACES))
    mode: str = checked("ambient_and_diffuse", choice(COLOR_MATERIAL_MODES))

    def __post_init__(self) -> None:
        validate_fields(self)


LECTURE_KEYS = ("color", "ka", "kd", "ks", "n")
OPENGL_KEYS = ("ambient", "diffuse", "specular", "emission", "shininess")
EITHER_KEYS = ("color_indexes",)
"""Keys that belong to neither vocabulary's colours and go with both."""


def read_material(value: Any, key: str, source: str) -> Material:
    """A material table with ``glMaterial`` keys, or the lecture's ``color, ka, kd, ks, n``.

    The lecture's vocabulary (slide "Tükröző visszaverődés") maps onto OpenGL's as
    ambient = ka*Od, diffuse = kd*Od, specular = ks*(1, 1, 1), shininess = n; the two
    vocabularies are never mixed in one table. A :class:`Material` passes as it is.
    """
    if isinstance(value, Material):
        return value
    table = _table(value, key, source, LECTURE_KEYS + OPENGL_KEYS + EITHER_KEYS)
    either = {k: table.pop(k) for k in EITHER_KEYS if k in table}
    lecture = [k for k in LECTURE_KEYS if k in table]
    opengl = [k for k in OPENGL_KEYS if k in table]
    if lecture and opengl:
        raise SceneError(source, join(key, lecture[0]),
                         f"the lecture's keys ({', '.join(LECTURE_KEYS)}) cannot be mixed with "
                         f"OpenGL's ({opengl[0]} is set too)")
    if lecture:
        unit = number(0.0, 1.0)
        od = vector(3)(table.get("color", (1.0, 1.0, 1.0)), join(key, "color"), source)
        ka, kd, ks = (unit(table.get(k, d), join(key, k), source)
                      for k, d in (("ka", 0.2), ("kd", 0.8), ("ks", 0.0)))
        n = number(0.0)(table.get("n", 0.0), join(key, "n"), source)
        with checking(source, key):
            return Material(ambient=(ka * od[0], ka * od[1], ka * od[2], 1.0),
                            diffuse=(kd * od[0], kd * od[1], kd * od[2], 1.0),
                            specular=(ks, ks, ks, 1.0), shininess=n, **either)
    with checking(source, key):
        return Material(**table, **either)


def read_color_material(value: Any, key: str, source: str) -> ColorMaterial:
    if isinstance(value, ColorMaterial):
        return value
    table = _table(value, key, source, ("face", "mode"))
    with checking(source, key):
        return ColorMaterial(**table)


def _table(value: Any, key: str, source: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    """A table's entries, refusing any key not in ``allowed``."""
    if not isinstance(value, dict):
        raise SceneError(source, key, f"must be a table, got {type_name(value)}")
    unknown = sorted(k for k in value if k not in allowed)
    if unknown:
        raise SceneError(source, join(key, str(unknown[0])),
                         f"unknown key (allowed here: {', '.join(sorted(allowed))})")
    return dict(value)
