"""The pipeline on one page: scene -> meshes -> eye space -> fragments -> colours -> image.

    tessellate(scene)              world-space meshes, one per object
    prepare(scene, meshes)         eye space, materials as arrays, lights in eye space
    rasterize(clip, faces, ...)    the visible fragment of each pixel
    flat / gouraud / phong         a colour per fragment
    box filter                     supersampled pixels averaged
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import os
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import SceneError, checking
from ._exact import trace
from ._limits import check_memory
from ._progress import part, report
from ._raster import Fragments, Frame, setup_triangles
from .colorindex import palette_colors
from .lighting import EyeLight, normalize
from .material import Material
from .mesh import Mesh
from .scene import Scene, SceneObject
from .shading import (
    COLOR_MODES,
    MaterialTable,
    ShadingInput,
    distinct,
    exact_shading,
    face_colors,
    flat_shading,
    gouraud_shading,
    interpolate,
    lit_vertices,
    phong_shading,
)
from .shapes import SHAPES
from .transforms import apply_linear, apply_point, homogeneous, look_at, model_matrix, normal_matrix


def tessellate(scene: SceneLike) -> list[Mesh]:
    """One :class:`Mesh` per object, in world coordinates, in the scene's order.

    Meshes are memoised per object content (a small LRU cache), so that rendering
    the same scene again skips tessellation as a GPU renderer keeps its buffers; their
    arrays are read-only (copy them to modify).
    """
    scene = as_scene(scene)
    check_memory(scene, image=False)
    return [_object_in_world(_fingerprint(obj), obj, scene.source, f"objects[{i}]")
            for i, obj in enumerate(scene.objects)]


def _fingerprint(obj: SceneObject) -> tuple[Any, ...]:
    """Everything a tessellation depends on, hashable (arrays by shape and bytes)."""
    def frozen(value: Any) -> Any:
        if isinstance(value, Path):              # a mesh file: changes when the file does
            stat = value.stat()
            return (str(value), stat.st_mtime_ns, stat.st_size)
        if isinstance(value, np.ndarray):
            return (value.shape, value.dtype.str, value.tobytes())
        if isinstance(value, (list, tuple)):
            return tuple(frozen(v) for v in value)
        return value if not isinstance(value, dict) else tuple(
            (k, frozen(v)) for k, v in sorted(value.items()))

    return (obj, frozen(obj.params))


def transform_mesh(mesh: Mesh, obj: SceneObject) -> Mesh:
    """Apply the object's modelling transform; normals by the inverse transpose, renormalised.

    A mirroring transform (negative determinant) reverses the winding so that
    faces stay counter-clockwise seen from the front.
    """
    m = model_matrix(obj.translate, obj.rotate, obj.scale)
    faces = mesh.faces if np.linalg.det(m[:3, :3]) > 0 else mesh.faces[:, ::-1].copy()
    return dataclasses.replace(mesh, positions=apply_point(m[:3], mesh.positions),
                               normals=normalize(apply_linear(normal_matrix(m), mesh.normals)),
                               faces=faces)


@functools.lru_cache(maxsize=16)
def _object_in_world(fingerprint: tuple[Any, ...], obj: SceneObject, source: str,
                     path: str) -> Mesh:
    mesh = transform_mesh(SHAPES[obj.shape].tessellate(obj, source, path), obj)
    for array in (mesh.positions, mesh.normals, mesh.faces, mesh.material_ids, mesh.colors):
        if array is not None:
            array.setflags(write=False)
    return mesh


def eye_lights(scene: Scene, view: np.ndarray) -> list[EyeLight]:
    """Lights transformed by the view matrix, as glLight right after gluLookAt (OpenGL 2.1, 2.14.1)."""
    lights = []
    for light in scene.lights:
        s = view[:3, :3] @ np.asarray(light.spot_direction, dtype=np.float64)
        lights.append(EyeLight(
            position=view @ np.asarray(light.position, dtype=np.float64),
            ambient=light.colour("ambient"), diffuse=light.colour("diffuse"),
            specular=light.colour("specular"), spot_direction=s / np.linalg.norm(s),
            spot_exponent=light.spot_exponent, spot_cutoff=light.spot_cutoff,
            attenuation=light.attenuation))
    return lights


def matrices(scene: SceneLike) -> dict[str, Any]:
    """The matrices and vectors refshade draws ``scene`` with, for setting up another engine.

    Every matrix is 4 x 4 (3 x 3 for normals), row-major nested lists, for column vectors
    as in OpenGL: ``clip = projection @ view @ model @ [x, y, z, 1]`` (load the transpose
    with ``glLoadMatrixd``, or pass ``transpose=GL_TRUE`` to ``glUniformMatrix4fv``).

    Returns
    -------
    dict with ``view`` (gluLookAt, GLU 1.3 section 4.1), ``projection`` (gluPerspective,
    aspect = width / height), ``viewport`` (glViewport(0, 0, width, height), depth range
    [0, 1]; OpenGL's window y runs up, refshade's image row 0 is the top), ``objects``
    (per object: ``model`` = T R_1 ... R_k S (glTranslate, glRotate, glScale, OpenGL 2.1
    section 2.11.2), ``model_view`` = view @ model and ``normal_matrix`` = the inverse
    transpose of model_view's upper 3 x 3, as GLSL's ``gl_NormalMatrix`` (section 2.11.3)
    to eye space, ``world_normal_matrix`` the same of ``model``) and ``lights`` (eye-space
    ``position``, as glLight stores it after gluLookAt, section 2.14.1, and the unit
    eye-space ``spot_direction``).
    """
    scene = as_scene(scene)
    cam, img = scene.camera, scene.image
    view = look_at(cam.eye, cam.target, cam.up)

    def rows(m: np.ndarray) -> list[list[float]]:
        return [[float(v) for v in row] for row in m]

    objects = []
    for i, obj in enumerate(scene.objects):
        model = model_matrix(obj.translate, obj.rotate, obj.scale)
        objects.append({"index": i, "shape": obj.shape, "model": rows(model),
                        "model_view": rows(view @ model),
                        "normal_matrix": rows(normal_matrix(view @ model)),
                        "world_normal_matrix": rows(normal_matrix(model))})
    lights = [{"index": i, "position": [float(v) for v in light.position],
               "spot_direction": [float(v) for v in light.spot_direction]}
              for i, light in enumerate(eye_lights(scene, view))]
    return {
        "convention": "column vectors: clip = projection @ view @ model @ [x, y, z, 1]; "
                      "matrices as row-major nested lists",
        "camera": {"eye": list(cam.eye), "target": list(cam.target), "up": list(cam.up),
                   "fovy": cam.fovy, "aspect": img.width / img.height, "near": cam.near,
                   "far": cam.far},
        "view": rows(view),
        "projection": rows(cam.projection_matrix(img.width / img.height)),
        "viewport": {"x": 0, "y": 0, "width": img.width, "height": img.height,
                     "depth_range": [0.0, 1.0], "image_row_0": "top"},
        "objects": objects, "lights": lights}


def _color_slots(mesh: Mesh, face: str) -> np.ndarray | None:
    """Per-vertex flags of the material slots that track the vertex colour on one side."""
    cm = mesh.color_material
    if cm is None or mesh.colors is None or cm.face not in (face, "front_and_back"):
        return None
    slots = np.zeros(4, dtype=bool)
    for name in COLOR_MODES[cm.mode]:
        slots[("ambient", "diffuse", "specular", "emission").index(name)] = True
    return np.broadcast_to(slots, (len(mesh.positions), 4))


AUTO_SAMPLES = 1 << 22
AUTO_TRIANGLES = 100_000
"""``engine = "auto"`` compiles from this many samples or triangles on: below them, the
NumPy render takes less time than starting numba in a fresh process (about 0.95 s: its
import and its cached kernels' loading, measured on the 2-core machine)."""


def engine_of(scene: Scene) -> str:
    """The engine that runs: ``shading.engine``; ``"auto"`` is numba where it is installed
    and the render is worth starting it for (:data:`AUTO_SAMPLES`, :data:`AUTO_TRIANGLES`),
    or it is already started in this process (:func:`start_compiled_engine`), and NumPy
    otherwise. Both engines give the same image."""
    import importlib.util
    import sys

    wanted = scene.shading.engine
    if scene.shading.precision == "float32":
        if wanted == "numba":
            raise SceneError(scene.source, "shading.precision",
                             "float32 shading runs in the NumPy engine (set engine to numpy or auto)")
        return "numpy"
    if wanted == "numpy":
        return "numpy"
    if wanted == "auto" and "refshade._compiled" in sys.modules:
        return "numba"
    if importlib.util.find_spec("numba") is None:
        if wanted == "numba":
            raise SceneError(scene.source, "shading.engine",
                             "the numba engine needs numba: pip install 'refshade[fast]'")
        return "numpy"
    if wanted == "numba":
        return "numba"
    samples = scene.image.width * scene.image.height * scene.shading.supersample ** 2
    triangles = sum(SHAPES[o.shape].triangle_count(o.params) for o in scene.objects)
    return "numba" if samples >= AUTO_SAMPLES or triangles >= AUTO_TRIANGLES else "numpy"


def compile_engine() -> float:
    """Compile every kernel (into numba's on-disk cache) by rendering a tiny scene with each
    method; the seconds it took (a few when the cache is warm, about a minute when not)."""
    import time

    start = time.perf_counter()
    scene = {"image": {"width": 8, "height": 6}, "lights": [{}], "shading": {"engine": "numba"},
             "objects": [{"shape": "sphere", "segments": 6, "rings": 3},
                         {"shape": "cube"}, {"shape": "cylinder", "segments": 3},
                         {"shape": "die", "subdivisions": 1},
                         {"shape": "die", "subdivisions": 1, "bevel": 0.0}]}
    for method in ("exact", "flat", "gouraud", "phong"):
        render(scene, method=method)
    return time.perf_counter() - start


_engine_started = False


def start_compiled_engine() -> bool:
    """Start the compiled engine now (where numba is installed), so that every later
    ``engine = "auto"`` render in this process uses it: for tools that render many times
    (sweeps, reports, batch checks). Its kernels are loaded from the cache here, once per
    process (:func:`compile_engine`, about 1 s), so that the first render a tool times is
    not charged for them (a report's first scene read 0.64 s for a 0.05 s render).
    Returns whether it started."""
    global _engine_started
    import importlib.util

    if importlib.util.find_spec("numba") is None:
        return False
    if not _engine_started:
        _engine_started = True
        compile_engine()
    return True


def prepare(scene: Scene, meshes: list[Mesh], view: np.ndarray, specular_model: str) -> ShadingInput:
    """All meshes as one, in eye space, with material tables and eye-space lights."""
    positions, normals, faces, ids, vertex_material, colors = ([] for _ in range(6))
    slot_front: list[np.ndarray] = []
    slot_back: list[np.ndarray] = []
    fronts: list[Material] = []
    backs: list[Material] = []
    vertex_offset = material_offset = 0
    # glColorMaterial has no effect under colour-index lighting (OpenGL 2.1, 2.14.5)
    index_mode = scene.shading.color_mode == "index"
    any_colors = not index_mode and any(m.colors is not None and m.color_material is not None
                                        for m in meshes)
    for mesh in meshes:
        positions.append(apply_point(view[:3], mesh.positions))
        normals.append(apply_linear(view[:3, :3], mesh.normals))
        faces.append(mesh.faces + vertex_offset)
        ids.append(mesh.material_ids + material_offset)
        per_vertex = np.zeros(len(mesh.positions), dtype=np.int64)
        per_vertex[mesh.faces] = mesh.material_ids[:, None]
        vertex_material.append(per_vertex + material_offset)
        fronts += mesh.materials
        backs += mesh.back_materials
        if any_colors:
            v = len(mesh.positions)
            colors.append(mesh.colors[:, :3] if mesh.colors is not None else np.zeros((v, 3)))
            for side, out in (("front", slot_front), ("back", slot_back)):
                s = _color_slots(mesh, side)
                out.append(np.zeros((v, 4), dtype=bool) if s is None else s)
        vertex_offset += len(mesh.positions)
        material_offset += len(mesh.materials)
    def cat(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros(shape)

    return ShadingInput(
        positions=cat(positions, (0, 3)), normals=cat(normals, (0, 3)),
        faces=cat(faces, (0, 3)).astype(np.int64), material_ids=cat(ids, (0,)).astype(np.int64),
        vertex_material=cat(vertex_material, (0,)).astype(np.int64),
        front=MaterialTable.of(fronts), back=MaterialTable.of(backs),
        lights=eye_lights(scene, view), global_ambient=np.asarray(scene.light_model.ambient[:3]),
        local_viewer=local_viewer(scene), two_side=scene.light_model.two_side,
        specular_model=specular_model, color_index=index_mode, engine=engine_of(scene),
        colors=np.concatenate(colors) if any_colors else None,
        color_front=np.concatenate(slot_front) if any_colors else None,
        color_back=np.concatenate(slot_back) if any_colors else None).in_precision(
            np.float32 if scene.shading.precision == "float32" else np.float64)


OVERRIDES = {"method": "shading", "specular": "shading", "supersample": "shading",
             "flat": "shading", "cull": "shading", "engine": "shading", "precision": "shading",
             "width": "image", "height": "image"}


def with_overrides(scene: Scene, **overrides: Any) -> Scene:
    """The scene with shading or image settings replaced; ``None`` values are ignored.

    Keys: ``method``, ``specular``, ``supersample``, ``flat``, ``cull``, ``engine``, ``width``,
    ``height``,
    checked by the same rules as the scene file's ``[shading]`` and ``[image]`` keys.
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    for key in given:
        if key not in OVERRIDES:
            raise SceneError("<override>", key, f"unknown override (known: {', '.join(OVERRIDES)})")
    if not given:
        return scene
    with checking("<override>"):
        shading = dataclasses.replace(scene.shading, **{k: v for k, v in given.items()
                                                        if OVERRIDES[k] == "shading"})
        image = dataclasses.replace(scene.image, **{k: v for k, v in given.items()
                                                    if OVERRIDES[k] == "image"})
    return dataclasses.replace(scene, shading=shading, image=image)


SceneLike = Scene | str | os.PathLike[str] | dict[str, Any]


def as_scene(scene: SceneLike) -> Scene:
    """A Scene as it is, a scene file's path loaded, a dict read as a scene file's tables."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, (str, os.PathLike)):
        from .scenefile import load_scene

        return load_scene(scene)
    if isinstance(scene, dict):
        from .scenefile import scene_from_dict

        return scene_from_dict(scene)
    raise TypeError(f"expected a Scene, the path of a scene file or a dict of its tables; "
                    f"got {type(scene).__name__}")


def render(scene: SceneLike, *, method: str | None = None, specular: str | None = None,
           supersample: int | None = None, flat: str | None = None, cull: str | None = None,
           width: int | None = None, height: int | None = None,
           engine: str | None = None, precision: str | None = None) -> np.ndarray:
    """Render a scene: (height, width, 3) float64, linear, clamped to [0, 1]; row 0 at the top.

    ``scene`` is a :class:`Scene`, the path of a scene file or a dict of its tables.
    Keyword arguments override the scene's ``[shading]`` and ``[image]`` settings. Under
    colour-index lighting (``shading.color_mode = "index"``) the image is the index image
    seen through ``image.palette`` (:func:`render_color_index` gives the indices).
    """
    scene = as_scene(scene)
    rendered = render_detailed(scene, margins=False, method=method, specular=specular,
                               supersample=supersample, flat=flat, cull=cull, width=width,
                               height=height, engine=engine, precision=precision).image
    if scene.shading.color_mode == "index":
        return palette_colors(rendered[..., 0], palette_of(scene), top_index(scene))
    return rendered


def render_color_index(scene: SceneLike, **overrides: Any) -> np.ndarray:
    """Colour-index lighting (OpenGL 2.1, section 2.14.5; :mod:`refshade.colorindex`):
    (height, width) float64 indices, ``image.background_index`` where nothing is drawn;
    the scene's ``shading.color_mode`` need not say ``"index"``. Keyword arguments as for
    :func:`render`."""
    scene = as_scene(scene)
    scene = dataclasses.replace(scene, shading=dataclasses.replace(scene.shading, color_mode="index"))
    return render_detailed(scene, margins=False, **overrides).image[..., 0]


def empty_value(scene: Scene) -> np.ndarray | float:
    """What a pixel holds where nothing is drawn: glClearColor, clamped to [0, 1] as OpenGL
    clamps it when it is set (OpenGL 2.1, section 4.2.3), or glClearIndex."""
    return scene.image.background_index if scene.shading.color_mode == "index" else \
        np.clip(np.asarray(scene.image.background, dtype=np.float64), 0.0, 1.0)


def palette_of(scene: Scene) -> np.ndarray | None:
    return None if scene.image.palette is None else np.asarray(scene.image.palette)


def top_index(scene: Scene) -> float:
    """The largest s_m of the scene's materials: the top of the default grey ramp."""
    tops = [m.color_indexes[2] for obj in scene.objects
            for m in (*SHAPES[obj.shape].materials(obj), obj.back_material)]
    return max(tops, default=1.0)


@dataclasses.dataclass
class Rendered:
    """A render with what cross-checks need besides the image.

    Attributes
    ----------
    image : (H, W, 3) float64 in [0, 1]
    coverage : (H, W) share of each pixel's samples that an object covers
    edge_margin : (H, W) smallest distance, in pixels, from a sample of the pixel to an
        edge of the triangle that owns it (inf where nothing is drawn, for the exact
        method, and when margins were not asked for)
    """

    image: np.ndarray
    coverage: np.ndarray
    edge_margin: np.ndarray
    depth: np.ndarray | None = None
    normal: np.ndarray | None = None


def window_depth(z_eye: np.ndarray, projection: np.ndarray) -> np.ndarray:
    """The depth buffer's value of eye-space depths ``z_eye`` (negative in front of the eye):
    clip z over clip w, mapped by glDepthRange(0, 1) (OpenGL 2.1, 2.11.1:
    ``z_w = (z_ndc + 1) / 2``); the projection's z and w rows do not depend on x and y
    (gluPerspective's ``((f + n) z_e + 2 f n) / ((n - f) (-z_e))``, glOrtho's affine z)."""
    z_clip = projection[2, 2] * z_eye + projection[2, 3]
    w_clip = projection[3, 2] * z_eye + projection[3, 3]
    return 0.5 * (z_clip / w_clip + 1.0)


def local_viewer(scene: Scene) -> bool:
    """GL_LIGHT_MODEL_LOCAL_VIEWER as lit: an orthographic viewer is at infinity."""
    return scene.light_model.local_viewer and not scene.camera.orthographic


def projection_of(scene: Scene) -> np.ndarray:
    """The scene's projection matrix for its image's aspect."""
    return scene.camera.projection_matrix(scene.image.width / scene.image.height)


def render_detailed(scene: SceneLike, *, margins: bool = True, aovs: bool = False,
                    **overrides: Any) -> Rendered:
    """:func:`render`, with coverage and (unless ``margins`` is false: they cost a little)
    edge margins (see :class:`Rendered`).

    With ``aovs``, also the depth buffer (window z in [0, 1], 1 where nothing is drawn) and
    the eye-space unit normal used for lighting (the face's own normal for flat shading,
    the interpolated one for Gouraud and Phong, the true surface's for exact; zero where
    nothing is drawn), each averaged over a pixel's samples as the colour is.
    """
    scene = with_overrides(as_scene(scene), **overrides)
    sh = scene.shading
    check_memory(scene, samples_at_once=SAMPLES_PER_BAND if sh.method != "exact" and
                 engine_of(scene) == "numba" else None)
    img = scene.image
    ss = sh.supersample
    width, height = img.width * ss, img.height * ss
    if sh.method == "exact":
        image, coverage, margin, geometry = render_exact(scene, width, height, aovs=aovs)
        return _box_filter(image, coverage, margin, ss, width, height, geometry, engine_of(scene))
    data, frame = frame_of(scene, width, height)
    if data.engine == "numba":        # bands of whole pixel rows: memory bounded by a band
        band = max(ss, (SAMPLES_PER_BAND // width) // ss * ss)
    else:
        band = height
    whole: Rendered | None = None
    for start in range(0, height, band):
        rows = range(start, min(start + band, height))
        with part(start / height, rows.stop / height):
            if data.engine == "numba" and not (aovs or margins or data.color_index):
                piece = _shade_rows_compiled(scene, data, frame, rows)
            else:
                fragments = frame.fragments(rows, margins=margins)
                piece = _shade_rows(scene, data, fragments, rows, width, aovs, margins)
        report(rows.stop / height)                          # progress on long renders: a band done
        if band == height:
            whole = piece
            break
        if whole is None:                 # the finished image, filled band by band
            h, w = img.height, img.width
            whole = Rendered(np.empty((h, w, 3)), np.empty((h, w)),
                             np.empty((h, w)) if margins else np.broadcast_to(np.inf, (h, w)),
                             np.empty((h, w)) if aovs else None,
                             np.empty((h, w, 3)) if aovs else None)
        for name in (f.name for f in dataclasses.fields(Rendered)):
            target = getattr(whole, name)
            if target is not None and target.flags.writeable:    # not the margins' constant
                target[start // ss:rows.stop // ss] = getattr(piece, name)
    assert whole is not None
    return whole


SAMPLES_PER_BAND = 1 << 20
"""The compiled engine renders this many samples at a time (rounded to whole pixel rows):
about 200 MB of fragments and temporaries, whatever the image size."""


def _shade_rows(scene: Scene, data: ShadingInput, fragments: Fragments, rows: range, width: int,
                aovs: bool, margins: bool = True) -> Rendered:
    """Shade one band of sample rows and box-filter it to its pixel rows."""
    sh = scene.shading
    count = len(rows) * width
    offset = rows.start * width
    image = np.empty((count, 3))
    image[:] = empty_value(scene)
    coverage = np.zeros(count)
    margin = np.full(count, np.inf) if margins else None
    if len(fragments.pixel):
        if sh.method == "flat":
            colour = flat_shading(data, fragments, mode=sh.flat)
        elif sh.method == "gouraud":
            colour = gouraud_shading(data, fragments)
        else:
            colour = phong_shading(data, fragments)
        image[fragments.pixel - offset] = colour
        coverage[fragments.pixel - offset] = 1.0
        if margin is not None and fragments.edge_margin is not None:
            margin[fragments.pixel - offset] = fragments.edge_margin
    geometry = _fragment_geometry(scene, data, fragments, count, offset) if aovs else None
    return _box_filter(image, coverage, margin, sh.supersample, width, len(rows), geometry, data.engine)


def _shade_rows_compiled(scene: Scene, data: ShadingInput, frame: Frame, rows: range) -> Rendered:
    """:func:`_shade_rows` in the compiled engine, with no fragment arrays: each pixel's
    owner (the depth test) is shaded straight into the band's image. What is per vertex or
    per face (Gouraud's lit vertices, flat colours) is lit in NumPy as in
    :func:`refshade.shading.gouraud_shading` and :func:`refshade.shading.flat_shading`,
    for the triangles that own a pixel, a side at a time."""
    from . import _compiled

    sh, s, width = scene.shading, frame.setup, frame.width
    owner = frame.owners(rows)
    image = np.empty((len(owner), 3))
    clear = np.ascontiguousarray(np.broadcast_to(empty_value(scene), 3), dtype=np.float64)
    owned = _compiled.owned(owner, len(s.origin))
    use_back = data.sides(s.front[owned])
    faces_of_side = [] if sh.method == "phong" else [
        distinct(s.origin[owned[side]], len(data.faces))[0] for side in (~use_back, use_back)]
    if sh.method == "flat":
        colours = []
        for back, faces in enumerate(faces_of_side):
            colour = np.zeros((len(data.faces), 3))
            colour[faces] = face_colors(data, faces, bool(back), sh.flat) if len(faces) else 0.0
            colours.append(colour)
        _compiled.flat_pixels(data, s, owner, colours[0], colours[1], clear, image)
    else:
        slot = np.empty(len(s.origin), dtype=np.int64)
        slot[owned] = np.arange(len(owned))
        planes = _compiled.weight_planes(s.x, s.y, s.w, s.weights, owned)
        if sh.method == "gouraud":
            lit = [lit_vertices(data, data.faces[faces], bool(back))
                   for back, faces in enumerate(faces_of_side)]
            _compiled.gouraud_pixels(data, s, owner, rows.start, width, slot, planes, lit[0], lit[1],
                                     clear, image)
        else:
            _compiled.phong_pixels(data, s, owner, rows.start, width, slot, planes, clear, image)
    return _box_filter(image, (owner >= 0).astype(np.float64), None, sh.supersample, width,
                       len(rows), engine="numba")


def _fragment_geometry(scene: Scene, data: ShadingInput, fragments: Fragments,
                       samples: int, offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the window depth and the eye-space normal of its fragment (see
    :func:`render_detailed`); 1 and 0 where there is none."""
    depth, normal = np.ones(samples), np.zeros((samples, 3))
    if len(fragments.pixel):
        p, n = interpolate(data, fragments)
        if scene.shading.method == "flat":
            corners = data.positions[data.faces[fragments.face]]
            n = normalize(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
        depth[fragments.pixel - offset] = window_depth(p[:, 2], projection_of(scene))
        normal[fragments.pixel - offset] = n
    return depth, normal


def frame_of(scene: Scene, width: int, height: int) -> tuple[ShadingInput, Frame]:
    """Tessellate, move to eye space, clip and set up the triangles of a ``width`` x
    ``height``-sample frame (rasterised a band at a time by :meth:`Frame.fragments`)."""
    cam = scene.camera
    view = look_at(cam.eye, cam.target, cam.up)
    data = prepare(scene, tessellate(scene), view, scene.shading.specular)
    clip = homogeneous(projection_of(scene), data.positions)
    return data, Frame(setup_triangles(clip, data.faces, width, height, scene.shading.cull,
                                       data.engine), width, height, data.engine)


def rasterize_scene(scene: Scene, width: int, height: int,
                    margins: bool = False) -> tuple[ShadingInput, Fragments]:
    """Tessellate, move to eye space and rasterise at ``width`` x ``height`` samples."""
    data, frame = frame_of(scene, width, height)
    return data, frame.fragments(range(height), margins=margins)


RAYS_PER_BAND = 1 << 18
"""The exact method traces this many samples at a time: bounded memory, and progress."""


def render_exact(scene: Scene, width: int, height: int, *, aovs: bool = False,
                 rows: range | None = None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """Method 0 at ``width`` x ``height`` samples: flat sample arrays (image, coverage,
    margin) and, with ``aovs``, (depth, normal) as :func:`render_detailed` describes;
    with ``rows``, only those sample rows (a tile of the image).

    Rays are traced in bands of rows; every band is lit by the same equation, so the
    result does not depend on the band size, nor a tile on the others."""
    lights = eye_lights(scene, look_at(scene.camera.eye, scene.camera.target, scene.camera.up))
    rows = range(height) if rows is None else rows
    count = width * len(rows)
    image = np.empty((count, 3))
    image[:] = empty_value(scene)
    coverage = np.zeros(count)
    geometry = (np.ones(count), np.zeros((count, 3))) if aovs else None
    band = max(1, RAYS_PER_BAND // width)
    engine = engine_of(scene)
    for start in range(rows.start, rows.stop, band):
        traced = range(start, min(start + band, rows.stop))
        hit, p, n, front, material, (front_table, back_table) = trace(scene, width, height, traced,
                                                                     engine)
        data = ShadingInput(
            positions=p, normals=n, faces=np.zeros((0, 3), np.int64), material_ids=material,
            vertex_material=material, front=front_table, back=back_table, lights=lights,
            global_ambient=np.asarray(scene.light_model.ambient[:3]),
            local_viewer=local_viewer(scene), two_side=scene.light_model.two_side,
            specular_model=scene.shading.specular, color_index=scene.shading.color_mode == "index",
            engine=engine).in_precision(
                np.float32 if scene.shading.precision == "float32" else np.float64)
        offset = (start - rows.start) * width
        samples = np.flatnonzero(hit) + offset
        image[samples] = exact_shading(data, front)
        coverage[samples] = 1.0
        if geometry is not None:
            geometry[0][samples] = window_depth(p[:, 2], projection_of(scene))
            geometry[1][samples] = n
        report((traced.stop - rows.start) / len(rows))
    return image, coverage, np.full(count, np.inf), geometry


def _box_filter(image: np.ndarray, coverage: np.ndarray, margin: np.ndarray | None, ss: int, width: int,
                height: int, geometry: tuple[np.ndarray, np.ndarray] | None = None,
                engine: str = "numpy") -> Rendered:
    """Average ``ss`` x ``ss`` samples per pixel (a box filter); margins take the minimum;
    every sample is already in [0, 1] (lit colours are clamped when lit, the clear colour by
    :func:`empty_value`), and so is their mean. The compiled engine's sums are the same,
    in the same order."""
    h, w = height // ss, width // ss

    def mean(samples: np.ndarray) -> np.ndarray:
        grid = samples.reshape(h, ss, w, ss, *samples.shape[1:])
        if ss == 1:
            return grid[:, 0, :, 0]
        if engine == "numba":
            from ._compiled import box_mean

            return box_mean(samples, ss, width, height)
        # the ss^2 samples summed in row order, a whole image at a time (NumPy's mean over
        # the two strided axes walks them 3 values at a time: 84 ms for 640 x 480 at 2 x 2)
        total = grid[:, 0, :, 0].copy()
        for i, j in itertools.product(range(ss), range(ss)):
            if i or j:
                total += grid[:, i, :, j]
        total /= ss * ss
        return total

    depth, normal = (None, None) if geometry is None else (mean(geometry[0]), mean(geometry[1]))
    edge = (np.broadcast_to(np.inf, (h, w)) if margin is None
            else margin.reshape(h, ss, w, ss).min(axis=(1, 3)))
    return Rendered(mean(image), mean(coverage),
                    edge, depth, normal)
