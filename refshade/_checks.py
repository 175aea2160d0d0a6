"""Value checks shared by every way a scene is made: files, dicts, overrides, dataclasses.

A check is a function ``(value, key, source) -> normalised value`` that raises
:class:`SceneError` naming the source and the key path. The scene dataclasses run
the checks of their fields in ``__post_init__``; the file loader runs the same
dataclasses inside :func:`checking`, which tells them which file and key path they
are being read from, so that one rule gives one message wherever a value comes
from. This module imports nothing from the rest of refshade (a leaf).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import json
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

MAX_MAGNITUDE = 1e30
"""Every number in a scene is finite and at most this in magnitude, so that products of
colours, distances and attenuation factors stay finite in float64 (no inf, no inf * 0)."""
MAX_IMAGE_SIDE = 16384
MAX_SUPERSAMPLE = 16
MAX_SUBDIVISIONS = 512

Check = Callable[[Any, str, str], Any]


class SceneError(ValueError):
    """Bad scene input: names the file and the key path of the offending value.

    Attributes
    ----------
    source : str
        The scene file, ``"<dict>"`` for :func:`refshade.scene_from_dict`,
        ``"<override>"`` for keyword overrides, or the class name for a dataclass
        built directly (``Light``).
    key : str
        Dotted key path such as ``lights[1].spot_cutoff``; empty for file-level errors.
    reason : str
        What is wrong, in words.
    """

    def __init__(self, source: str, key: str, reason: str):
        self.source, self.key, self.reason = str(source), key, reason
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(f"{where}: {reason}")


# -- where a value is being read from ---------------------------------------------------

@dataclass(frozen=True)
class Context:
    """The source and key path that error messages name, and the loader's options.

    ``loader`` is true while the scene-file loader builds (shape keys then sit in the
    object's own table); ``folder`` is where relative paths are read from (None: the
    working directory); outside paths are refused only when the loader says so.
    """

    source: str
    path: str = ""
    allow_outside_paths: bool = True
    folder: Path | None = None
    loader: bool = False


_CONTEXT: contextvars.ContextVar[Context | None] = contextvars.ContextVar("refshade_checks",
                                                                           default=None)


@contextlib.contextmanager
def checking(source: str, path: str = "", **options: Any) -> Iterator[Context]:
    """Dataclasses built inside this block report errors as ``source: path.key``; the
    options (``allow_outside_paths``, ``folder``, ``loader``) are inherited from the
    enclosing block unless given."""
    outer = _CONTEXT.get()
    inherited = {} if outer is None else {"allow_outside_paths": outer.allow_outside_paths,
                                          "folder": outer.folder, "loader": outer.loader}
    context = Context(source=str(source), path=path, **{**inherited, **options})
    token = _CONTEXT.set(context)
    try:
        yield context
    finally:
        _CONTEXT.reset(token)


def current_context(default_source: str) -> Context:
    """The innermost :func:`checking` block, or ``default_source`` with an empty path."""
    return _CONTEXT.get() or Context(source=default_source)


def join(path: str, name: str) -> str:
    shown = name if name.replace("_", "").replace("-", "").isalnum() else json.dumps(name)
    return f"{path}.{shown}" if path else shown


def validate_fields(instance: Any) -> Context:
    """Run each field's ``metadata["check"]`` and store the normalised value (frozen-safe)."""
    context = current_context(type(instance).__name__)
    for f in dataclasses.fields(instance):
        check = f.metadata.get("check")
        if check is not None:
            value = check(getattr(instance, f.name), join(context.path, f.name), context.source)
            object.__setattr__(instance, f.name, value)
    return context


def checked(default: Any, check: Check) -> Any:
    """A dataclass field whose values pass ``check``."""
    return dataclasses.field(default=default, metadata={"check": check})


# -- the checks ------------------------------------------------------------------------

def type_name(value: Any) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
             list: "an array", tuple: "an array", dict: "a table"}
    return names.get(type(value), type(value).__name__)


def is_number(value: Any) -> bool:
    """An int or float (NumPy's too), not a boolean."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def is_sequence(value: Any) -> bool:
    return isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim == 1)


def number(lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
           also: tuple[float, ...] = ()) -> Check:
    """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``), or one of ``also``."""

    def check(value: Any, key: str, source: str) -> float:
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value[()]
        if not is_number(value):
            raise SceneError(source, key, f"must be a number, got {type_name(value)}")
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
            raise SceneError(source, key, f"must be in {left}{lo:g}, {hi:g}]{extra}, got {x:g}")
        return x

    return check


def integer(lo: int, hi: int) -> Check:
    def check(value: Any, key: str, source: str) -> int:
        if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
            raise SceneError(source, key, f"must be an integer, got {type_name(value)}")
        if not lo <= value <= hi:
            raise SceneError(source, key, f"must be in [{lo}, {hi}], got {value}")
        return int(value)

    return check


def boolean(value: Any, key: str, source: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise SceneError(source, key, f"must be true or false, got {type_name(value)}")
    return bool(value)


def text(value: Any, key: str, source: str) -> str:
    if not isinstance(value, str):
        raise SceneError(source, key, f"must be a string, got {type_name(value)}")
    return value


def path_text(value: Any, key: str, source: str) -> str:
    """A file path: a string or a ``pathlib.Path``."""
    return str(value) if isinstance(value, Path) else text(value, key, source)


def choice(options: tuple[str, ...]) -> Check:
    def check(value: Any, key: str, source: str) -> str:
        if not isinstance(value, str) or value not in options:
            shown = json.dumps(value) if isinstance(value, str) else type_name(value)
            raise SceneError(source, key, f"must be one of {', '.join(options)}; got {shown}")
        return value

    return check


def _lengths(lengths: tuple[int, ...]) -> str:
    return " or ".join(str(n) for n in lengths)


def vector(*lengths: int, nonzero: bool = False) -> Check:
    """A list, tuple or 1-D array of finite numbers whose length is one of ``lengths``."""

    def check(value: Any, key: str, source: str) -> tuple[float, ...]:
        if not is_sequence(value):
            raise SceneError(source, key, f"must be an array of {_lengths(lengths)} numbers, "
                                          f"got {type_name(value)}")
        if len(value) not in lengths:
            raise SceneError(source, key, f"must have {_lengths(lengths)} numbers, got {len(value)}")
        out = tuple(number()(v, f"{key}[{i}]", source) for i, v in enumerate(value))
        if nonzero and not any(out):
            raise SceneError(source, key, "must not be the zero vector")
        return out

    return check


def colour(value: Any, key: str, source: str) -> tuple[float, float, float, float]:
    """RGB or RGBA, any finite values (OpenGL clamps only the lit result)."""
    rgba = vector(3, 4)(value, key, source)
    return (rgba[0], rgba[1], rgba[2], rgba[3] if len(rgba) == 4 else 1.0)


def optional(check: Check) -> Check:
    def maybe(value: Any, key: str, source: str) -> Any:
        return None if value is None else check(value, key, source)

    return maybe


def instance_of(cls: type, reader: Check | None = None) -> Check:
    """An instance of ``cls``; other values go through ``reader`` (a table to a dataclass)."""

    def check(value: Any, key: str, source: str) -> Any:
        if isinstance(value, cls):
            return value
        if reader is not None:
            return reader(value, key, source)
        raise SceneError(source, key, f"must be a {cls.__name__}, got {type_name(value)}")

    return check


def tuple_of(item: Check, *, limit: int | None = None, what: str = "entries") -> Check:
    def check(value: Any, key: str, source: str) -> tuple[Any, ...]:
        if not isinstance(value, (list, tuple)):
            raise SceneError(source, key, f"must be an array, got {type_name(value)}")
        if limit is not None and len(value) > limit:
            raise SceneError(source, key, f"at most {limit} {what}, got {len(value)}")
        return tuple(item(v, f"{key}[{i}]", source) for i, v in enumerate(value))

    return check


def array_of(width: int, dtype: type, *, min_rows: int = 1, alt_width: int | None = None) -> Check:
    """A rectangular array of rows of ``width`` numbers (nested lists or a NumPy array).

    With ``alt_width``, rows may also have that length; they are padded with 1
    (RGB rows of a colour array become RGBA with alpha 1). Returns a read-only array.
    """
    widths = (width,) if alt_width is None else (width, alt_width)
    kind = (f"a finite number of magnitude at most {MAX_MAGNITUDE:g}" if dtype is float
            else "an integer")

    def check(value: Any, key: str, source: str) -> np.ndarray:
        if isinstance(value, np.ndarray):
            array = value
        elif isinstance(value, (list, tuple)):
            for i, row in enumerate(value):
                if not is_sequence(row) or len(row) not in widths:
                    raise SceneError(source, f"{key}[{i}]",
                                     f"must be an array of {_lengths(widths)} numbers")
                for j, x in enumerate(row):
                    ok = (is_number(x) and abs(x) <= MAX_MAGNITUDE) if dtype is float else (
                        isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))
                        and abs(int(x)) < 2**62)
                    if not ok:
                        raise SceneError(source, f"{key}[{i}][{j}]", f"must be {kind}, got {x!r}")
            if alt_width is not None:
                value = [list(row) + [1.0] * (width - len(row)) for row in value]
            array = np.array(value, dtype=np.float64 if dtype is float else np.int64)
        else:
            raise SceneError(source, key, f"must be an array, got {type_name(value)}")
        if array.ndim != 2 or array.shape[1] not in widths:
            if array.ndim == 1 and len(array) == 0:
                array = array.reshape(0, width)
            else:
                raise SceneError(source, key, f"must be rows of {_lengths(widths)} numbers, "
                                              f"got an array of shape {array.shape}")
        if len(array) < min_rows:
            raise SceneError(source, key, f"must have at least {min_rows} rows, got {len(array)}")
        if dtype is float:
            if array.dtype.kind not in "fiu":
                raise SceneError(source, key, f"must hold numbers, got dtype {array.dtype}")
            array = np.asarray(array, dtype=np.float64)
            bad = ~(np.isfinite(array) & (np.abs(array) <= MAX_MAGNITUDE))
        else:
            if array.dtype.kind not in "iu":
                raise SceneError(source, key, f"must hold integers, got dtype {array.dtype}")
            array = np.asarray(array, dtype=np.int64)
            bad = np.zeros(array.shape, dtype=bool)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise SceneError(source, f"{key}[{i}][{j}]", f"must be {kind}, got {array[i, j]!r}")
        if array.shape[1] < width:
            array = np.concatenate([array, np.ones((len(array), width - array.shape[1]))], axis=1)
        if array.flags.writeable:
            array = array.copy() if array is value else array
            array.setflags(write=False)
        return array

    return check
