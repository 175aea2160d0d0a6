"""A per-pixel shader written as a user would write it, not by refshade: OpenGL 2.1's
lighting (section 2.14.1) by its own formulas, with a switch for each classic mistake.

It takes its geometry (which triangle covers each pixel, and where) from refshade's
rasteriser, and writes every formula of the lighting itself: ``tests/tools/test_verdict.py``
and ``tests/tools/test_conformance.py`` judge its images.
"""

import dataclasses
import math

import numpy as np

from refshade._pipeline import rasterize_scene
from refshade.transforms import look_at


def unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _three_phong(scene, p, n, l, k_s, shininess, light_colour, dtype):
    """three.js's MeshPhongMaterial highlight from its shader chunks (r150+): in
    ``lights_phong_pars_fragment.glsl.js`` ``RE_Direct_BlinnPhong`` adds ``irradiance *
    BRDF_BlinnPhong(...)`` with ``irradiance = saturate(n.l) * light colour``; in
    ``bsdfs.glsl.js`` ``BRDF_BlinnPhong = F * (G * D)``, ``G = 0.25``, ``D = (1/pi) (s/2 +
    1) pow(saturate(n.h), s)``, ``F = F_Schlick(k_s, 1, saturate(v.h))`` with Epic's
    ``fresnel = exp2((-5.55473 v.h - 6.98316) v.h)``, ``F = k_s (1 - fresnel) + fresnel``.
    The view direction is ``normalize(-position)`` under a perspective camera; the light's
    intensity is multiplied by pi, as the integration example does for Lambert."""
    eye = np.array([0, 0, 1], dtype) if scene.camera.orthographic else unit(-p)
    h = unit(l + eye)
    n_dot_l = np.clip(np.sum(n * l, axis=-1), 0, 1)
    n_dot_h = np.clip(np.sum(n * h, axis=-1), 0, 1)
    v_dot_h = np.clip(np.sum(eye * h, axis=-1), 0, 1)
    fresnel = np.exp2((-5.55473 * v_dot_h - 6.98316) * v_dot_h)[:, None]
    f = k_s * (1 - fresnel) + fresnel
    d = (1 / math.pi) * (shininess * 0.5 + 1) * n_dot_h ** shininess
    return math.pi * (n_dot_l * 0.25 * d)[:, None] * f * light_colour


def _user_lighting(scene, made, data, table_ids, back, view, dtype):
    """``light_at(p, n)``: the colour at eye-space points with normals, each point of the
    material ``table_ids`` (back material where ``back``), the mistakes ``made``."""
    # two-side-abs: the back faces keep the front material and take |n.l|, |n.h|
    back_material = back & ("two-side-abs" not in made)
    clamped = (lambda c: np.clip(c, 0, 1)) if "light-colours-clamped" in made else (lambda c: c)

    def material(name):
        front, rear = getattr(data.front, name)[table_ids], getattr(data.back, name)[table_ids]
        chosen = np.where(back_material[:, None] if rear.ndim == 2 else back_material, rear, front)
        return (chosen if name == "shininess" else clamped(chosen)).astype(dtype)

    amb, dif, spe, emi = (material(k) for k in ("ambient", "diffuse", "specular", "emission"))
    shin = material("shininess")
    if "exponents-clamped-128" in made:            # GL 2.1's range for GL_SHININESS
        shin = np.minimum(shin, 128.0)
    if "specular-times-diffuse" in made:
        spe = spe * dif

    def light_at(p, n):
        """The colour at eye-space points p with normals n (arrays of the same length)."""
        a_cs = clamped(np.asarray(scene.light_model.ambient[:3], dtype))
        if "ambient-missing" in made:
            a_cs = np.zeros(3, dtype)
        over_pi = 1.0 / math.pi if "lambert-over-pi" in made else 1.0   # three.js's BRDF_Lambert
        a_cs = a_cs * over_pi
        colour = emi + amb * a_cs
        world = "lights-in-world-space" in made
        for light in scene.lights:
            pos = np.asarray(light.position, float) if world else view @ np.asarray(light.position, float)
            pos = pos.astype(dtype)
            if pos[3] != 0:
                to_light = pos[:3] / pos[3] - p
                dist = np.linalg.norm(to_light, axis=-1)
                l_unit = to_light / dist[:, None]
                l = to_light if "light-vector-not-normalised" in made else l_unit
                k = light.attenuation
                att = 1.0 / (k[0] + k[1] * dist + k[2] * dist * dist)
                if "attenuation-ignored" in made:
                    att = np.ones_like(dist)
            else:
                l_unit = l = np.broadcast_to(unit(pos[:3]), p.shape)
                att = np.ones(len(p), dtype)
            if light.spot_cutoff != 180 and "spot-ignored" not in made:
                given = np.asarray(light.spot_direction, float)
                untransformed = world or "spot-direction-not-transformed" in made
                s = unit((given if untransformed else view[:3, :3] @ given).astype(dtype))
                cos_angle = -(l_unit @ s)
                exponent = light.spot_exponent
                if "exponents-clamped-128" in made:
                    exponent = min(exponent, 128.0)
                att = att * np.where(cos_angle >= math.cos(math.radians(light.spot_cutoff)),
                                     np.maximum(cos_angle, 0) ** exponent, 0.0)
            n_dot_l = np.sum(n * l, axis=-1)
            absolute = back if "two-side-abs" in made else np.zeros(len(p), bool)
            n_dot_l = np.where(absolute, np.abs(n_dot_l), n_dot_l)
            diffuse = n_dot_l if "lambert-not-clamped" in made else np.maximum(n_dot_l, 0)
            eye = unit(-p) if scene.light_model.local_viewer else np.array([0, 0, 1], dtype)
            if "viewer-reversed" in made:
                eye = -eye
            blinn = scene.shading.specular == "blinn"
            if "phong-blinn-swapped" in made:
                blinn = not blinn
            if blinn:
                toward = l if "light-vector-not-normalised" in made else l_unit
                cosine = np.sum(n * unit(toward + eye), axis=-1)
            else:
                mirrored = 2 * n_dot_l[:, None] * n - l
                cosine = np.sum(mirrored * eye, axis=-1)
            cosine = np.where(absolute, np.abs(cosine), cosine)
            highlight = np.maximum(cosine, 0) ** shin
            if "specular-not-gated" not in made:
                highlight = np.where(n_dot_l > 0, highlight, 0.0)
            a_cl = np.zeros(3) if made & {"ambient-missing", "light-ambient-missing"} \
                else clamped(np.asarray(light.ambient[:3]))
            d_cl = clamped(np.asarray(light.diffuse[:3], dtype))
            # one colour per light: the diffuse one lights the highlight too
            s_cl = d_cl if "specular-from-diffuse" in made else clamped(np.asarray(light.specular[:3], dtype))
            specular = highlight[:, None] * spe * s_cl
            if "three-phong" in made:
                specular = _three_phong(scene, p, n, l, spe, shin, s_cl, dtype)
            colour = colour + att[:, None] * (
                over_pi * (amb * a_cl.astype(dtype) + diffuse[:, None] * dif * d_cl) + specular)
        return np.clip(colour, 0, 1)

    return light_at


def shade_like_a_user(scene, mistake=None, dtype=np.float64, reverse=False):
    """The scene's image as a hand-written per-pixel shader would draw it (linear, [0, 1]),
    with ``mistake`` made (an id, or a tuple of ids made together)."""
    made = set(mistake) if isinstance(mistake, tuple) else {mistake}
    if "viewer-swapped" in made:
        scene = dataclasses.replace(scene, light_model=dataclasses.replace(
            scene.light_model, local_viewer=not scene.light_model.local_viewer))
    if "half-pixel-shift" in made:         # a frustum half a pixel wider on every side
        w, h = scene.image.width, scene.image.height
        fovy = math.degrees(2 * math.atan(math.tan(math.radians(scene.camera.fovy) / 2) * (h + 1) / h))
        wider = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, fovy=fovy),
                                    image=dataclasses.replace(scene.image, width=w + 1, height=h + 1))
        return shade_like_a_user(wider, tuple(made - {"half-pixel-shift"}), dtype)[:h, :w]
    w, h = scene.image.width, scene.image.height
    data, frags = rasterize_scene(scene, w, h)
    view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
    tri = data.faces[frags.face]
    bary = frags.weights.astype(dtype)
    if reverse:                     # the same interpolation summed in the other order
        tri, bary = tri[:, ::-1], bary[:, ::-1]
    two_side = scene.light_model.two_side and "two-side-ignored" not in made
    back = ~frags.front if two_side else np.zeros(len(frags.face), bool)
    light_at = _user_lighting(scene, made, data, data.material_ids[frags.face], back, view, dtype)

    positions = data.positions.astype(dtype)
    normals = data.normals.astype(dtype)
    sign = np.where(back, -1.0, 1.0).astype(dtype)[:, None]
    if "per-vertex-lighting" in made:
        colours = np.stack([light_at(positions[tri[:, k]], sign * normals[tri[:, k]])
                            for k in range(3)], axis=1)
        colour = np.einsum("kv,kvc->kc", bary, colours)
    else:
        p = np.einsum("kv,kvc->kc", bary, positions[tri])
        if "flat-normals" in made:
            corners = positions[tri]
            n = unit(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
            n = np.where(np.sum(n * normals[tri[:, 0]], axis=-1, keepdims=True) < 0, -n, n)
        else:
            n = np.einsum("kv,kvc->kc", bary, normals[tri])
            if "normal-not-renormalised" not in made:
                n = unit(n)
        colour = light_at(p, sign * n)
    image = np.empty((h * w, 3))
    image[:] = scene.image.background
    image[frags.pixel] = colour
    image = image.reshape(h, w, 3)
    if "srgb-encoded" in made:
        image = np.where(image <= 0.0031308, 12.92 * image, 1.055 * image ** (1 / 2.4) - 0.055)
    elif made & {"gamma-2.2", "gamma-2.2-as-srgb"}:    # the latter checked as sRGB
        image = image ** (1 / 2.2)
    elif "channels-swapped" in made:
        image = image[..., [2, 1, 0]]
    elif "flipped-vertically" in made:
        image = image[::-1]
    return image


def lit_vertices_like_a_user(scene, mistake=None):
    """(V, 2, 3): every vertex lit as a hand-written per-vertex lighting would light it,
    front (its material, its normal) and back (under two-sided lighting the back material,
    the normal reversed; else the front colour), in the export's vertex order, with
    ``mistake`` made."""
    made = set(mistake) if isinstance(mistake, tuple) else {mistake}
    if "viewer-swapped" in made:
        scene = dataclasses.replace(scene, light_model=dataclasses.replace(
            scene.light_model, local_viewer=not scene.light_model.local_viewer))
    data, _ = rasterize_scene(scene, 2, 2)
    view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
    count = len(data.positions)
    sides = []
    two_side = scene.light_model.two_side and "two-side-ignored" not in made
    for back in (False, True) if two_side else (False,):
        facing = np.full(count, back)
        light_at = _user_lighting(scene, made, data, data.vertex_material, facing, view, np.float64)
        sides.append(light_at(data.positions, -data.normals if back else data.normals))
    return np.stack(sides * (3 - len(sides)), axis=1)      # one-sided: a back face shows the front


def to_levels(image, rounding=np.rint):
    return rounding(np.clip(image, 0, 1) * 255).astype(np.uint8)
