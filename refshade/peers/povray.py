"""POV-Ray 3.7: a ray tracer with true analytic surfaces and the lecture's own (R.V)^n.

POV-Ray is the one widely used renderer whose ``phong`` highlight is the lecture's
``(R . V)^n`` and whose primitives are exact, so it checks refshade's ``method =
"exact"`` with either specular model where no rasteriser can. The formulas below are
read from POV-Ray 3.7's source (``source/backend/render/trace.cpp``,
``source/backend/lighting/point.cpp``, ``source/backend/parser/parse.cpp``), not from its
manual:

* ambient and emission: ``pigment * (finish.ambient * ambient_light + finish.emission)``
  (``ComputeLightedTexture``), so ``pigment = d_cm``, ``ambient = a_cm / d_cm``,
  ``emission = e_cm / d_cm``, ``ambient_light = a_cs`` (the global ambient);
* diffuse: ``|n.l| * finish.diffuse * pigment * light`` (``ComputeDiffuseColour``), and a
  light is skipped where ``n.l < EPSILON`` (``ComputeOneDiffuseLight``), so with
  ``diffuse 1`` it is Lambert's ``max(n.l, 0) d_cm d_cli``;
* ``phong``: ``finish.phong * (R_eye . l)^phong_size * light`` for ``R_eye . l > 0``, ``R_eye``
  the view ray mirrored about n (``ComputePhongColour``): the lecture's ``(R . V)^n`` with
  ``s_cm = (phong, phong, phong)``; ``specular``: ``finish.specular * (n . h)^(1/roughness)
  * light`` (``ComputeSpecularColour``): OpenGL's Blinn term; both under the same ``n.l``
  gate as refshade's;
* the light's one colour plays d_cli and s_cli; its fading is ``2 / (1 + (d /
  fade_distance)^fade_power)``, or ``d^-fade_power`` with ``fade_distance 0``
  (``Attenuate_Light``): exactly OpenGL's ``1 / (k_c + k_l d + k_q d^2)`` when at most one
  of k_l, k_q is non-zero, after scaling the colour;
* a spot light with ``radius = falloff`` = the cutoff and ``tightness`` = the exponent is
  ``(-l . s)^tightness`` inside the cone, 0 outside (``Attenuate_Light``): OpenGL's spot;
* the eye vector is always the ray's: the viewer is local;
* ``no_shadow`` objects, so that no object shadows another (OpenGL lighting does not); not
  ``shadowless`` lights, which POV-Ray treats as fill lights without highlights.

Shapes go in as POV-Ray primitives (:meth:`refshade.shapes.Shape.primitive`): the die's
rounded box as the union of three slabs, twelve edge cylinders and eight corner spheres,
its pips painted through the ``object`` pattern with thin discs
(:meth:`~refshade.shapes.Shape.material_regions`).

POV-Ray cannot express, and these scenes are left out: a light's own ambient, different
diffuse and specular colours of one light, OpenGL's infinite viewer, a coloured specular
material, attenuation with both k_l and k_q, shapes without a primitive (meshes), a
die with six face materials, glColorMaterial. It renders without anti-aliasing, one ray through
each pixel's centre, to a 16-bit PPM with ``File_Gamma = 1`` (linear).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from refshade._files import timed
from refshade._pipeline import render_detailed
from refshade.material import Material
from refshade.scene import Light, Scene
from refshade.shapes import SHAPES
from refshade.transforms import look_at, model_matrix

from .base import Kept, Peer, PeerImage, PeerRow, scene_label

INSTALL_HINT = "POV-Ray is missing: run ./setup.sh as root (apt-get install povray)"
WITHIN = 1e-5
"""POV-Ray writes 16 bits (half a step: 7.6e-6) of colours computed in float32 (a relative
6e-8): a correct match is within 1e-5 of refshade's exact method. Measured on
``scenes/povray``: every pixel, silhouettes included, within 7.7e-6."""
BOUNDS = {"share_within": 0.999, "max_abs": 1.0 / 255.0}
"""99.9 % of the interior pixels within :data:`WITHIN`, none by more than a level of 255
anywhere (a ray grazing a primitive's edge may meet it on the other side in float32)."""
TIMEOUT_SECONDS = 600


@functools.lru_cache(maxsize=1)
def _executable() -> str | None:
    return shutil.which("povray")


def unavailable() -> str | None:
    return None if _executable() else INSTALL_HINT


def _vector(v: Any) -> str:
    return "<" + ", ".join(f"{float(x):.17g}" for x in v) + ">"


def _rgb(v: Any) -> str:
    return "rgb " + _vector(list(v)[:3])


def _ratio(numerator: tuple[float, ...], denominator: tuple[float, ...]) -> list[float] | None:
    """``numerator / denominator`` per channel (0 / 0 = 0); None where d = 0 but n != 0."""
    out = []
    for n, d in zip(numerator[:3], denominator[:3]):
        if d == 0.0:
            if n != 0.0:
                return None
            out.append(0.0)
        else:
            out.append(n / d)
    return out


def _material_reason(m: Material, specular_model: str) -> str | None:
    if len(set(m.specular[:3])) != 1:
        return "a coloured specular material (POV-Ray's highlight has one strength)"
    if m.specular[0] != 0.0 and m.shininess == 0.0:
        return "shininess 0 with a specular term (POV-Ray lights R.V <= 0 with 0, not 1)"
    if m.specular[0] < 0.0:
        return "a negative specular material"
    if _ratio(m.ambient, m.diffuse) is None or _ratio(m.emission, m.diffuse) is None:
        return ("an ambient or emission colour where the diffuse one is 0 (POV-Ray scales "
                "both by the pigment)")
    return None


def _fade(light: Light) -> tuple[float, float, float] | None:
    """(colour scale, fade_distance, fade_power) that give OpenGL's attenuation, or None."""
    kc, kl, kq = light.attenuation
    if not light.is_positional or (kl == 0.0 and kq == 0.0):
        return (1.0 / kc if light.is_positional else 1.0), 0.0, 0.0
    if kl != 0.0 and kq != 0.0:
        return None
    power, k = (1.0, kl) if kl != 0.0 else (2.0, kq)
    if kc == 0.0:
        return 1.0 / k, 0.0, power                      # d^-power / k
    return 1.0 / (2.0 * kc), (kc / k) ** (1.0 / power), power   # 2 / (1 + (d / fd)^p) / (2 k_c)


def _light_reason(light: Light) -> str | None:
    if any(light.ambient[:3]):
        return "a light's own ambient term"
    if not np.array_equal(light.colour("diffuse"), light.colour("specular")):
        return "different diffuse and specular colours (a POV-Ray light has one colour)"
    if _fade(light) is None:
        return "attenuation with both linear and quadratic factors"
    return None


def _can_render(scene: Scene, method: str) -> str | None:
    if scene.shading.color_mode == "index":
        return "colour-index lighting (POV-Ray renders RGB only)"
    if unavailable():
        return unavailable()
    if scene.camera.orthographic:
        return "an orthographic camera (this harness drives the peer's perspective camera only)"
    if method != "exact":
        return f'POV-Ray traces the true surface, refshade\'s method "exact" (not {method!r})'
    if not scene.light_model.local_viewer:
        return "OpenGL's infinite viewer (POV-Ray's viewer is always at the eye)"
    if scene.shading.cull == "front":
        return "front-face culling"
    for i, light in enumerate(scene.lights):
        reason = _light_reason(light)
        if reason:
            return f"lights[{i}]: {reason}"
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    for i, obj in enumerate(scene.objects):
        shape = SHAPES[obj.shape]
        if shape.primitive(obj.params) is None:
            return f"objects[{i}]: a {obj.shape} is no POV-Ray primitive"
        materials = shape.materials(obj)
        regions = shape.material_regions(obj)
        if regions is None or len({index for index, _ in regions} | {0}) != len(materials) \
                or len(materials) > 2:
            return f"objects[{i}]: materials laid out in a way POV-Ray is not told here"
        if obj.color_material is not None:
            return f"objects[{i}]: glColorMaterial"
        for material in materials:
            reason = _material_reason(material, scene.shading.specular)
            if reason:
                return f"objects[{i}]: {reason}"
        inverse = np.linalg.inv(model_matrix(obj.translate, obj.rotate, obj.scale))
        o = (inverse[:3, :3] @ eye + inverse[:3, 3])[None]
        entry, exit_ = shape.intersect(obj.params, o, np.array([[0.0, 0.0, 1.0]]))
        if np.isfinite(entry[0]) and entry[0] < 0.0 < exit_[0]:
            return f"objects[{i}]: the camera is inside the object"
    return None


def _primitive_sdl(kind: str, size: dict[str, float]) -> str:
    if kind == "sphere":
        return f"sphere {{ <0, 0, 0>, {size['radius']:.17g}"
    if kind == "box":
        h = size["half"]
        return f"box {{ {_vector((-h, -h, -h))}, {_vector((h, h, h))}"
    if kind == "cylinder":
        half = size["height"] / 2.0
        return f"cylinder {{ <0, {-half:.17g}, 0>, <0, {half:.17g}, 0>, {size['radius']:.17g}"
    if kind == "rounded_box":
        return "union { " + _rounded_box(size["half"], size["radius"])
    raise ValueError(f"no POV-Ray primitive for {kind!r}")


def _rounded_box(h: float, r: float) -> str:
    """The points within ``r`` of the box of half-width ``h``, exactly: three slabs, the
    twelve edge cylinders and the eight corner spheres (CSG union)."""
    parts = []
    for k in range(3):
        lo, hi = [-h] * 3, [h] * 3
        lo[k], hi[k] = -h - r, h + r
        parts.append(f"box {{ {_vector(lo)}, {_vector(hi)} }}")
        i, j = (a for a in range(3) if a != k)
        for si in (-h, h):
            for sj in (-h, h):
                a, b = [0.0] * 3, [0.0] * 3
                a[i] = b[i] = si
                a[j] = b[j] = sj
                a[k], b[k] = -h, h
                parts.append(f"cylinder {{ {_vector(a)}, {_vector(b)}, {r:.17g} }}")
    for corner in np.array(np.meshgrid([-h, h], [-h, h], [-h, h])).T.reshape(-1, 3):
        parts.append(f"sphere {{ {_vector(corner)}, {r:.17g} }}")
    return " ".join(parts)


def _texture(m: Material, specular_model: str) -> str:
    ambient, emission = _ratio(m.ambient, m.diffuse), _ratio(m.emission, m.diffuse)
    assert ambient is not None and emission is not None
    highlight = (f"phong {m.specular[0]:.17g} phong_size {m.shininess:.17g}"
                 if specular_model == "phong" else
                 f"specular {m.specular[0]:.17g} roughness {1.0 / max(m.shininess, 1e-300):.17g}")
    if m.specular[0] == 0.0:
        highlight = "phong 0 specular 0"
    return (f"texture {{ pigment {{ {_rgb(m.diffuse)} }} finish {{ ambient {_rgb(ambient)} "
            f"emission {_rgb(emission)} diffuse 1 brilliance 1 {highlight} }} }}")


def _painted(materials: list[Material], regions: list[tuple[int, dict[str, Any]]],
             specular_model: str) -> str:
    """The first material, and the second inside the regions (thin discs around the surface)
    through POV-Ray's ``object`` pattern: outside the object the first texture, inside the
    second."""
    base = _texture(materials[0], specular_model)
    if not regions:
        return base
    discs = []
    for _, region in regions:
        centre, normal = np.asarray(region["disc"]), np.asarray(region["normal"])
        depth = 1e-3 * region["radius"]
        discs.append(f"cylinder {{ {_vector(centre - depth * normal)}, "
                     f"{_vector(centre + depth * normal)}, {region['radius']:.17g} }}")
    return (f"texture {{ object {{ union {{ {' '.join(discs)} }} {base} "
            f"{_texture(materials[1], specular_model)} }} }}")


def scene_description(scene: Scene) -> str:
    """The scene in POV-Ray's scene description language (see the module docstring)."""
    cam, img = scene.camera, scene.image
    view = look_at(cam.eye, cam.target, cam.up)
    s, u, back = view[0, :3], view[1, :3], view[2, :3]
    height = 2.0 * np.tan(np.radians(cam.fovy) / 2.0)
    width = height * img.width / img.height
    lines = ["#version 3.7;",
             f"global_settings {{ assumed_gamma 1.0 ambient_light {_rgb(scene.light_model.ambient)} "
             "max_trace_level 5 }",
             f"background {{ {_rgb(img.background)} }}",
             # explicit vectors (no look_at): a ray through screen point (x, y) in [-1/2, 1/2]^2
             # is direction + x right + y up, exactly gluPerspective's frustum
             f"camera {{ perspective location {_vector(cam.eye)} direction {_vector(-back)} "
             f"right {_vector(s * width)} up {_vector(u * height)} }}"]
    for light in scene.lights:
        scale, distance, power = _fade(light) or (1.0, 0.0, 0.0)
        colour = light.colour("diffuse") * scale
        if not colour.any():
            continue
        if light.is_positional:
            position = np.asarray(light.position[:3]) / light.position[3]
            extra = ""
            if light.is_spot:
                extra = (f" spotlight point_at {_vector(position + np.asarray(light.spot_direction))}"
                         f" radius {light.spot_cutoff:.17g} falloff {light.spot_cutoff:.17g}"
                         f" tightness {light.spot_exponent:.17g}")
            if power:
                extra += f" fade_distance {distance:.17g} fade_power {power:g}"
            lines.append(f"light_source {{ {_vector(position)} {_rgb(colour)}{extra} }}")
        else:
            direction = np.asarray(light.position[:3])
            lines.append(f"light_source {{ {_vector(direction)} {_rgb(colour)} parallel "
                         "point_at <0, 0, 0> }")
    for obj in scene.objects:
        shape = SHAPES[obj.shape]
        primitive = shape.primitive(obj.params)
        regions = shape.material_regions(obj)
        assert primitive is not None and regions is not None
        texture = _painted(shape.materials(obj), regions, scene.shading.specular)
        matrix = model_matrix(obj.translate, obj.rotate, obj.scale)
        # POV-Ray's matrix maps row vectors: rows are the images of x, y, z, then the offset
        rows = [*matrix[:3, :3].T.ravel(), *matrix[:3, 3]]
        lines.append(f"{_primitive_sdl(*primitive)} {texture} matrix {_vector(rows)} no_shadow }}")
    return "\n".join(lines) + "\n"


def read_ppm16(path: Path) -> np.ndarray:
    """A binary PPM (P6) with maxval 65535 as float64 in [0, 1], (H, W, 3)."""
    raw = path.read_bytes()
    fields: list[bytes] = []
    offset = 0
    while len(fields) < 4:
        while raw[offset:offset + 1].isspace():
            offset += 1
        if raw[offset:offset + 1] == b"#":
            offset = raw.index(b"\n", offset) + 1
            continue
        end = offset
        while not raw[end:end + 1].isspace():
            end += 1
        fields.append(raw[offset:end])
        offset = end
    offset += 1
    magic, width, height, maxval = fields[0], int(fields[1]), int(fields[2]), int(fields[3])
    if magic != b"P6":
        raise ValueError(f"not a binary PPM: {magic!r}")
    dtype = ">u2" if maxval > 255 else "u1"
    data = np.frombuffer(raw, dtype=dtype, count=width * height * 3, offset=offset)
    return data.reshape(height, width, 3).astype(np.float64) / maxval


def _covered(scene: Scene) -> np.ndarray:
    single = dataclasses.replace(scene, shading=dataclasses.replace(scene.shading, supersample=1))
    return render_detailed(single, method="exact", margins=False).coverage > 0


class PovRay(Peer):
    """POV-Ray 3.7 (``povray``), analytic primitives, no anti-aliasing, 16-bit linear output."""

    name = "povray"
    model = ("POV-Ray traces the same analytic surfaces with the same ambient, Lambert and "
             "(R.V)^n or (N.H)^s terms, in float32 with 16-bit output: the difference is "
             "rounding, and the rays that graze a primitive's edge.")

    def unavailable(self) -> str | None:
        return unavailable()

    def can_render(self, scene: Scene, method: str = "exact") -> str | None:
        return _can_render(scene, method)

    def render(self, scene: Scene, method: str = "exact", **options: Any) -> PeerImage:
        """POV-Ray's linear image, one ray per pixel centre (``supersample`` is ignored)."""
        reason = self.can_render(scene, method)
        if reason:
            raise RuntimeError(reason)
        image, seconds = _run(scene)
        return PeerImage(image, _covered(scene), seconds)

    def compare(self, scene: Scene, kept: Kept | None = None) -> list[PeerRow]:
        """refshade's exact method (one sample per pixel) against POV-Ray, interior pixels."""
        from .metrics import compare_images, interior_mask

        reason = self.can_render(scene, "exact")
        if reason:
            return self.not_applicable(scene, "exact", reason)
        single = dataclasses.replace(scene, shading=dataclasses.replace(
            scene.shading, method="exact", supersample=1))
        ours = render_detailed(single, margins=False)
        theirs, seconds = _run(single)
        mask = interior_mask(ours.coverage)
        difference = np.abs(ours.image - theirs).max(axis=2)
        if kept is not None:
            kept.images["POV-Ray 3.7 (16-bit, linear)"] = theirs
            kept.differences["|refshade exact - POV-Ray|"] = difference * 255.0
        m = compare_images(ours.image, theirs, mask)
        within = float(np.mean(difference[mask] <= WITHIN)) if mask.any() else 1.0
        worst = float(difference.max())                 # every pixel, either one's object
        ok = within >= BOUNDS["share_within"] and worst <= BOUNDS["max_abs"]
        return [PeerRow(scene_label(scene), self.name, "exact", "pass" if ok else "FAIL",
                        {"<=1e-5": within, "max abs": worst, "dE2000": m.ciede2000_mean,
                         "ssim": m.ssim}, f"{scene.shading.specular} highlight", seconds,
                        {"<=1e-5": f">= {BOUNDS['share_within']:g}",
                         "max abs": f"<= {BOUNDS['max_abs']:.3g} (a level)"})]


def _run(scene: Scene) -> tuple[np.ndarray, float]:
    """POV-Ray's linear image of ``scene`` and its run time (the caller checked it can)."""
    executable = _executable()
    assert executable is not None
    with tempfile.TemporaryDirectory(prefix="refshade-povray-") as tmp:
        folder = Path(tmp)
        (folder / "scene.pov").write_text(scene_description(scene))
        command = [executable, "+Iscene.pov", "+Oimage.ppm", "+FP16", "File_Gamma=1.0",
                   f"+W{scene.image.width}", f"+H{scene.image.height}", "-A", "-D", "-P",
                   "+Q9", "-GA", f"+WT{os.cpu_count() or 1}"]
        environment = {**os.environ, "HOME": tmp}      # no user configuration file
        result, seconds = timed(lambda: subprocess.run(
            command, cwd=folder, capture_output=True, text=True, timeout=TIMEOUT_SECONDS,
            env=environment))
        if result.returncode != 0 or not (folder / "image.ppm").exists():
            tail = (result.stderr or result.stdout).strip().splitlines()[-3:]
            raise RuntimeError(f"povray failed (exit {result.returncode}): {' | '.join(tail)}")
        return read_ppm16(folder / "image.ppm"), seconds


PEER = PovRay()
