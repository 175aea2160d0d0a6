"""``refshade check`` against mistakes made by a shader written here, not by refshade.

``shade_like_a_user`` below is an independent per-pixel implementation of OpenGL 2.1's
lighting (section 2.14.1) with a switch for each classic mistake. It takes its geometry
(which triangle covers each pixel, and where) from refshade's rasteriser, and writes
every formula itself. Every mistake that shows in a scene must fail there with its id
as the first explanation; correct renders sampled differently must pass.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade._pipeline import rasterize_scene
from refshade.tools.check import check_image
from refshade.tools.mistakes import MISTAKES
from refshade.transforms import look_at

SCENES = Path(__file__).resolve().parents[2] / "scenes" / "check"
NAMES = ["die", "sphere-two-lights", "spot-card", "backlit"]


def unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def shade_like_a_user(scene, mistake=None, dtype=np.float64, reverse=False):
    """The scene's image as a hand-written per-pixel shader would draw it (linear, [0, 1])."""
    if mistake == "viewer-swapped":
        scene = dataclasses.replace(scene, light_model=dataclasses.replace(
            scene.light_model, local_viewer=not scene.light_model.local_viewer))
    if mistake == "half-pixel-shift":         # a frustum half a pixel wider on every side
        w, h = scene.image.width, scene.image.height
        fovy = math.degrees(2 * math.atan(math.tan(math.radians(scene.camera.fovy) / 2) * (h + 1) / h))
        wider = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, fovy=fovy),
                                    image=dataclasses.replace(scene.image, width=w + 1, height=h + 1))
        return shade_like_a_user(wider, None, dtype)[:h, :w]
    w, h = scene.image.width, scene.image.height
    data, frags = rasterize_scene(scene, w, h)
    view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
    tri = data.faces[frags.face]
    bary = frags.weights.astype(dtype)
    if reverse:                     # the same interpolation summed in the other order
        tri, bary = tri[:, ::-1], bary[:, ::-1]
    two_side = scene.light_model.two_side and mistake != "two-side-ignored"
    back = ~frags.front if two_side else np.zeros(len(frags.face), bool)
    table_ids = data.material_ids[frags.face]

    def material(name):
        front, rear = getattr(data.front, name)[table_ids], getattr(data.back, name)[table_ids]
        return np.where(back[:, None] if rear.ndim == 2 else back, rear, front).astype(dtype)

    amb, dif, spe, emi = (material(k) for k in ("ambient", "diffuse", "specular", "emission"))
    shin = material("shininess")
    if mistake == "specular-times-diffuse":
        spe = spe * dif

    def light_at(p, n, per_vertex=False):
        """The colour at eye-space points p with normals n (arrays of the same length)."""
        a_cs = np.asarray(scene.light_model.ambient[:3], dtype)
        if mistake == "ambient-missing":
            a_cs = np.zeros(3, dtype)
        colour = emi + amb * a_cs
        for light in scene.lights:
            pos = (view @ np.asarray(light.position, float)).astype(dtype)
            if pos[3] != 0:
                to_light = pos[:3] / pos[3] - p
                dist = np.linalg.norm(to_light, axis=-1)
                l_unit = to_light / dist[:, None]
                l = to_light if mistake == "light-vector-not-normalised" else l_unit
                k = light.attenuation
                att = 1.0 / (k[0] + k[1] * dist + k[2] * dist * dist)
                if mistake == "attenuation-ignored":
                    att = np.ones_like(dist)
            else:
                l_unit = l = np.broadcast_to(unit(pos[:3]), p.shape)
                att = np.ones(len(p), dtype)
            if light.spot_cutoff != 180 and mistake != "spot-ignored":
                s = unit((view[:3, :3] @ np.asarray(light.spot_direction, float)).astype(dtype))
                cos_angle = -(l_unit @ s)
                att = att * np.where(cos_angle >= math.cos(math.radians(light.spot_cutoff)),
                                     np.maximum(cos_angle, 0) ** light.spot_exponent, 0.0)
            n_dot_l = np.sum(n * l, axis=-1)
            diffuse = n_dot_l if mistake == "lambert-not-clamped" else np.maximum(n_dot_l, 0)
            eye = unit(-p) if scene.light_model.local_viewer else np.array([0, 0, 1], dtype)
            blinn = scene.shading.specular == "blinn"
            if mistake == "phong-blinn-swapped":
                blinn = not blinn
            if blinn:
                cosine = np.sum(n * unit(l_unit + eye), axis=-1) if mistake != \
                    "light-vector-not-normalised" else np.sum(n * unit(l + eye), axis=-1)
            else:
                mirrored = 2 * n_dot_l[:, None] * n - l
                cosine = np.sum(mirrored * eye, axis=-1)
            highlight = np.maximum(cosine, 0) ** shin
            if mistake != "specular-not-gated":
                highlight = np.where(n_dot_l > 0, highlight, 0.0)
            a_cl = np.zeros(3) if mistake == "ambient-missing" else np.asarray(light.ambient[:3])
            colour = colour + att[:, None] * (
                amb * a_cl.astype(dtype) + diffuse[:, None] * dif * np.asarray(light.diffuse[:3], dtype)
                + highlight[:, None] * spe * np.asarray(light.specular[:3], dtype))
        return np.clip(colour, 0, 1)

    positions = data.positions.astype(dtype)
    normals = data.normals.astype(dtype)
    sign = np.where(back, -1.0, 1.0).astype(dtype)[:, None]
    if mistake == "per-vertex-lighting":
        colours = np.stack([light_at(positions[tri[:, k]], sign * normals[tri[:, k]])
                            for k in range(3)], axis=1)
        colour = np.einsum("kv,kvc->kc", bary, colours)
    else:
        p = np.einsum("kv,kvc->kc", bary, positions[tri])
        if mistake == "flat-normals":
            corners = positions[tri]
            n = unit(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
            n = np.where(np.sum(n * normals[tri[:, 0]], axis=-1, keepdims=True) < 0, -n, n)
        else:
            n = np.einsum("kv,kvc->kc", bary, normals[tri])
            if mistake != "normal-not-renormalised":
                n = unit(n)
        colour = light_at(p, sign * n)
    image = np.empty((h * w, 3))
    image[:] = scene.image.background
    image[frags.pixel] = colour
    image = image.reshape(h, w, 3)
    if mistake == "srgb-encoded":
        image = np.where(image <= 0.0031308, 12.92 * image, 1.055 * image ** (1 / 2.4) - 0.055)
    elif mistake == "gamma-2.2":
        image = image ** (1 / 2.2)
    elif mistake == "channels-swapped":
        image = image[..., [2, 1, 0]]
    elif mistake == "flipped-vertically":
        image = image[::-1]
    return image


@pytest.fixture(scope="module")
def scenes():
    return {name: refshade.load_scene(SCENES / f"{name}.toml") for name in NAMES}


def to_levels(image, rounding=np.rint):
    return rounding(np.clip(image, 0, 1) * 255).astype(np.uint8)


@pytest.mark.parametrize("name", NAMES)
def test_the_users_correct_shader_passes(scenes, name):
    verdict = check_image(scenes[name], to_levels(shade_like_a_user(scenes[name])))
    assert verdict.passed, verdict.report()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("variant", ["float32", "float32-reversed-order", "truncation",
                                     "supersampled-2x2", "supersampled-4x4"])
def test_correct_renders_sampled_differently_pass(scenes, name, variant):
    scene = scenes[name]
    if variant.startswith("float32"):
        image = to_levels(shade_like_a_user(scene, dtype=np.float32,
                                            reverse=variant.endswith("order")))
    elif variant == "truncation":
        image = to_levels(shade_like_a_user(scene), rounding=np.floor)
    else:
        image = refshade.to_8bit(refshade.render(scene, supersample=int(variant[-1])))
    verdict = check_image(scene, image)
    assert verdict.passed, f"{variant}: {verdict.report()}"


@pytest.mark.peers
@pytest.mark.parametrize("path", sorted((SCENES.parent / "opengl").glob("*.toml"))
                         + [SCENES.parent / "die.toml"], ids=lambda p: p.stem)
def test_mesas_own_images_pass(path):
    from refshade.peers import opengl

    if opengl.unavailable():
        pytest.skip(opengl.unavailable())
    scene = opengl.like_for_like(refshade.load_scene(path), "gouraud")
    if opengl.PEER.can_render(scene, "gouraud"):
        pytest.skip(opengl.PEER.can_render(scene, "gouraud"))
    verdict = check_image(scene, opengl.PEER.render(scene, "gouraud").image)
    assert verdict.passed, verdict.report()


CONFUSION = []
VISIBLE_LEVELS = 6
VISIBLE_SHARE = 0.005
"""A mistake is visible in a scene when it moves at least 0.5 % of the object's pixels by
6 levels or more (three times the tolerance, 2.4 % of the range): what a person sees side
by side. Smaller effects may still fail (the verdict is stricter), but need not."""


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("mistake", MISTAKES)
def test_every_visible_mistake_fails_and_is_named_first(scenes, name, mistake):
    scene = scenes[name]
    correct = to_levels(shade_like_a_user(scene)).astype(int)
    wrong = to_levels(shade_like_a_user(scene, mistake))
    covered = refshade.render_detailed(scene, margins=False).coverage > 0
    visible = int((np.abs(wrong.astype(int) - correct).max(axis=-1) >= VISIBLE_LEVELS).sum())
    verdict = check_image(scene, wrong)
    first = verdict.diagnosis[0].id if verdict.diagnosis else "-"
    CONFUSION.append((name, mistake, visible, "PASS" if verdict.passed else "FAIL", first))
    print(f"\n{name:<18} {mistake:<28} visible {visible:>6}  "
          f"{'PASS' if verdict.passed else 'FAIL'}  first: {first}")
    if visible < VISIBLE_SHARE * covered.sum():
        pytest.skip(f"{mistake} does not show in {name} ({visible} pixels off by "
                    f">= {VISIBLE_LEVELS} levels)")
    assert not verdict.passed, verdict.report()
    assert first == mistake, verdict.report()
