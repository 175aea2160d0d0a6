"""The options of a check, defined once.

``refshade check``'s flags, a manifest's keys, the pytest marker's and fixture's keywords
all name the same options and check their values with the same rules:

* the check's own options (:data:`CHECK_OPTIONS`): ``tolerance``, ``share``, ``encoding``,
  ``ignore_background``, ``strict``, ``alpha``, and ``size`` (``"image"`` or
  ``[width, height]``);
* the render overrides (:data:`RENDER_OVERRIDES`): ``method``, ``specular``, ``flat``,
  ``supersample``: the scene drawn as ``refshade render --method ...`` draws it, checked by
  the scene format's own rules (:func:`refshade.with_overrides`).

An unknown name is one line that names it and the nearest valid one.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Any, Literal, TypedDict, get_args

from .._checks import Check, SceneError, boolean, choice, number, vector
from .._pipeline import with_overrides
from ..encoding import ENCODINGS, Encoding
from ..scene import FLAT_MODES, METHODS, SPECULAR_MODELS, FlatMode, Method, Scene, SpecularModel

AlphaMode = Literal["composite", "ignore", "refuse"]
ALPHA_CHOICES: tuple[AlphaMode, ...] = get_args(AlphaMode)
"""What a check does with an image's transparency (:func:`refshade.tools.check.with_alpha`)."""

CHECK_OPTIONS: dict[str, Check] = {
    "tolerance": number(0.0, 255.0), "share": number(0.0, 1.0), "encoding": choice(ENCODINGS),
    "ignore_background": boolean, "strict": boolean, "alpha": choice(ALPHA_CHOICES)}
"""The check's options with a single value each, and the check of that value."""

RENDER_OVERRIDE_VALUES: dict[str, tuple[str, ...] | None] = {
    "method": METHODS, "specular": SPECULAR_MODELS, "flat": FLAT_MODES, "supersample": None}
"""The render overrides a check takes, each with its values (None: a whole number): the
flags ``--method`` ... of ``refshade render`` and ``check`` are made from it."""
RENDER_OVERRIDES = tuple(RENDER_OVERRIDE_VALUES)
"""Their names, as manifest keys, keywords and (``--NAME``) flags."""

OPTION_NAMES = (*CHECK_OPTIONS, "size", *RENDER_OVERRIDES)
"""Every option of a check, as a manifest key and a keyword; the flag is
``--NAME`` with ``_`` written ``-`` (:func:`flag`)."""

class CheckError(ValueError):
    """Bad input to a check (unreadable image, wrong size): a one-line message (re-exported
    by :mod:`refshade.tools.check`; defined here so that the command line catches it without
    importing the check)."""


TOLERANCE_HELP = (
    "A pixel passes when every channel is within TOLERANCE levels of 255 (default 2): Mesa's "
    "fixed-function OpenGL, computing the same equations in float32, stays within 1 level of "
    "refshade on 99.9 %% of the pixels of the OpenGL catalogue, and one more level allows for "
    "a different but correct interpolation order. The object passes when at least SHARE of its "
    "pixels away from the image's edges pass (default 0.999), no region of failing pixels "
    "survives a 3 x 3 erosion and no channel's mean is off by 0.75 levels or more. Pixels "
    "within one pixel of an outline are left out; the background is compared on its own.")
"""The check's ``--tolerance`` and ``--share`` explained (``refshade check -h``): here, with
the other options, so that building the parser does not import the check."""


class CheckOptions(TypedDict, total=False):
    """The keywords of :func:`refshade.check_image` (the check's options and the render
    overrides of :data:`OPTION_NAMES`, with ``diagnose``), typed for a type checker; the
    values are checked at run time as a manifest's are."""

    tolerance: float
    share: float
    encoding: Encoding
    size: tuple[int, int] | Literal["image"]
    ignore_background: bool
    strict: bool
    alpha: AlphaMode
    method: Method
    specular: SpecularModel
    flat: FlatMode
    supersample: int
    diagnose: bool


def flag(name: str) -> str:
    """The command line's flag for the option ``name`` (``ignore_background``:
    ``--ignore-background``)."""
    return "--" + name.replace("_", "-")


def did_you_mean(name: str, known: tuple[str, ...] | list[str]) -> str:
    """`` (did you mean 'tolerance'?)`` for the nearest of ``known``, or empty."""
    close = difflib.get_close_matches(str(name), list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_size(value: Any, key: str, source: str) -> tuple[int, int] | str:
    """``"image"`` (the image's own size) or ``[width, height]`` in whole pixels."""
    if value == "image":
        return "image"
    try:
        w, h = vector(2)(value, key, source)
    except SceneError:
        raise SceneError(source, key, f'must be "image" or [width, height] in whole pixels, '
                                      f"got {value!r}") from None
    if not (w == int(w) and h == int(h) and 1 <= w <= 16384 and 1 <= h <= 16384):
        raise SceneError(source, key, f'must be "image" or [width, height] in whole pixels, got {value!r}')
    return int(w), int(h)


def read_options(given: Mapping[str, Any], source: str, prefix: str = "", *,
                 noun: str = "option", also: tuple[str, ...] = ()
                 ) -> tuple[dict[str, Any], dict[str, Any]]:
    """``given`` split into the check's options (``size`` among them) and the render
    overrides, every value checked; SceneError naming ``source`` and ``prefix + name``
    for an unknown name (with the nearest valid one, ``also`` the caller's own names beside
    the options, ``noun`` what the message calls them) or a bad value. The overrides'
    values are checked where they are applied (:func:`overridden`)."""
    for name in given:
        if name not in OPTION_NAMES and name not in also:
            allowed = (*also, *OPTION_NAMES)
            raise SceneError(source, f"{prefix}{name}", f"unknown {noun}"
                             + did_you_mean(name, allowed) + f"; the {noun}s are {', '.join(allowed)}")
    options = {k: check(given[k], f"{prefix}{k}", source) for k, check in CHECK_OPTIONS.items()
               if k in given}
    if "size" in given:
        options["size"] = check_size(given["size"], f"{prefix}size", source)
    render = {k: given[k] for k in RENDER_OVERRIDES if k in given and given[k] is not None}
    return options, render


def overridden(scene: Scene, render: Mapping[str, Any], named: Mapping[str, tuple[str, str]]) -> Scene:
    """``scene`` with the render overrides applied; a bad value is a SceneError naming where
    it was given: ``named[option] = (source, key)`` (a manifest's key, a marker's keyword),
    or the command line's flag for an option not in ``named``."""
    try:
        return with_overrides(scene, **render)
    except SceneError as exc:
        if exc.source != "<override>":
            raise
        if exc.key in named:
            source, key = named[exc.key]
            raise SceneError(source, key, exc.reason) from None
        raise SceneError("<flag>", flag(exc.key), exc.reason) from None
