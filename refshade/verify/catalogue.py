"""The catalogue of classic shading mistakes: what each changes, as a recipe.

The catalogue (:data:`MISTAKES`, :data:`DESCRIPTIONS`, :data:`KINDS`) says what each
mistake changes; this module holds no lighting arithmetic. Every mistaken image is a
:class:`~refshade.verify.passes.Recipe` over the reference's own samples; :func:`recipes`
gives each entry that can show in a scene.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .._pipeline import with_overrides
from .._progress import shares
from ..encoding import ENCODINGS, srgb_decode, srgb_encode
from ..engines.records import Flaw, Rules
from ..lighting import dot, normalize
from ..scene import Scene
from ..shading import MaterialTable, ShadingInput
from ..shapes import SHAPES
from ..transforms import look_at
from .envelope import scene_has_highlights
from .passes import Change, Image, Passes, Recipe

SPAN_BITS = (8, 4, 0)
"""The fraction bits ``fixed-point-spans`` is judged under first (TinyGL's 8.8 colours, 4
bits, whole levels stepped: the span's colour a staircase), then two and one bits either
side of the best fitting; the best is kept (0 to 8 bits: past 8 the steps' error stays
under a level on spans of 256 pixels, inside the tolerance)."""
BLACK = np.zeros(3)


def _lights_changed(data: ShadingInput, *, ambient: np.ndarray | None = None,
                    attenuation: tuple[float, float, float] | None = None,
                    spot_cutoff: float | None = None) -> ShadingInput:
    """Every light with the given colour or factors replaced (the others as they are)."""
    lights = data.lights
    if ambient is not None:
        lights = [dataclasses.replace(e, ambient=ambient) for e in lights]
    if attenuation is not None:
        lights = [dataclasses.replace(e, attenuation=attenuation) for e in lights]
    if spot_cutoff is not None:
        lights = [dataclasses.replace(e, spot_cutoff=spot_cutoff) for e in lights]
    return dataclasses.replace(data, lights=lights)


def _unit(v: ArrayLike) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _outside_unit(scene: Scene) -> bool:
    """Whether any light, light-model or material colour of the scene lies outside [0, 1]."""
    colours: list[Sequence[float] | None] = [scene.light_model.ambient]
    for light in scene.lights:
        colours += [light.ambient, light.diffuse, light.specular]
    for obj in scene.objects:
        for m in (obj.material, obj.back_material):
            colours += [m.ambient, m.diffuse, m.specular, m.emission]
    return any(c is not None and (min(c[:3]) < 0.0 or max(c[:3]) > 1.0) for c in colours)


def _clamped(data: ShadingInput) -> ShadingInput:
    """The inputs with every light and material colour clamped to [0, 1]."""
    def clip(a: np.ndarray) -> np.ndarray:
        return np.clip(a, 0.0, 1.0)

    def table(t: MaterialTable) -> MaterialTable:
        return dataclasses.replace(t, **{k: clip(getattr(t, k)) for k in
                                         ("ambient", "diffuse", "specular", "emission")})

    lights = [dataclasses.replace(light, ambient=clip(light.ambient), diffuse=clip(light.diffuse),
                                  specular=clip(light.specular)) for light in data.lights]
    return dataclasses.replace(data, lights=lights, global_ambient=clip(data.global_ambient),
                               front=table(data.front), back=table(data.back),
                               colors=None if data.colors is None else clip(data.colors))


def _exponents_clamped(data: ShadingInput) -> ShadingInput:
    """The inputs with every shininess and spot exponent at most 128 (OpenGL 2.1, sections
    2.14.2 and 2.14.1: glMaterial's GL_SHININESS and glLight's GL_SPOT_EXPONENT in [0, 128])."""
    def table(t: MaterialTable) -> MaterialTable:
        return dataclasses.replace(t, shininess=np.minimum(t.shininess, 128.0))

    return dataclasses.replace(
        data, front=table(data.front), back=table(data.back),
        lights=[dataclasses.replace(e, spot_exponent=min(e.spot_exponent, 128.0))
                for e in data.lights])


def _lambert_over_pi(data: ShadingInput) -> ShadingInput:
    """The inputs with every diffuse and ambient light divided by pi: three.js's
    ``BRDF_Lambert = RECIPROCAL_PI * diffuseColor`` (``bsdfs.glsl.js``, r155+: lights in
    physical units) for the direct and the ambient light, the intensity not compensated."""
    return dataclasses.replace(
        data, global_ambient=np.asarray(data.global_ambient) / np.pi,
        lights=[dataclasses.replace(e, diffuse=np.asarray(e.diffuse) / np.pi,
                                    ambient=np.asarray(e.ambient) / np.pi) for e in data.lights])


def face_normals(data: ShadingInput) -> ShadingInput:
    """The inputs with every triangle's own vertices, each carrying the triangle's normal (on
    the side its vertex normals face): a per-pixel or per-vertex shader fed face normals.
    The triangles keep their order and positions, so the rasterisation is the same."""
    corners = data.faces.reshape(-1)
    p = data.positions[data.faces]
    n = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    n = np.where(dot(n, data.normals[data.faces[:, 0]])[:, None] < 0.0, -n, n)

    def gathered(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[corners]

    return dataclasses.replace(
        data, positions=p.reshape(-1, 3), normals=np.repeat(n, 3, axis=0),
        faces=np.arange(len(corners)).reshape(-1, 3), vertex_material=data.vertex_material[corners],
        colors=gathered(data.colors), color_front=gathered(data.color_front),
        color_back=gathered(data.color_back))


# -- the input changes: each returns None where the mistake cannot show in the scene ----

def _viewer_swapped(scene: Scene) -> Change | None:
    return lambda d: dataclasses.replace(d, local_viewer=not d.local_viewer)


def _ambient_missing(scene: Scene) -> Change | None:
    return lambda d: _lights_changed(dataclasses.replace(d, global_ambient=BLACK), ambient=BLACK)


def _phong_blinn_swapped(scene: Scene) -> Change | None:
    return lambda d: dataclasses.replace(
        d, specular_model="phong" if d.specular_model == "blinn" else "blinn")


def _attenuation_ignored(scene: Scene) -> Change | None:
    if not any(light.is_attenuated for light in scene.lights):
        return None
    return lambda d: _lights_changed(d, attenuation=(1.0, 0.0, 0.0))


def _spot_ignored(scene: Scene) -> Change | None:
    if not any(light.is_spot for light in scene.lights):
        return None
    return lambda d: _lights_changed(d, spot_cutoff=180.0)


def _two_side_ignored(scene: Scene) -> Change | None:
    return (lambda d: dataclasses.replace(d, two_side=False)) if scene.light_model.two_side else None


def _view(scene: Scene) -> np.ndarray:
    cam = scene.camera
    return look_at(cam.eye, cam.target, cam.up)


def _spot_direction_not_transformed(scene: Scene) -> Change | None:
    view = _view(scene)
    given = [_unit(light.spot_direction) for light in scene.lights]
    if not any(light.is_spot and not np.allclose(view[:3, :3] @ s, s)
               for light, s in zip(scene.lights, given)):
        return None
    return lambda d: dataclasses.replace(d, lights=[
        dataclasses.replace(e, spot_direction=s) for e, s in zip(d.lights, given)])


def _lights_in_world_space(scene: Scene) -> Change | None:
    view = _view(scene)
    world = [(np.asarray(light.position, dtype=np.float64), _unit(light.spot_direction))
             for light in scene.lights]
    if all(np.allclose(view @ p, p) and (not light.is_spot or np.allclose(view[:3, :3] @ s, s))
           for light, (p, s) in zip(scene.lights, world)):
        return None
    return lambda d: dataclasses.replace(d, lights=[
        dataclasses.replace(e, position=p, spot_direction=s)
        for e, (p, s) in zip(d.lights, world)])


def _light_colours_clamped(scene: Scene) -> Change | None:
    return _clamped if _outside_unit(scene) else None


def _specular_from_diffuse(scene: Scene) -> Change | None:
    if all(np.allclose(light.colour("specular"), light.colour("diffuse")) for light in scene.lights):
        return None
    return lambda d: dataclasses.replace(d, lights=[
        dataclasses.replace(e, specular=e.diffuse) for e in d.lights])


def _light_ambient_missing(scene: Scene) -> Change | None:
    # with no global ambient it draws what ambient-missing draws: left to that entry
    if not any(light.colour("ambient").any() for light in scene.lights) \
            or not np.any(scene.light_model.ambient[:3]):
        return None
    return lambda d: _lights_changed(d, ambient=BLACK)


def _lambert_over_pi_where(scene: Scene) -> Change | None:
    return _lambert_over_pi


def _exponents_clamped_128(scene: Scene) -> Change | None:
    materials = [m for obj in scene.objects for m in (obj.material, obj.back_material)]
    if not any(m.shininess > 128 for m in materials) and not any(
            light.spot_exponent > 128 for light in scene.lights if light.is_spot):
        return None
    return _exponents_clamped


# -- the rasterisations and the writing of the image -----------------------------------------

def _half_pixel_shift(scene: Scene) -> Rules | None:
    ss = scene.shading.supersample          # the sample at the pixel's top-left corner
    return Rules(offset=(-0.5 * ss, -0.5 * ss))


def _snapped_to_pixels(scene: Scene) -> Rules | None:
    # a ray-cast scene has no vertices to snap
    return None if scene.shading.method == "exact" else Rules(snap=float(scene.shading.supersample))


def _truncated_to_pixels(scene: Scene) -> Rules | None:
    return None if scene.shading.method == "exact" else Rules(
        snap=float(scene.shading.supersample), truncate=True)


def _viewport_off_by_half(scene: Scene) -> Rules | None:
    w, h = scene.image.width, scene.image.height
    return Rules(scale=((w - 0.5) / w, (h - 0.5) / h))


def _fixed_point_spans(scene: Scene) -> Rules | None:
    # colours stepped by a constant increment are linear in the window (eq. 3.9); only an
    # interpolated colour is stepped (Gouraud's)
    return Rules(screen_linear=True, span_bits=SPAN_BITS[0]) \
        if scene.shading.method == "gouraud" else None


def _gamma_22(c: Image) -> Image:
    return np.power(np.clip(c, 0.0, 1.0), 1.0 / 2.2)


def _gamma_22_as_srgb(c: Image) -> Image:
    return srgb_decode(np.power(np.clip(c, 0.0, 1.0), 1.0 / 2.2))   # read back as sRGB


def _channels_swapped(c: Image) -> Image:
    return c[..., ::-1]


def _flipped_vertically(c: Image) -> Image:
    return c[::-1]


# -- how each family makes its recipe --------------------------------------------------------

Maker = Callable[[Scene, str, bool], "Recipe | None"]
"""An entry's recipe in a scene whose image is declared in an encoding, or None where the
mistake cannot show there; the last argument asks for the mistake made per lit vertex
(the vertices' check) rather than in the image."""


def _changed(change_of: Callable[[Scene], Change | None]) -> Maker:
    def recipe(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
        change = change_of(scene)
        return None if change is None else Recipe(change=change)
    return recipe


def _flawed(flaw: Flaw, *, per_pixel: bool = False, two_sided: bool = False) -> Maker:
    """One step of the equation switched; ``per_pixel``: made per pixel only (Phong and exact
    scenes, and at the vertices); ``two_sided``: only under two-sided lighting."""
    def recipe(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
        if per_pixel and not per_vertex and scene.shading.method not in ("phong", "exact"):
            return None
        if two_sided and not scene.light_model.two_side:
            return None
        return Recipe(flaws=int(flaw))
    return recipe


def _shaded_by(method: tuple[str, str | None], *, where: tuple[str, ...]) -> Maker:
    """Another shading method over the same rasterisation, in scenes of the methods ``where``."""
    def recipe(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
        return Recipe(method=method) if scene.shading.method in where else None
    return recipe


def _flat_normals(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
    method = scene.shading.method
    if method in ("phong", "gouraud"):
        return Recipe(change=face_normals)
    return Recipe(method=("flat", "polygon")) if method != "flat" else None


def _three_phong(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
    if scene.shading.method not in ("phong", "exact") or not scene_has_highlights(scene):
        return None
    # three.js looks from the eye under a perspective camera (geometryViewDir), from
    # (0, 0, 1) under an orthographic one
    eye = not scene.camera.orthographic
    return Recipe(change=lambda d: dataclasses.replace(d, local_viewer=eye),
                  flaws=int(Flaw.THREE_PHONG))


def _rasterised(rules_of: Callable[[Scene], Rules | None]) -> Maker:
    def recipe(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
        rules = rules_of(scene)
        return None if rules is None else Recipe(rules=rules)
    return recipe


def _written(step: Callable[[Image], Image], declared: tuple[str, ...], *,
             permutes: bool = False) -> Maker:
    """The right image written wrongly, where the image is declared in one of ``declared``
    (a linear image can be written encoded; one declared sRGB, with the wrong curve)."""
    def recipe(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
        return Recipe(image=step, permutes=permutes) if encoding in declared else None
    return recipe


def _other_method(scene: Scene, encoding: str, per_vertex: bool) -> Recipe | None:
    if not scene.objects or not all(SHAPES[obj.shape].analytic for obj in scene.objects):
        return None
    other = "phong" if scene.shading.method == "exact" else "exact"
    return Recipe(scene=with_overrides(scene, method=other))


# -- the catalogue ---------------------------------------------------------------------------

Kind = Literal["lighting", "model", "shading", "rasterisation", "encoding", "hint"]


@dataclass(frozen=True)
class Mistake:
    """One entry of the catalogue: its id (tools rely on it), its kind, what it changes in
    words, how its image is made (:data:`Maker`), whether the vertices' check makes it
    too (a lighting mistake, an input change or one step of the equation), and whether it
    changes the highlight alone."""

    id: str
    kind: Kind
    description: str
    recipe: Maker
    vertices: bool = False
    highlight: bool = False         # changes the highlight alone (HIGHLIGHT_FAMILY)


CATALOGUE: dict[str, Mistake] = {m.id: m for m in (
    Mistake("specular-not-gated", "lighting",
            "the highlight is not switched off where n.l <= 0",
            _flawed(Flaw.SPECULAR_NOT_GATED, per_pixel=True), vertices=True, highlight=True),
    Mistake("normal-not-renormalised", "shading",
            "the interpolated normal is used without normalising it",
            _flawed(Flaw.NORMAL_NOT_RENORMALISED, per_pixel=True)),
    Mistake("light-vector-not-normalised", "lighting",
            "the vector to a positional light is used unnormalised",
            _flawed(Flaw.LIGHT_VECTOR_NOT_NORMALISED, per_pixel=True), vertices=True, highlight=True),
    Mistake("viewer-swapped", "lighting",
            "local and infinite viewer swapped (GL_LIGHT_MODEL_LOCAL_VIEWER)",
            _changed(_viewer_swapped), vertices=True, highlight=True),
    Mistake("srgb-encoded", "encoding",
            "the linear colour written sRGB-encoded (IEC 61966-2-1)",
            _written(srgb_encode, ("linear",))),
    Mistake("gamma-2.2", "encoding",
            "the linear colour written as c^(1/2.2)",
            _written(_gamma_22, ("linear",))),
    Mistake("ambient-missing", "lighting",
            "no ambient term (global and per light)",
            _changed(_ambient_missing), vertices=True),
    Mistake("lambert-not-clamped", "lighting",
            "n.l not clamped at 0: lights behind the surface darken it",
            _flawed(Flaw.LAMBERT_NOT_CLAMPED, per_pixel=True), vertices=True),
    Mistake("specular-times-diffuse", "lighting",
            "the highlight multiplied by the diffuse colour",
            _flawed(Flaw.SPECULAR_TIMES_DIFFUSE, per_pixel=True), vertices=True, highlight=True),
    Mistake("phong-blinn-swapped", "lighting",
            "(R.V)^n and (N.H)^s swapped",
            _changed(_phong_blinn_swapped), vertices=True, highlight=True),
    Mistake("attenuation-ignored", "lighting",
            "positional lights not attenuated with distance",
            _changed(_attenuation_ignored), vertices=True),
    Mistake("spot-ignored", "lighting",
            "spot lights lit as point lights (cone and exponent ignored)",
            _changed(_spot_ignored), vertices=True),
    Mistake("per-vertex-lighting", "shading",
            "lit per vertex (Gouraud) where per-pixel lighting is asked",
            _shaded_by(("gouraud", None), where=("phong", "exact"))),
    Mistake("flat-normals", "shading",
            "each polygon lit with its own face normal",
            _flat_normals),
    Mistake("two-side-ignored", "lighting",
            "back faces lit with the front material (two-sided lighting off)",
            _changed(_two_side_ignored), vertices=True),
    Mistake("channels-swapped", "encoding",
            "red and blue swapped (BGR)",
            _written(_channels_swapped, ENCODINGS, permutes=True)),
    Mistake("flipped-vertically", "encoding",
            "rows written bottom to top",
            _written(_flipped_vertically, ENCODINGS, permutes=True)),
    Mistake("half-pixel-shift", "rasterisation",
            "pixels sampled at their corners instead of their centres",
            _rasterised(_half_pixel_shift)),
    Mistake("viewer-reversed", "lighting",
            "the direction to the viewer taken the wrong way round ((0, 0, -1), or p - eye "
            "for a local viewer)",
            _flawed(Flaw.VIEWER_REVERSED), vertices=True, highlight=True),
    Mistake("spot-direction-not-transformed", "lighting",
            "the spot direction used as given, not transformed by the modelview (the "
            "viewing transform) at glLight",
            _changed(_spot_direction_not_transformed), vertices=True),
    Mistake("lights-in-world-space", "lighting",
            "light positions and spot directions not transformed by the viewing transform "
            "(set before gluLookAt, or world coordinates)",
            _changed(_lights_in_world_space), vertices=True),
    Mistake("light-colours-clamped", "lighting",
            "light and material colours clamped to [0, 1] on input (OpenGL does not clamp "
            "them)",
            _changed(_light_colours_clamped), vertices=True),
    Mistake("two-side-abs", "lighting",
            "two-sided back faces lit with |n.l| and the front material instead of the "
            "reversed normal and the back material",
            _flawed(Flaw.TWO_SIDE_ABS, two_sided=True), vertices=True),
    Mistake("snapped-to-pixels", "rasterisation",
            "window coordinates rounded to whole pixels (no sub-pixel bits)",
            _rasterised(_snapped_to_pixels)),
    Mistake("viewport-off-by-half", "rasterisation",
            "normalised device coordinates mapped to [0, W - 1/2] instead of [0, W]",
            _rasterised(_viewport_off_by_half)),
    Mistake("gamma-2.2-as-srgb", "encoding",
            "c^(1/2.2) written where sRGB (IEC 61966-2-1) is declared",
            _written(_gamma_22_as_srgb, ("srgb",))),
    Mistake("analytic-vs-tessellated", "hint",
            "the image is the scene drawn by the other method (analytic surfaces against "
            "tessellated ones)",
            _other_method),
    Mistake("specular-from-diffuse", "lighting",
            "each light's specular colour taken from its diffuse colour (one colour per "
            "light, as engines with a single light colour do)",
            _changed(_specular_from_diffuse), vertices=True, highlight=True),
    Mistake("light-ambient-missing", "lighting",
            "the lights' own ambient colours left out (the global ambient kept)",
            _changed(_light_ambient_missing), vertices=True),
    Mistake("exponents-clamped-128", "lighting",
            "shininess and spot exponents clamped to 128 (OpenGL 2.1's limit for glMaterial "
            "and glLight; refshade's scenes may go beyond)",
            _changed(_exponents_clamped_128), vertices=True, highlight=True),
    Mistake("per-pixel-lighting", "shading",
            "lit per pixel (Phong) where per-vertex lighting (Gouraud) is asked",
            _shaded_by(("phong", None), where=("gouraud",))),
    Mistake("three-phong", "model",
            "your renderer uses three.js's MeshPhongMaterial, the scene asks for OpenGL's: "
            "a normalised Blinn-Phong highlight (s + 2)/8 (n.h)^s times n.l and Schlick's "
            "Fresnel, seen from the eye (three.js r150+, the light's intensity times pi so "
            "that its Lambert is OpenGL's)",
            _three_phong, highlight=True),
    Mistake("lambert-over-pi", "model",
            "your renderer divides Lambert's diffuse by pi (k_d / pi, three.js r155+ and "
            "physically based engines) without the light's intensity multiplied by pi: "
            "diffuse and ambient light pi times too dark",
            _changed(_lambert_over_pi_where)),
    Mistake("truncated-to-pixels", "rasterisation",
            "window coordinates truncated to whole pixels (a cast to int: no sub-pixel "
            "bits, no rounding)",
            _rasterised(_truncated_to_pixels)),
    Mistake("fixed-point-spans", "rasterisation",
            "colour stepped along each span in fixed point (8 fraction bits, as TinyGL's "
            "8.8 colours, or fewer), the steps and the written level truncated, not rounded",
            _rasterised(_fixed_point_spans)),
)}
"""The catalogue, in the order tools list it. The last entries are the conventions of
established engines that depart from OpenGL's fixed function (VTK 9's OpenGL2 polydata
mapper among them: one colour per light, no per-light ambient, exponents limited to 128,
per-pixel lighting whatever the interpolation asked) and the rasterisers people write."""

MISTAKES = tuple(CATALOGUE)
"""The ids of the catalogue (tools rely on them)."""
DESCRIPTIONS = {m.id: m.description for m in CATALOGUE.values()}
KINDS: dict[str, str] = {m.id: m.kind for m in CATALOGUE.values()}
"""Each entry's kind: ``lighting`` (the equation or its inputs), ``shading``
(interpolation and normals), ``rasterisation`` (where samples are taken), ``encoding``
(how the right colours are written), ``model`` (another engine's lighting model where the
scene asks for OpenGL's) and ``hint`` (not a mistake: a setting of the scene)."""
KIND_ORDER = ("lighting", "model", "shading", "rasterisation", "encoding", "hint", "pair")
RASTER_MISTAKES = tuple(m for m in MISTAKES if KINDS[m] == "rasterisation")
HIGHLIGHT_FAMILY = tuple(m for m in MISTAKES if CATALOGUE[m].highlight)
"""The entries that change the highlight alone: tried two at a time when the term split
finds only highlights changed and nothing else explains the image (two changes of the
highlight's shape, such as VTK's (R.V)^s with a local viewer, can each make it worse alone,
so neither is among the best single entries)."""


def input_change(scene: Scene, mistake: str) -> Change | None:
    """How ``mistake`` (an entry made by changing the inputs) changes the shading's inputs,
    or None where it cannot show in the scene (no attenuated light for
    ``attenuation-ignored``...)."""
    recipe = CATALOGUE[mistake].recipe(scene, "linear", True)
    return None if recipe is None else recipe.change


def recipes(scene: Scene, encoding: str = "linear") -> dict[str, Recipe]:
    """Each mistake of the catalogue that can show in ``scene`` (an image declared in
    ``encoding``), as its recipe, in the catalogue's order."""
    found = {m.id: m.recipe(scene, encoding, False) for m in CATALOGUE.values()}
    return {m: r for m, r in found.items() if r is not None}


def vertex_recipes(scene: Scene) -> dict[str, Recipe]:
    """The catalogue's lighting mistakes made per vertex (those an image diagnosis makes only
    per pixel included, since the vertices' check evaluates the equation at each vertex)."""
    found = {m.id: m.recipe(scene, "linear", True) for m in CATALOGUE.values() if m.vertices}
    return {m: r for m, r in found.items() if r is not None}


def variants(scene: Scene, reference: Image, passes: Passes | None = None,
             encoding: str = "linear") -> dict[str, Image]:
    """Each mistake's image of ``scene`` (linear, [0, 1]; :func:`recipes`), shaded by
    ``passes`` (over the reference's samples; made here when not given)."""
    passes = Passes(scene) if passes is None else passes
    found = recipes(scene, encoding)
    slices = shares(max(len(found), 1))
    out = {}
    for mistake, recipe in found.items():
        with next(slices):
            out[mistake] = passes.image(recipe, reference)
    return out
