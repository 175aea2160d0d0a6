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

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from typing import Unpack

    from .tools.check import Verdict
    from .tools.options import CheckOptions
    from .tools.vertices import VertexVerdict

from ._checks import SceneError
from ._eye_space import matrices, tessellate
from ._pipeline import Rendered, render, render_color_index, render_detailed
from ._version import __version__
from ._warnings import RefshadeWarning
from .image import load_image, save_image, to_8bit
from .material import ColorMaterial, Material
from .mesh import Mesh, vertex_normals
from .scene import Camera, ImageSpec, Light, LightModel, Scene, SceneObject, Shading
from .scenefile import load_scene, scene_from_dict
from .scenes import builtin_scene, builtin_scene_path


def export(scene: Scene | str | os.PathLike[str] | dict[str, Any], folder: str | os.PathLike[str],
           **options: Any) -> list[Path]:
    """Write everything another renderer needs to draw ``scene`` as refshade does (the GL
    state, the meshes raw and as glTF, the reference image, the lit vertices) into
    ``folder``: :func:`refshade.tools.export.export`, loaded on first use so that
    ``import refshade`` stays free of the tools (docs/integrate.md)."""
    from .tools.export import export as write_export

    return write_export(scene, Path(folder), **options)


def check_image(scene: Scene | str | os.PathLike[str], image: Any,
                **options: "Unpack[CheckOptions]") -> "Verdict":
    """Judge ``image`` (a path of a PNG, EXR or ``.npy``, or an array) against refshade's
    render of ``scene`` (a Scene or a scene file's path) as ``refshade check`` does: the
    conformance envelope, and for a failing image the diagnosis (``diagnose=False``: the
    verdict alone). ``options`` are the check's (``tolerance``, ``share``, ``encoding``,
    ``size``, ``ignore_background``, ``strict``, ``alpha``) and the render overrides
    (``method``, ``specular``, ``flat``, ``supersample``); an unknown name or a bad value
    raises :class:`SceneError` naming it. Returns the
    :class:`~refshade.tools.check.Verdict` (``passed``, ``causes``, ``report()``,
    ``as_json()``); loaded on first use, so that ``import refshade`` stays free of the
    tools (docs/api.md)."""
    from .tools.check import check_image as judge
    from .tools.options import overridden, read_options

    given = dict(options)
    diagnose = given.pop("diagnose", True)
    if not isinstance(diagnose, bool):
        raise SceneError("check_image", "diagnose", f"must be true or false, got {diagnose!r}")
    checked, render = read_options(given, "check_image", also=("diagnose",))
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    scene = overridden(scene, render, {k: ("check_image", k) for k in render})
    return judge(scene, image, diagnose=diagnose, **checked)


def check_vertices(scene: Scene | str | os.PathLike[str], vertices: str | os.PathLike[str], *,
                   tolerance: float = 2.0, share: float = 0.999,
                   diagnose: bool = True) -> "VertexVerdict":
    """Judge a renderer's lit vertex colours (a ``.npy``, float32 ``.bin`` or ``.csv`` file
    of V x 3 front or V x 2 x 3 front and back colours, in the scene's vertex order) against
    refshade's, as ``refshade check --vertices`` does; returns the
    :class:`~refshade.tools.vertices.VertexVerdict` (``passed``, ``causes``, ``report()``,
    ``as_json()``). A bad value of ``tolerance`` or ``share`` raises :class:`SceneError`
    naming it, an unreadable file :class:`refshade.tools.check.CheckError`."""
    from .tools.options import read_options
    from .tools.vertices import check_vertices as judge

    checked, _ = read_options({"tolerance": tolerance, "share": share}, "check_vertices")
    if not isinstance(diagnose, bool):
        raise SceneError("check_vertices", "diagnose", f"must be true or false, got {diagnose!r}")
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    return judge(scene, Path(vertices), checked["tolerance"], checked["share"], diagnose=diagnose)


__all__ = [
    "load_scene", "scene_from_dict", "render", "render_detailed", "render_color_index", "Rendered",
    "tessellate",
    "matrices", "export", "check_image", "check_vertices",
    "save_image", "load_image", "RefshadeWarning",
    "to_8bit", "builtin_scene", "builtin_scene_path", "vertex_normals", "SceneError",
    "Scene", "Camera", "ImageSpec", "Shading", "LightModel", "Light", "Material",
    "ColorMaterial", "SceneObject", "Mesh", "__version__",
]
