"""Issue 25: the conformance envelope, and the honest diagnosis on mistakes made elsewhere.

The renders judged here come from an independent model rasteriser (``model_raster``: its own
edge functions, tie rules, sub-pixel snapping and interpolation) and from the hand-written
shader of ``test_verdict``, never from refshade's rasteriser under the rules being tested.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from model_raster import ROTATED, model_render
from user_shader import shade_like_a_user, to_levels

import refshade
from refshade._pipeline import sample, with_overrides
from refshade.engines.records import Rules
from refshade.tools.check import check_image
from refshade.verify.envelope import TIES, envelope, envelope_rules

ROOT = Path(__file__).resolve().parents[2] / "scenes"
SCENES = ["check/die", "check/sphere-two-lights", "check/spot-card", "check/backlit",
          "opengl/two-side", "opengl/color-material", "opengl/face-materials",
          "opengl/orthographic", "opengl/cylinder"]


def load(name, **overrides):
    scene = refshade.load_scene(ROOT / f"{name}.toml")
    return with_overrides(scene, **overrides) if overrides else scene


FREEDOMS = {
    "exact": {},
    "4-bit-nearest": {"bits": 4},
    "4-bit-truncated": {"bits": 4, "rounding": "floor"},
    "mirrored-ties": {"tie": "left-up"},
    "screen-linear": {"linear": True},
    "all-together": {"bits": 4, "rounding": "floor", "tie": "left-up", "linear": True},
}


@pytest.fixture(scope="module")
def scenes():
    return {name: load(name) for name in SCENES}


@pytest.mark.parametrize("freedom", FREEDOMS)
@pytest.mark.parametrize("name", SCENES)
def test_every_image_opengl_allows_passes(scenes, name, freedom):
    scene = scenes[name]
    verdict = check_image(scene, refshade.to_8bit(model_render(scene, **FREEDOMS[freedom])))
    assert verdict.passed, f"{freedom}: {verdict.report()}"
    assert not verdict.diagnosis                    # a conformant image gets no entry at all


@pytest.mark.parametrize("name", ["check/die", "opengl/color-material", "opengl/face-materials"])
def test_gl_flat_images_pass_under_every_freedom(name):
    scene = load(name, method="flat", flat="provoking")
    for freedom, options in FREEDOMS.items():
        verdict = check_image(scene, refshade.to_8bit(model_render(scene, **options)))
        assert verdict.passed, f"{freedom}: {verdict.report()}"


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights"])
def test_a_supersampled_scene_passes_on_a_rotated_sample_pattern(name):
    scene = load(name, supersample=2)
    image = model_render(scene, pattern=ROTATED, bits=4, tie="left-up", linear=True)
    verdict = check_image(scene, refshade.to_8bit(image))
    assert verdict.passed, verdict.report()
    assert "sample-pattern" in envelope_rules(sample(scene))[1]


def test_strict_judges_against_the_one_render_and_the_envelope_says_what_it_covers(scenes):
    """The two-sided sphere interpolated linearly in the window: allowed by GL, off by up to
    13 levels from the perspective-correct render."""
    scene = scenes["opengl/two-side"]
    image = refshade.to_8bit(model_render(scene, linear=True))
    assert not check_image(scene, image, strict=True).passed
    verdict = check_image(scene, image)
    assert verdict.passed, verdict.report()
    described = verdict.as_json()["envelope"]
    # 18 rasterisations and shadings, and the highlight's gate decided both ways under
    # both interpolations (members of a set: the combination is rendered)
    assert described["strict"] is False and described["needed"] is True
    assert described["renders"] == 22
    assert set(described["freedoms"]) == {"subpixel-4-bit", "tie-rule", "screen-linear",
                                          "specular-gate"}
    assert "conformance envelope: 22 renders" in verdict.report()
    assert check_image(scene, image, strict=True).as_json()["envelope"]["strict"] is True
    # an image within refshade's own render needs no envelope
    own = check_image(scene, refshade.render(scene))
    assert own.passed and not own.enveloped and own.renders == 1
    assert "conformance envelope not needed" in own.report()


@pytest.mark.parametrize("name", ["check/die", "check/sphere-two-lights", "opengl/two-side"])
def test_one_blob_just_outside_the_envelope_fails(scenes, name):
    scene = scenes[name]
    image = refshade.to_8bit(model_render(scene, **FREEDOMS["all-together"])).astype(int)
    inside = refshade.render_detailed(scene, margins=False).coverage >= 1.0
    rows, cols = np.nonzero(inside)
    y, x = int(np.median(rows)), int(np.median(cols))
    # 5 levels over a 7 x 7 blob: over the tolerance of 2 wherever the envelope is under
    # 3 levels wide, which it is away from edges
    image[y - 3:y + 4, x - 3:x + 4] += 5
    verdict = check_image(scene, np.clip(image, 0, 255).astype(np.uint8), diagnose=False)
    assert not verdict.passed
    assert any("region" in reason for reason in verdict.reasons), verdict.report()


def test_a_light_in_the_plane_of_the_surface_passes_whichever_way_rounding_gates_the_highlight():
    """stiff/light-on-surface: n.l is 0 but for rounding over the whole plane; the model's
    float arithmetic gates the highlight differently from refshade's on scattered pixels."""
    scene = load("stiff/light-on-surface")
    image = refshade.to_8bit(model_render(scene))
    assert not check_image(scene, image, strict=True, diagnose=False).passed
    verdict = check_image(scene, image)
    assert verdict.passed and "specular-gate" in verdict.freedoms, verdict.report()
    matte = load("check/die")
    matte = dataclasses.replace(matte, lights=tuple(
        dataclasses.replace(light, specular=(0.0, 0.0, 0.0, 1.0)) for light in matte.lights))
    sampled = sample(matte)
    assert "specular-gate" not in envelope(sampled, sampled.shade().image, "linear", 8).freedoms


def test_envelope_rules_cover_each_freedom_and_an_orthographic_scene_needs_no_linear_twin():
    perspective = sample(load("check/die"))
    rules, freedoms = envelope_rules(perspective)
    assert rules[0] == Rules() and len(rules) == 18
    assert {r.ties for r in rules} == {(1, -1), (-1, 1), (1, 1), (-1, -1)}
    assert any(r.snap == 1 / 16 for r in rules)
    assert sum(r.screen_linear for r in rules) == 9
    ortho, _ = envelope_rules(sample(load("opengl/orthographic")))
    assert len(ortho) == 9 and not any(r.screen_linear for r in ortho)
    exact, exact_freedoms = envelope_rules(sample(load("check/sphere-two-lights", method="exact")))
    assert exact == [Rules()] and exact_freedoms == []


def test_a_twin_under_other_interpolation_shares_the_rasterisation():
    sampled = sample(load("check/die"))
    linear = sampled.under(Rules(screen_linear=True))
    assert linear.rules.screen_linear and linear._kept is sampled._kept
    moved = sampled.under(Rules(offset=(0.25, 0.25)))
    assert moved._kept is not sampled._kept
    # the same rules give the same samples back
    assert sampled.under(Rules()) is sampled


@pytest.mark.parametrize("ties, moved", [((-1, 1), True), ((-1, -1), True), ((1, 1), False)])
@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_a_tie_rule_moves_exactly_the_samples_on_a_shared_edge(engine, ties, moved):
    """A square of two triangles seen head on, 8 x 8 pixels: the shared diagonal passes
    through 8 pixel centres; a rule that gives a slanted edge's samples to the other side
    moves those, and only those, to the other triangle, on both engines; one that differs
    from refshade's only on horizontal edges moves none."""
    scene = refshade.scene_from_dict({
        "format": 1, "image": {"width": 8, "height": 8},
        "camera": {"projection": "orthographic", "height": 2.0},
        "shading": {"method": "flat", "engine": engine},
        "objects": [{"shape": "mesh", "positions": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
                     "faces": [[0, 1, 2], [0, 2, 3]], "normals": [[0, 0, 1]] * 4}]})
    sampled = sample(scene)
    own = np.asarray(sampled.frame.owners(range(8))).reshape(8, 8)
    other = np.asarray(sampled.under(Rules(ties=ties)).frame.owners(range(8))).reshape(8, 8)
    assert (own >= 0).all() and (other >= 0).all()
    # GL's centre (i + 1/2, i + 1/2), y up, is image row 7 - i, column i
    diagonal = np.fliplr(np.eye(8, dtype=bool))
    assert np.array_equal(own != other, diagonal if moved else np.zeros_like(diagonal))


# -- the honest diagnosis on mistakes made elsewhere ----------------------------------------

def moved_eye(scene, eye):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=eye))


def brighter(scene, k):
    lights = tuple(dataclasses.replace(light, diffuse=tuple(c * k for c in light.diffuse[:3]) + (1.0,))
                   for light in scene.lights)
    return dataclasses.replace(scene, lights=lights)


def user(mistake, encoding="linear"):
    return lambda scene: (to_levels(shade_like_a_user(scene, mistake)), encoding)


def model(**options):
    return lambda scene: (refshade.to_8bit(model_render(scene, **options)), "linear")


def off_by_half(scene):
    w, h = scene.image.width, scene.image.height
    return model(viewport=((w - 0.5) / w, (h - 0.5) / h))(scene)


def coarse(scene):
    """Spheres of 12 x 6 facets: drawn analytically, visibly not the tessellated scene."""
    objects = tuple(dataclasses.replace(o, params={**o.params, "segments": 12, "rings": 6})
                    if o.shape == "sphere" else o for o in scene.objects)
    return dataclasses.replace(scene, objects=objects)


def exact_render(scene):
    """An analytic renderer's image: refshade's exact method (the hint is about a setting)."""
    return refshade.to_8bit(refshade.render(with_overrides(scene, method="exact"))), "linear"


TURNED = (1.2, 0.8, 2.6)
CASES = {
    "spot-direction-not-transformed": (user("spot-direction-not-transformed"), [
        lambda: moved_eye(load("check/spot-card"), TURNED), lambda: load("opengl/spot"),
        lambda: load("povray/cylinder-spot"), lambda: load("stiff/spot-cone")]),
    "lights-in-world-space": (user("lights-in-world-space"), [
        lambda: load("check/die"), lambda: load("check/sphere-two-lights"),
        lambda: load("check/spot-card")]),
    "light-colours-clamped": (user("light-colours-clamped"), [
        lambda: load("stiff/overbright"), lambda: brighter(load("check/die"), 2.5),
        lambda: brighter(load("check/sphere-two-lights"), 3.0)]),
    "two-side-abs": (user("two-side-abs"), [
        lambda: load("check/spot-card"), lambda: load("opengl/two-side"),
        lambda: load("stiff/camera-inside")]),
    "viewer-reversed": (user("viewer-reversed"), [
        lambda: load("check/die"), lambda: load("check/sphere-two-lights"),
        lambda: load("check/spot-card")]),
    "gamma-2.2-as-srgb": (user("gamma-2.2-as-srgb", "srgb"), [
        lambda: load("check/die"), lambda: load("check/sphere-two-lights"),
        lambda: load("check/spot-card")]),
    "snapped-to-pixels": (model(bits=0), [
        lambda: load("check/die"), lambda: load("opengl/color-material"),
        lambda: load("opengl/face-materials")]),
    "viewport-off-by-half": (off_by_half, [
        lambda: load("check/die"), lambda: load("opengl/cylinder"),
        lambda: load("opengl/color-material")]),
    "analytic-vs-tessellated": (exact_render, [
        lambda: coarse(load("check/sphere-two-lights")),
        lambda: coarse(load("opengl/directional-sphere")),
        lambda: coarse(load("diffuse/sphere-point"))]),
}


@pytest.mark.parametrize("index", range(3))
@pytest.mark.parametrize("mistake", CASES)
def test_each_new_mistake_is_named_as_the_cause(mistake, index):
    make, scenes = CASES[mistake]
    scene = scenes[index]()
    image, encoding = make(scene)
    verdict = check_image(scene, image, encoding=encoding)
    assert not verdict.passed, verdict.report()
    assert verdict.causes and verdict.causes[0].id == mistake, verdict.report()
    entry = verdict.as_json()["diagnosis"][0]
    assert entry["cause"] is True and entry["kind"] == verdict.causes[0].kind
    if entry["kind"] != "lighting":               # the lighting is right: no lighting entry
        assert all(e.kind != "lighting" for e in verdict.diagnosis), verdict.report()


@pytest.mark.parametrize("pair, name", [
    (("viewer-reversed", "ambient-missing"), "check/die"),
    (("spot-ignored", "viewer-reversed"), "check/spot-card"),
    (("attenuation-ignored", "phong-blinn-swapped"), "check/sphere-two-lights"),
])
def test_two_lighting_mistakes_together_are_named_as_a_pair(pair, name):
    scene = load(name)
    verdict = check_image(scene, to_levels(shade_like_a_user(scene, pair)))
    assert not verdict.passed
    assert verdict.causes, verdict.report()
    first = verdict.causes[0]
    assert first.kind == "pair" and set(first.parts) == set(pair), verdict.report()


def test_a_rasterisation_mistake_with_a_lighting_one_is_named_as_a_pair():
    """Snapped to whole pixels by the model rasteriser, the ambient left out by the inputs
    it is given (a change written here)."""
    scene = load("check/die")

    def without_ambient(data):
        lights = [dataclasses.replace(light, ambient=np.zeros(3)) for light in data.lights]
        return dataclasses.replace(data, global_ambient=np.zeros(3), lights=lights)

    image = refshade.to_8bit(model_render(scene, bits=0, change=without_ambient))
    verdict = check_image(scene, image)
    first = verdict.causes[0] if verdict.causes else None
    assert first is not None and set(first.parts) == {"snapped-to-pixels", "ambient-missing"}, \
        verdict.report()
    assert first.kinds == ["lighting", "rasterisation"] or first.kinds == ["rasterisation", "lighting"]


def test_an_unknown_mistake_is_not_given_a_cause():
    """A difference no catalogue entry makes (the diffuse colour's green doubled) gets "no
    known mistake explains it", with the nearest entries marked as not causes."""
    scene = load("check/sphere-two-lights")

    def greener(data):
        front = dataclasses.replace(data.front, diffuse=data.front.diffuse * [1.0, 1.6, 1.0])
        return dataclasses.replace(data, front=front)

    verdict = check_image(scene, refshade.to_8bit(model_render(scene, change=greener)))
    assert not verdict.passed and not verdict.causes
    assert "no known mistake explains it" in verdict.report()
    assert all(entry["cause"] is False for entry in verdict.as_json()["diagnosis"])


def test_an_image_between_two_permitted_renders_fails():
    """Issue 34, item 2: the envelope is a set of images. On stiff/grazing the highlight's
    gate is open in one permitted render and closed in the other (a light in the surface's
    plane); an image halfway between them, which no choice draws, fails, although every
    pixel lies between the lowest and the highest permitted value."""
    from refshade.verify.envelope import GATE_PRECISION, stored

    scene = load("stiff/grazing")
    sampled = sample(scene)
    open_, closed = (to_levels(sampled.shade(
        lambda d, g=g: dataclasses.replace(d, specular_gate=g)).image).astype(np.int64)
        for g in (-GATE_PRECISION, GATE_PRECISION))
    assert np.abs(open_ - closed).max() > 20          # the gate decides much here
    between = ((open_ + closed) // 2).astype(np.uint8)
    verdict = check_image(scene, between)
    assert not verdict.passed, verdict.report()
    for permitted in (open_, closed):                  # each choice alone passes
        assert check_image(scene, permitted.astype(np.uint8)).passed
    bounds = envelope(sampled, sampled.shade().image, "linear", 8,
                      stored(between / 255.0, "linear", 8))
    inside_hull = (stored(between / 255.0, "linear", 8) >= bounds.low - 1e-12) & \
        (stored(between / 255.0, "linear", 8) <= bounds.high + 1e-12)
    assert inside_hull.all()                           # what the hull would have passed


def test_the_ambient_missing_on_a_grazing_highlight_fails_and_is_named():
    """The case that passed under the hull: the user's shader with the ambient term missing
    on stiff/grazing, 45 levels where the permitted renders give 55 (gate open) and 10
    (closed)."""
    scene = load("stiff/grazing")
    verdict = check_image(scene, to_levels(shade_like_a_user(scene, "ambient-missing")))
    assert not verdict.passed
    assert verdict.causes and verdict.causes[0].id == "ambient-missing", verdict.report()


def two_cards(gap, engine="auto"):
    """A red card, drawn first, and a green one ``gap`` nearer the eye in front of it: a
    perspective camera with near 1 and far 100 at 3 from them, where one step of a 16-bit
    depth buffer is 1.4e-4 in eye space."""
    def card(z, colour):
        return {"shape": "mesh", "positions": [[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]],
                "faces": [[0, 1, 2], [0, 2, 3]], "normals": [[0, 0, 1]] * 4,
                "material": {"ambient": colour, "diffuse": colour, "specular": [0, 0, 0, 1]}}

    return refshade.scene_from_dict({
        "format": 1, "image": {"width": 48, "height": 48},
        "camera": {"eye": [0, 0, 3], "target": [0, 0, 0], "fovy": 30.0, "near": 1.0,
                   "far": 100.0},
        "shading": {"method": "gouraud", "engine": engine},
        "lights": [{"position": [0.3, 0.4, 1.0, 0.0]}],
        "objects": [card(0.0, [0.8, 0.1, 0.1, 1]), card(gap, [0.1, 0.8, 0.1, 1])]})


def test_a_16_bit_depth_buffer_may_show_either_of_two_surfaces_closer_than_its_step():
    """Issue 34, item 4: OpenGL 2.1 leaves the depth buffer's bits to the implementation
    (2.11.1) and GL_LESS keeps the first drawn on equal stored depths (4.1.5): with the
    cards 2e-5 apart the model rasteriser's 16-bit buffer shows the red card drawn first,
    refshade's float64 depth the green one; both pass, and the envelope names the freedom.
    With the cards 0.05 apart (hundreds of steps) the red card is a bug."""
    near = two_cards(2e-5)
    coarse = refshade.to_8bit(model_render(near, depth_bits=16))
    assert (coarse[..., 0] > coarse[..., 1]).mean() > 0.2        # the red card shows
    verdict = check_image(near, coarse)
    assert verdict.passed, verdict.report()
    assert "depth-16-bit" in verdict.as_json()["envelope"]["freedoms"]
    assert check_image(near, refshade.to_8bit(model_render(near))).passed
    apart = two_cards(0.05)
    green = refshade.to_8bit(model_render(apart, depth_bits=16))
    assert (green[..., 1] > green[..., 0]).mean() > 0.2          # the buffer orders them
    red = refshade.to_8bit(model_render(two_cards(2e-5), depth_bits=16))
    assert not check_image(apart, red).passed


@pytest.mark.parametrize("gap", [2e-5, 1e-4, 0.05])
def test_both_engines_keep_depth_to_the_same_16_bits(gap):
    """The depth test on 16-bit window z gives every sample the same owner on both engines."""
    owners = []
    for engine in ("numpy", "numba"):
        sampled = sample(two_cards(gap, engine)).under(Rules(depth_bits=16))
        owners.append(np.concatenate([sampled.frame.owners(rows) for rows in sampled.bands]))
    assert np.array_equal(*owners)


def test_a_tie_rule_that_moves_no_sample_is_not_shaded_again(monkeypatch):
    """Where a tie rule gives no sample another owner (no shared edge through a sample
    centre: the sphere's), its member is the image of refshade's rule, under either
    interpolation: six shadings fewer, and the same envelope as with every member shaded."""
    from refshade._pipeline import Sampled

    scene = load("check/sphere-two-lights")
    sampled = sample(scene)
    reference = sampled.shade().image
    calls = []
    real = Sampled.shade

    def counted(self, *args, **kwargs):
        calls.append(self.rules)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Sampled, "shade", counted)
    fewer = envelope(sampled, reference, "linear", 8)
    skipped = len(calls)
    same = Sampled.same_owners
    monkeypatch.setattr(Sampled, "same_owners", lambda self, other: (
        self.rules.ties == Rules().ties and same(self, other)))      # every tie rule shaded
    calls.clear()
    every = envelope(sampled, reference, "linear", 8)
    assert len(calls) - skipped == 2 * len(TIES)
    assert fewer.renders == every.renders
    np.testing.assert_array_equal(fewer.low, every.low)
    np.testing.assert_array_equal(fewer.high, every.high)
