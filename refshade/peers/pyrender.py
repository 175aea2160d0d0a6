"""pyrender 0.1.45 through OSMesa: a rasteriser with its own (PBR) shading model.

pyrender does not compute the lecture's model: ``shaders/mesh.frag`` is a per-pixel
metallic-roughness BRDF in world space with a local viewer, written out as
``pow(color, 1/2.2)`` (``anchors.md``). So three comparisons:

1. model gap: refshade's lecture image against pyrender's, after decoding pyrender's
   gamma (``x^2.2``); reported, not bounded;
2. implementation: :func:`predict` evaluates pyrender's own BRDF in NumPy on
   refshade's interpolated positions and normals; held to SSIM >= 0.999 and at most
   2 levels on 99 % of interior pixels;
3. rasterisation: refshade's Gouraud vertex colours drawn through pyrender's unlit
   ``RenderFlags.FLAT`` path (``flat.frag``: ``clamp(base_color * color_0)``) against
   refshade's Gouraud render; at most 1 level on 99.9 % of interior pixels.

Translation (the model gap's sources, each stated): material as metallic 0, base
colour = d_cm, roughness r with GGX alpha = r^2 = sqrt(2 / (s + 2)) (the usual
Blinn-exponent match), emissive factor sqrt(e) (``mesh.frag`` adds emissive *
emissive_factor, so e itself comes out); light radiance = pi d_cli (pyrender's diffuse
is c_diff / pi); point lights fall off as 1/d^2 whatever k says; ambient = base * a_cs
(refshade: a_cm * a_cs); the viewer is always local; back faces are drawn with the
normal as given (doubleSided) unless culled.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

import numpy as np

import refshade
from refshade._files import timed
from refshade._pipeline import rasterize_scene, render_detailed
from refshade.image import level_difference
from refshade.lighting import normalize
from refshade.shading import interpolate, vertex_colors
from refshade.transforms import look_at

from .base import Kept, Peer, PeerImage, PeerRow, scene_label

MIN_ROUGHNESS = 0.04      # mesh.frag: const float min_roughness


def _import():
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    if not hasattr(np, "infty"):        # pyrender/mesh.py still says np.infty (NumPy 2 removed it)
        np.infty = np.inf  # type: ignore[attr-defined]
    import pyrender

    return pyrender


@functools.lru_cache(maxsize=1)
def unavailable() -> str | None:
    """Why pyrender cannot render here, or None (tries an 8 x 8 offscreen renderer)."""
    if os.environ.get("PYOPENGL_PLATFORM", "osmesa") != "osmesa":
        return "PYOPENGL_PLATFORM is set to something other than osmesa"
    try:
        pyrender = _import()
        renderer = pyrender.OffscreenRenderer(8, 8)
        renderer.delete()
    except Exception as exc:  # ImportError, OSMesa or PyOpenGL failures of many kinds
        return (f"pyrender with OSMesa does not start ({type(exc).__name__}: {exc}); run ./setup.sh "
                "as root (libosmesa6, PyOpenGL >= 3.1.10)")
    return None


def _can_render(scene: refshade.Scene) -> str | None:
    if scene.shading.color_mode == "index":
        return "colour-index lighting (pyrender's shaders write RGBA only)"
    if unavailable():
        return unavailable()
    if scene.camera.orthographic:
        return "an orthographic camera (this harness drives the peer's perspective camera only)"
    if scene.light_model.two_side:
        return "two-sided lighting (pyrender has no back material)"
    if scene.shading.cull == "front":
        return "front-face culling"
    if scene.image.width % 4:
        return "an image width that is not a multiple of 4 (pyrender reads RGB rows unpadded)"
    for i, light in enumerate(scene.lights):
        if light.is_spot:
            return f"lights[{i}]: a GL spot cone (pyrender's spot has a smooth falloff)"
        if any(light.ambient[:3]):
            return f"lights[{i}]: a light's own ambient term"
    for i, obj in enumerate(scene.objects):
        if obj.color_material is not None:
            return f"objects[{i}]: glColorMaterial (pyrender multiplies the lit colour instead)"
    return None


def light_intensity(scene: refshade.Scene, light: refshade.Light) -> float:
    """pyrender's intensity for a light: pi (its diffuse is c_diff / pi), and for a point
    light also d0^2 att(d0) at the distance d0 to the objects' centre, so that the two fall-offs
    (pyrender's 1/d^2, OpenGL's 1/(k_c + k_l d + k_q d^2)) agree there."""
    if not light.is_positional:
        return float(np.pi)
    centre = np.mean([o.translate for o in scene.objects], axis=0) if scene.objects else np.zeros(3)
    d0 = float(np.linalg.norm(np.asarray(light.position[:3]) / light.position[3] - centre))
    k = (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation)
    return float(np.pi * d0 * d0 / (k[0] + k[1] * d0 + k[2] * d0 * d0))


def roughness(shininess: float) -> float:
    """Blinn exponent s to pyrender's roughness r (alpha = r^2 = sqrt(2 / (s + 2)))."""
    return float(np.clip((2.0 / (shininess + 2.0)) ** 0.25, MIN_ROUGHNESS, 1.0))


def _scene(scene: refshade.Scene, vertex_colours: list[np.ndarray] | None = None):
    """The pyrender scene; with ``vertex_colours`` (one (V, 3) array per mesh), unlit white
    materials carrying them as COLOR_0 for the FLAT flag."""
    pyrender = _import()
    out = pyrender.Scene(bg_color=[*scene.image.background, 1.0],
                         ambient_light=list(scene.light_model.ambient[:3]))
    for k, mesh in enumerate(refshade.tessellate(scene)):
        primitives = []
        for index, m in enumerate(mesh.materials):
            faces = mesh.faces[mesh.material_ids == index]
            if not len(faces):
                continue
            if vertex_colours is None:
                material = pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=[*m.diffuse[:3], 1.0], metallicFactor=0.0,
                    roughnessFactor=roughness(m.shininess),
                    emissiveFactor=list(np.sqrt(np.maximum(m.emission[:3], 0.0))),
                    doubleSided=scene.shading.cull == "none")
                colour = None
            else:
                material = pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=[1.0, 1.0, 1.0, 1.0], doubleSided=scene.shading.cull == "none")
                colour = np.concatenate([vertex_colours[k], np.ones((len(mesh.positions), 1))], 1)
            primitives.append(pyrender.Primitive(
                positions=mesh.positions.astype(np.float32), normals=mesh.normals.astype(np.float32),
                color_0=None if colour is None else colour.astype(np.float32),
                indices=faces.astype(np.uint32), material=material, mode=pyrender.GLTF.TRIANGLES))
        out.add(pyrender.Mesh(primitives=primitives))
    cam = scene.camera
    pose = np.linalg.inv(look_at(cam.eye, cam.target, cam.up))
    out.add(pyrender.PerspectiveCamera(yfov=np.radians(cam.fovy), znear=cam.near, zfar=cam.far,
                                       aspectRatio=scene.image.width / scene.image.height), pose=pose)
    for light in scene.lights:
        colour, intensity = light.colour("diffuse"), light_intensity(scene, light)
        if light.is_positional:
            light_pose = np.eye(4)
            light_pose[:3, 3] = np.asarray(light.position[:3]) / light.position[3]
            out.add(pyrender.PointLight(color=colour, intensity=intensity), pose=light_pose)
        else:
            # the light travels along the pose's -z: make +z point towards the light
            z = normalize(np.asarray(light.position[:3], dtype=np.float64))
            x = normalize(np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z))
            light_pose = np.eye(4)
            light_pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
            out.add(pyrender.DirectionalLight(color=colour, intensity=intensity), pose=light_pose)
    return out


def _render(scene: refshade.Scene, pr_scene: Any, flat: bool) -> PeerImage:
    pyrender = _import()
    renderer = pyrender.OffscreenRenderer(scene.image.width, scene.image.height)
    try:
        flags = pyrender.RenderFlags.FLAT if flat else pyrender.RenderFlags.NONE
        (colour, depth), seconds = timed(lambda: renderer.render(pr_scene, flags=flags))
    finally:
        renderer.delete()
    return PeerImage(np.asarray(colour)[..., :3].copy(), np.asarray(depth) > 0, seconds)


class Renderer:
    """A pyrender scene and offscreen renderer kept for repeated draws (the benchmark)."""

    def __init__(self, scene: refshade.Scene):
        reason = _can_render(scene)
        if reason:
            raise RuntimeError(reason)
        pyrender = _import()
        self.scene = _scene(scene)
        self.renderer = pyrender.OffscreenRenderer(scene.image.width, scene.image.height)
        self.flags = pyrender.RenderFlags.NONE

    def draw(self) -> np.ndarray:
        colour, _ = self.renderer.render(self.scene, flags=self.flags)
        return colour

    def close(self) -> None:
        self.renderer.delete()


def render_gouraud_colours(scene: refshade.Scene) -> PeerImage:
    """refshade's lit, clamped Gouraud vertex colours rasterised by pyrender (FLAT flag)."""
    reason = _can_render(scene)
    if reason:
        raise RuntimeError(reason)
    from refshade._eye_space import prepare

    cam = scene.camera
    view = look_at(cam.eye, cam.target, cam.up)
    colours = []
    for mesh in refshade.tessellate(scene):
        data = prepare(scene, [mesh], view, scene.shading.specular)
        colours.append(vertex_colors(data, np.arange(len(mesh.positions)), back=False))
    return _render(scene, _scene(scene, colours), flat=True)


def brdf(n, v, l, base, rough, radiance):
    """pyrender's ``compute_brdf`` (shaders/mesh.frag), metallic 0, in NumPy on (K, 3) arrays.

    c_diff = base (1 - 0.04), f0 = 0.04; nl = clamp(n.l, 0.001, 1), nv = clamp(|n.v|, 0.001, 1),
    nh, vh clamped to [0, 1]; F = f0 + (1 - f0)(1 - vh)^5; Smith G with k = (r + 1)^2 / 8;
    GGX D with a = r^2; colour = nl radiance ((1 - F) c_diff / pi + F G D / (4 nl nv + 0.001)).
    """
    h = normalize(l + v)
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    nl = np.clip(dot(n, l), 0.001, 1.0)
    nv = np.clip(np.abs(dot(n, v)), 0.001, 1.0)
    nh = np.clip(dot(n, h), 0.0, 1.0)
    vh = np.clip(dot(v, h), 0.0, 1.0)
    c_diff = base * (1.0 - MIN_ROUGHNESS)
    f0 = MIN_ROUGHNESS
    fresnel = (f0 + (1.0 - f0) * (1.0 - vh) ** 5)[:, None]
    k = (rough + 1.0) ** 2 / 8.0
    g = (nv / (nv * (1.0 - k) + k)) * (nl / (nl * (1.0 - k) + k))
    a2 = (rough * rough) ** 2
    d = a2 / (np.pi * (nh * nh * (a2 - 1.0) + 1.0) ** 2)
    diffuse = (1.0 - fresnel) * c_diff / np.pi
    specular = fresnel * (g * d / (4.0 * nl * nv + 0.001))[:, None]
    return (nl[:, None] * radiance) * (diffuse + specular)


def predict(scene: refshade.Scene) -> tuple[np.ndarray, np.ndarray]:
    """What pyrender should show: its BRDF at refshade's interpolated points and normals,
    plus ambient and emission, then ``clamp(pow(c, 1/2.2))``; 8-bit image and coverage."""
    w, h = scene.image.width, scene.image.height
    data, fragments = rasterize_scene(scene, w, h)
    p, n = interpolate(data, fragments)
    ids = data.material_ids[fragments.face]
    base = data.front.diffuse[ids]
    rough = np.array([roughness(s) for s in data.front.shininess])[ids]
    colour = np.zeros_like(p)
    v = normalize(-p)                          # eye space: the camera at the origin
    for light, original in zip(data.lights, scene.lights):
        radiance = light_intensity(scene, original) * light.diffuse
        if light.is_positional:
            to_light = light.position[:3] / light.position[3] - p
            d2 = np.sum(to_light * to_light, axis=1, keepdims=True)
            colour += brdf(n, v, normalize(to_light), base, rough, radiance / d2)
        else:
            l = np.broadcast_to(normalize(light.position[:3]), p.shape)
            colour += brdf(n, v, l, base, rough, radiance)
    colour += base * data.global_ambient
    colour += np.maximum(data.front.emission[ids], 0.0)
    image = np.empty((h * w, 3))
    image[:] = scene.image.background
    image[fragments.pixel] = np.clip(np.power(np.maximum(colour, 0.0), 1.0 / 2.2), 0.0, 1.0)
    covered = np.zeros(h * w, dtype=bool)
    covered[fragments.pixel] = True
    return refshade.to_8bit(image.reshape(h, w, 3)), covered.reshape(h, w)


IMPLEMENTATION_BOUNDS = {"ssim": 0.999, "levels": 2, "share": 0.99}
RASTERISATION_BOUNDS = {"levels": 1, "share": 0.999}


class Pyrender(Peer):
    """pyrender 0.1.45 through OSMesa, with its own metallic-roughness shading."""

    name = "pyrender"
    model = ("pyrender shades with a metallic-roughness PBR BRDF (GGX, Smith, Schlick), a local "
             "viewer and a plain gamma 2.2: the lecture's Lambert + Phong differs from it in "
             "the highlight's shape and size, a 4 % darker diffuse (1 - F0) and point lights "
             "that always fall off as 1/d^2. The implementation row shows pyrender computes "
             "its own model as predicted.")

    def unavailable(self) -> str | None:
        return unavailable()

    def can_render(self, scene: refshade.Scene, method: str = "phong") -> str | None:
        return _can_render(scene)

    def render(self, scene: refshade.Scene, method: str = "phong", **options: Any) -> PeerImage:
        """pyrender's own shading of the translated scene (8-bit, gamma 2.2 encoded)."""
        reason = _can_render(scene)
        if reason:
            raise RuntimeError(reason)
        return _render(scene, _scene(scene), flat=False)

    def compare(self, scene: refshade.Scene, kept: Kept | None = None) -> list[PeerRow]:
        """Model gap, implementation (NumPy prediction of pyrender's BRDF) and rasterisation."""
        from .metrics import compare_images, interior_mask

        reason = _can_render(scene)
        if reason:
            return self.not_applicable(scene, "all", reason)
        name = scene_label(scene)
        kept = Kept() if kept is None else kept
        single = dataclasses.replace(scene, shading=dataclasses.replace(scene.shading,
                                                                        supersample=1))
        theirs = self.render(single)
        kept.images["pyrender (its own PBR)"] = theirs.image
        rows = []
        # 1. the model gap: the lecture's Lambert + Phong against pyrender's PBR, both linear
        lecture = render_detailed(single, specular="phong")
        mask = interior_mask(lecture.coverage, theirs.covered.astype(float))
        # pyrender encodes what it shades; its clear colour (the background) is written as is
        decoded = np.where(theirs.covered[..., None], (theirs.image / 255.0) ** 2.2,
                           theirs.image / 255.0)
        gap = compare_images(lecture.image, decoded, mask)
        kept.differences["|lecture Phong - pyrender| (model gap)"] = \
            np.abs(lecture.image - decoded).max(axis=2) * 255.0
        rows.append(PeerRow(name, self.name, "model gap", "gap",
                            {"ssim": gap.ssim, "dE2000": gap.ciede2000_mean,
                             "mean_abs": gap.mean_abs},
                            "lecture Phong vs metallic-roughness PBR, gamma 2.2 decoded",
                            theirs.seconds))
        # 2. the implementation: pyrender's own model predicted in NumPy
        predicted, covered = predict(single)
        mask = interior_mask(covered.astype(float), theirs.covered.astype(float))
        difference = level_difference(predicted, theirs.image)
        levels = difference[mask]
        kept.differences["|predicted pyrender - pyrender|"] = difference
        m = compare_images(predicted / 255.0, theirs.image / 255.0, mask)
        b = IMPLEMENTATION_BOUNDS
        ok = m.ssim >= b["ssim"] and np.mean(levels <= b["levels"]) >= b["share"]
        rows.append(PeerRow(name, self.name, "implementation", "pass" if ok else "FAIL",
                            {"ssim": m.ssim, "<=2 lvl": float(np.mean(levels <= 2)),
                             "max lvl": int(levels.max())}, seconds=theirs.seconds,
                            bounds={"ssim": f">= {b['ssim']:g}", "<=2 lvl": f">= {b['share']:g}"}))
        # 3. rasterisation: refshade's vertex colours, pyrender's interpolation
        drawn = render_gouraud_colours(single)
        ours = render_detailed(single, method="gouraud")
        mask = interior_mask(ours.coverage, drawn.covered.astype(float))
        levels = level_difference(refshade.to_8bit(ours.image), drawn.image)[mask]
        b = RASTERISATION_BOUNDS
        ok = np.mean(levels <= b["levels"]) >= b["share"]
        rows.append(PeerRow(name, self.name, "rasterisation", "pass" if ok else "FAIL",
                            {"<=1 lvl": float(np.mean(levels <= 1)), "max lvl": int(levels.max())},
                            seconds=drawn.seconds, bounds={"<=1 lvl": f">= {b['share']:g}"}))
        return rows


PEER = Pyrender()
