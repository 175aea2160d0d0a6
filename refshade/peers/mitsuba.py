"""Mitsuba 3 for the diffuse cases: an independent Monte Carlo witness of Lambert's law.

Mitsuba has no Phong BSDF, so only scenes of Lambert, ambient and emission under
point or directional lights compare exactly (``anchors.md``). The mapping:

* diffuse BSDF, reflectance = d_cm (f = d_cm / pi), one render per light, summed;
* point light at the light's position, intensity = pi d_cli (irradiance
  I cos / d^2 gives d_cm d_cli cos / d^2: OpenGL's k = (0, 0, 1), the lecture's 1/d^2);
* directional light, ``direction`` = where the light travels (-L), irradiance = pi d_cli;
* ambient: a separate render with reflectance = a_cm under a constant environment of
  radiance a_cs, ``emitter_samples = 0, bsdf_samples = 1``: every unoccluded sample of a
  convex object is exactly a_cm a_cs (zero variance); emission: one more render in
  which the object is an area emitter of radiance e_cm, seen directly;
* box pixel filter, ``fov_axis = "y"``, linear output (no ``convert_to_bitmap``).

Pixels are averages over the pixel area, so the reference is refshade's exact method
supersampled with a box filter. Only one convex object is applicable: Mitsuba
shadows and occludes, OpenGL lighting does not.
"""

from __future__ import annotations

import dataclasses
import functools
import glob
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import refshade
from refshade._files import timed
from refshade._pipeline import render_detailed
from refshade.shapes import SHAPES
from refshade.transforms import model_matrix

from .base import Kept, Peer, PeerImage, PeerRow, scene_label


def _find_libllvm() -> str | None:
    """The newest libLLVM >= 16 on this machine (Dr.Jit's LLVM backend needs one)."""
    best = None
    for path in glob.glob("/usr/lib/*/libLLVM*.so*") + glob.glob("/usr/lib/llvm-*/lib/libLLVM*.so*"):
        m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
        if m and int(m.group(1)) >= 16 and (best is None or int(m.group(1)) > best[0]):
            best = (int(m.group(1)), path)
    return best[1] if best else None


_PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
scene = mi.load_dict({"type": "scene", "integrator": {"type": "direct"}, "sensor": {"type": "perspective",
    "film": {"type": "hdrfilm", "width": 4, "height": 4}}, "s": {"type": "sphere"}})
mi.render(scene, spp=1)
"""


@functools.lru_cache(maxsize=1)
def variant() -> str:
    """``llvm_ad_rgb`` when Dr.Jit's LLVM backend works here (tried in a child process,
    since a bad LLVM aborts the process), else ``scalar_rgb``."""
    library = None if "DRJIT_LIBLLVM_PATH" in os.environ else _find_libllvm()
    if library:
        os.environ["DRJIT_LIBLLVM_PATH"] = library
    try:
        ok = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, timeout=120,
                            env=os.environ.copy()).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    return "llvm_ad_rgb" if ok else "scalar_rgb"


@functools.lru_cache(maxsize=1)
def unavailable() -> str | None:
    try:
        import mitsuba  # noqa: F401
    except ImportError as exc:
        return f"mitsuba is not installed (./setup.sh installs it): {exc}"
    return None


def _mi():
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant(variant())
    return mi


def _can_render(scene: refshade.Scene) -> str | None:
    """None when Mitsuba renders ``scene`` with the same model, else why not."""
    if scene.shading.color_mode == "index":
        return "colour-index lighting (Mitsuba renders spectra or RGB, never colour indices)"
    if unavailable():
        return unavailable()
    if scene.camera.orthographic:
        return "an orthographic camera (this harness drives the peer's perspective camera only)"
    if len(scene.objects) != 1:
        return "only one convex object: Mitsuba shadows and occludes, OpenGL lighting does not"
    obj = scene.objects[0]
    shape = SHAPES[obj.shape]
    if not (shape.convex and shape.analytic):
        return f"a {obj.shape} may be non-convex (self-shadowing) and has no exact reference"
    primitive = shape.primitive(obj.params)
    if primitive and primitive[0] == "sphere" and len(set(np.round(np.abs(obj.scale), 12))) != 1:
        return "a non-uniformly scaled sphere (Mitsuba's sphere takes similarity transforms only)"
    if scene.light_model.two_side:
        return "two-sided lighting (a diffuse BSDF is one-sided)"
    if scene.shading.cull != "none":
        return "face culling"
    if obj.color_material is not None:
        return "glColorMaterial vertex colours"
    materials = SHAPES[obj.shape].materials(obj)
    for light_index, light in enumerate(scene.lights):
        where = f"lights[{light_index}]"
        if light.is_spot:
            return f"{where}: a spot light (Mitsuba's spot has another falloff)"
        if any(light.ambient[:3]):
            return f"{where}: a light's own ambient term"
        if light.is_positional and (light.constant_attenuation, light.linear_attenuation,
                                    light.quadratic_attenuation) != (0.0, 0.0, 1.0):
            return f"{where}: a point light's fall-off is 1/d^2 (k = (0, 0, 1)) in Mitsuba"
        if min(light.colour("diffuse")) < 0:
            return f"{where}: negative light"
        for m in materials:
            if any(np.multiply(m.specular[:3], light.colour("specular"))):
                return "a specular term: Mitsuba has no Phong BSDF"
    for m in materials:
        for name in ("diffuse", "ambient"):
            if not all(0.0 <= c <= 1.0 for c in getattr(m, name)[:3]):
                return f"a {name} reflectance outside [0, 1] is not physical"
        if min(m.emission[:3]) < 0:
            return "negative emission"
    return None


def _write_ply(path: Path, positions: np.ndarray, normals: np.ndarray, faces: np.ndarray) -> None:
    vertex = np.empty(len(positions), dtype=[("p", "<f4", 3), ("n", "<f4", 3)])
    vertex["p"], vertex["n"] = positions, normals
    face = np.empty(len(faces), dtype=[("count", "u1"), ("index", "<i4", 3)])
    face["count"], face["index"] = 3, faces
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(vertex.tobytes())
        f.write(face.tobytes())


def _shapes(scene: refshade.Scene, reflectance: str, folder: Path, emission: bool) -> dict:
    """Mitsuba shape dicts of the one object, with diffuse BSDFs of ``reflectance``."""
    mi = _mi()
    obj = scene.objects[0]
    materials = SHAPES[obj.shape].materials(obj)

    def bsdf(material):
        return {"type": "diffuse", "reflectance": {"type": "rgb",
                                                   "value": list(getattr(material, reflectance)[:3])}}

    def emitter(material):
        if emission and any(material.emission[:3]):
            return {"emitter": {"type": "area", "radiance": {"type": "rgb",
                                                             "value": list(material.emission[:3])}}}
        return {}

    m = model_matrix(obj.translate, obj.rotate, obj.scale)
    kind, size = (SHAPES[obj.shape].primitive(obj.params) or ("", {})) if len(materials) == 1 \
        else ("", {})
    if kind == "sphere":
        return {"object": {"type": "sphere", "radius": size["radius"],
                           "to_world": mi.ScalarTransform4f(m.tolist()), "bsdf": bsdf(materials[0]),
                           **emitter(materials[0])}}
    if kind == "box":
        half = size["half"]
        return {"object": {"type": "cube", "to_world": mi.ScalarTransform4f(
            (m @ np.diag([half, half, half, 1.0])).tolist()), "bsdf": bsdf(materials[0]),
            **emitter(materials[0])}}
    # anything else (Mitsuba's cylinder has no caps): a fine tessellation, one mesh per
    # material (Mitsuba has one BSDF per shape)
    mesh = refshade.tessellate(_refined(scene))[0]
    shapes = {}
    for index, material in enumerate(mesh.materials):
        faces = mesh.faces[mesh.material_ids == index]
        if not len(faces):
            continue
        used, compact = np.unique(faces, return_inverse=True)
        path = folder / f"part{index}.ply"
        _write_ply(path, mesh.positions[used], mesh.normals[used], compact.reshape(-1, 3))
        shapes[f"part{index}"] = {"type": "ply", "filename": str(path), "bsdf": bsdf(material),
                                  **emitter(material)}
    return shapes


def _refined(scene: refshade.Scene) -> refshade.Scene:
    """The object tessellated finely enough that its facets stay below Mitsuba's noise."""
    obj = scene.objects[0]
    fine = dataclasses.replace(obj, params=SHAPES[obj.shape].fine_params(obj.params))
    return dataclasses.replace(scene, objects=(fine,))


def _sensor(scene: refshade.Scene, spp: int, seed: int) -> dict:
    mi = _mi()
    cam, img = scene.camera, scene.image
    return {"type": "perspective", "fov": cam.fovy, "fov_axis": "y", "near_clip": cam.near,
            "far_clip": cam.far,
            "to_world": mi.ScalarTransform4f().look_at(origin=list(cam.eye), target=list(cam.target),
                                                       up=list(cam.up)),
            "film": {"type": "hdrfilm", "width": img.width, "height": img.height,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed}}


LOADED_KEPT = 4
"""Scenes whose loaded Mitsuba passes are kept (a sweep renders one scene at many spp)."""
_loaded: dict[str, list[Any]] = {}


def render(scene: refshade.Scene, spp: int = 64, seed: int = 0) -> tuple[np.ndarray, float]:
    """Mitsuba's linear image (H, W, 3), top row first, and the render time in seconds
    (all passes, scene loading excluded). The loaded passes of the last
    :data:`LOADED_KEPT` scenes are kept: ``mi.render`` takes the sample count and seed
    per call, so another ``spp`` of the same scene needs no new load."""
    reason = _can_render(scene)
    if reason:
        raise RuntimeError(reason)
    mi = _mi()
    key = repr(scene)
    if key not in _loaded:
        if len(_loaded) >= LOADED_KEPT:
            _loaded.pop(next(iter(_loaded)))
        _loaded[key] = _load_passes(scene, spp, seed)
    total = np.zeros((scene.image.height, scene.image.width, 3))
    seconds = 0.0
    for index, loaded in enumerate(_loaded[key]):
        image, elapsed = timed(lambda: np.array(mi.render(loaded, spp=spp, seed=seed + 7919 * index)))
        seconds += elapsed
        total += image[..., :3]
    return total, seconds


def _load_passes(scene: refshade.Scene, spp: int, seed: int) -> list[Any]:
    """One loaded Mitsuba scene per pass: each light's diffuse light, the ambient light as a
    constant environment, the emission seen directly."""
    mi = _mi()
    loaded = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        passes = []
        for light in scene.lights:
            if not any(light.colour("diffuse")):
                continue
            value = {"type": "rgb", "value": list(np.pi * light.colour("diffuse"))}
            if light.is_positional:
                emitter = {"type": "point", "intensity": value,
                           "position": list(np.asarray(light.position[:3]) / light.position[3])}
            else:
                emitter = {"type": "directional", "irradiance": value,
                           "direction": list(-np.asarray(light.position[:3]))}
            passes.append(({"light": emitter}, "diffuse", False,
                           {"type": "direct", "hide_emitters": True}))
        materials = SHAPES[scene.objects[0].shape].materials(scene.objects[0])
        if any(scene.light_model.ambient[:3]) and any(any(m.ambient[:3]) for m in materials):
            environment = {"env": {"type": "constant", "radiance": {
                "type": "rgb", "value": list(scene.light_model.ambient[:3])}}}
            passes.append((environment, "ambient", False,
                           {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1,
                            "hide_emitters": True}))
        if any(any(m.emission[:3]) for m in materials):
            # seen directly, with no other light: the emitted radiance, background black
            passes.append(({}, "ambient", True,
                           {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}))
        for index, (emitters, reflectance, emission, integrator) in enumerate(passes):
            description = {"type": "scene", "integrator": integrator,
                           "sensor": _sensor(scene, spp, seed + 7919 * index), **emitters,
                           **_shapes(scene, reflectance, folder, emission)}
            loaded.append(mi.load_dict(description))     # reads the PLY files now
    return loaded


SPP = 256
"""At 256 samples per pixel Mitsuba's noise at a pixel straddling a pip edge (reflectance
0.8 against 0.03, so a per-sample standard deviation up to 0.4) is 0.4 / 16 = 0.025, and
far less inside faces: the interior's mean absolute error stays well under 0.005
(measured 0.0011 on the matte die), and SSIM above 0.999 (0.9989 at 64 spp)."""
BOUNDS = {"mean_abs": 0.005, "ssim": 0.999, "ciede2000_mean": 0.5}
REFERENCE_SUPERSAMPLE = 8


def exact_reference(scene: refshade.Scene) -> refshade.Rendered:
    """refshade's exact method box-filtered 8 x 8: pixel averages, as Mitsuba's box filter."""
    return render_detailed(scene, method="exact", supersample=REFERENCE_SUPERSAMPLE)


class Mitsuba(Peer):
    """Mitsuba 3 (LLVM or scalar RGB variant) on the diffuse cases, by Monte Carlo."""

    name = "mitsuba"
    model = ("Mitsuba renders the same Lambert model by Monte Carlo (diffuse BSDF, point and "
             "directional lights scaled by pi, ambient as a constant environment), so the "
             "difference is its noise, which falls as 1/sqrt(spp).")

    def unavailable(self) -> str | None:
        return unavailable()

    def can_render(self, scene: refshade.Scene, method: str = "exact") -> str | None:
        if method != "exact":
            return f"Mitsuba traces the true surface, refshade's method \"exact\" (not {method!r})"
        return _can_render(scene)

    def render(self, scene: refshade.Scene, method: str = "exact", **options: Any) -> PeerImage:
        """Mitsuba's linear image at ``spp`` (option, default 256) samples per pixel."""
        reason = self.can_render(scene, method)
        if reason:
            raise RuntimeError(reason)
        image, seconds = render(scene, spp=options.get("spp", SPP), seed=options.get("seed", 0))
        covered = render_detailed(scene, method="exact", supersample=1,
                                  margins=False).coverage > 0
        return PeerImage(np.clip(image, 0.0, 1.0), covered, seconds)

    def compare(self, scene: refshade.Scene, kept: Kept | None = None,
                spp: int = SPP) -> list[PeerRow]:
        """refshade's exact method, box-filtered 8 x 8, against Mitsuba at ``spp``."""
        from .metrics import compare_images, interior_mask

        reason = self.can_render(scene, "exact")
        if reason:
            return self.not_applicable(scene, "diffuse", reason)
        reference = exact_reference(scene)
        image, seconds = render(scene, spp=spp)
        image = np.clip(image, 0.0, 1.0)
        if kept is not None:
            kept.images[f"Mitsuba, {spp} spp"] = image
            kept.differences["|refshade exact - Mitsuba|"] = \
                np.abs(reference.image - image).max(axis=2) * 255.0
        m = compare_images(reference.image, image, interior_mask(reference.coverage))
        b = BOUNDS
        ok = (m.mean_abs <= b["mean_abs"] and m.ssim >= b["ssim"]
              and m.ciede2000_mean <= b["ciede2000_mean"])
        return [PeerRow(scene_label(scene), self.name, "diffuse", "pass" if ok else "FAIL",
                        {"mean_abs": m.mean_abs, "ssim": m.ssim, "dE2000": m.ciede2000_mean,
                         "spp": spp}, f"{variant()}", seconds,
                        {"mean_abs": f"<= {b['mean_abs']:g}", "ssim": f">= {b['ssim']:g}",
                         "dE2000": f"<= {b['ciede2000_mean']:g}"})]


def convergence(scene: refshade.Scene, spps: tuple[int, ...] = (1, 4, 16, 64, 256, 1024)
                ) -> list[dict[str, float]]:
    """Mitsuba's error against the exact reference, and its render time, at each spp."""
    from .metrics import compare_images, interior_mask

    reference = exact_reference(scene)
    mask = interior_mask(reference.coverage)
    rows = []
    for spp in spps:
        image, seconds = render(scene, spp=spp)
        m = compare_images(reference.image, np.clip(image, 0.0, 1.0), mask)
        rows.append({"spp": spp, "seconds": seconds, "rmse": m.rmse, "mean_abs": m.mean_abs,
                     "ssim": m.ssim, "ciede2000_mean": m.ciede2000_mean})
    return rows


PEER = Mitsuba()
