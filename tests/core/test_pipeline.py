"""End to end: each shading method against the equation evaluated by hand."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import SQUARE, SQUARE_FACES

import refshade
from refshade import lighting as L
from refshade._eye_space import eye_lights
from refshade.transforms import look_at

from helpers import face_normals

# A quad filling the middle of a 64 x 64 view (camera at z = 3, fovy 60)
INNER = (slice(20, 44), slice(20, 44))


def test_default_die_renders_in_its_colours():
    scene = refshade.builtin_scene()
    image = refshade.render(scene, width=160, height=120, supersample=1)
    assert image.shape == (120, 160, 3) and np.all(np.isfinite(image))
    assert np.all((image >= 0) & (image <= 1))
    np.testing.assert_allclose(image[0, 0], scene.image.background)
    die = np.any(np.abs(image - scene.image.background) > 0.02, axis=2)
    assert 0.2 < die.mean() < 0.6
    body = image[die].max(axis=1) > 0.45
    pips = image[die].max(axis=1) < 0.12
    assert body.sum() > 10 * pips.sum() > 0        # ivory faces with a few black pips
    assert image.max() > 0.97                      # a highlight


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_flat_lit_quad_has_the_analytic_colour(quad_scene, method):
    """Directional light at 60 degrees, infinite viewer: every method gives the same constant."""
    light = {"position": [np.sin(np.radians(60)), 0, np.cos(np.radians(60)), 0]}
    scene = quad_scene(SQUARE, SQUARE_FACES, lights=[light], shading={"method": method},
                       material={"diffuse": [0.8, 0.6, 0.4], "ambient": [0.5, 0.5, 0.5]})
    image = refshade.render(scene)
    expected = 0.2 * 0.5 + 0.5 * np.array([0.8, 0.6, 0.4])    # global ambient + Lambert at 60
    np.testing.assert_allclose(image[INNER], np.broadcast_to(expected, image[INNER].shape), atol=1e-12)


def test_phong_shading_is_the_equation_at_each_pixel(quad_scene):
    """A tilted quad, a positional spot light with attenuation, local viewer, Blinn and Phong."""
    positions = [[-1.5, -1, -0.5], [1.5, -1, 0.7], [1.5, 1, 0.7], [-1.5, 1, -0.5]]
    light = {"position": [0.5, 1.0, 2.0, 1.0], "spot_direction": [-0.2, -0.4, -1.0],
             "spot_cutoff": 40.0, "spot_exponent": 3.0, "constant_attenuation": 0.5,
             "linear_attenuation": 0.2, "quadratic_attenuation": 0.1, "ambient": [0.1, 0.1, 0.1]}
    material = {"diffuse": [0.7, 0.5, 0.3], "specular": [0.6, 0.6, 0.6], "shininess": 30.0,
                "emission": [0.02, 0.0, 0.0]}
    for model in ("blinn", "phong"):
        scene = quad_scene(positions, SQUARE_FACES, lights=[light], material=material,
                           shading={"method": "phong", "specular": model},
                           light_model={"local_viewer": True}, size=(80, 60))
        image = refshade.render(scene)
        mesh = refshade.tessellate(scene)[0]
        view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
        # analytic: intersect each pixel's ray with the plane, light the point there
        p0, n = mesh.positions[0], face_normals(mesh)[0]
        ys, xs = np.mgrid[0:60, 0:80]
        t = np.tan(np.radians(30.0))
        d = np.stack([(2 * (xs + 0.5) / 80 - 1) * t * 80 / 60, (1 - 2 * (ys + 0.5) / 60) * t,
                      -np.ones_like(xs, float)], -1)
        eye_p0 = view[:3, :3] @ p0 + view[:3, 3]
        eye_n = view[:3, :3] @ n
        s = (eye_p0 @ eye_n) / (d @ eye_n)
        points = s[..., None] * d
        m = mesh.materials[0]
        surface = L.SurfaceMaterial(*(np.array(c[:3]) for c in (m.ambient, m.diffuse, m.specular,
                                                                   m.emission)), np.array(m.shininess))
        expected = L.shade(points, np.broadcast_to(eye_n, points.shape), surface,
                           eye_lights(scene, view), np.array([0.2, 0.2, 0.2]), local_viewer=True,
                           specular_model=model)
        covered = np.any(image != 0, axis=2)
        # interior pixels: away from the quad's silhouette
        inside = covered & np.roll(covered, 1, 0) & np.roll(covered, -1, 0) & np.roll(covered, 1, 1) \
            & np.roll(covered, -1, 1)
        assert inside.sum() > 1500
        np.testing.assert_allclose(image[inside], expected[inside], atol=1e-9)


def test_gouraud_clamps_per_vertex_before_interpolating(quad_scene):
    """Two vertices lit to 2.4 (clamped to 1), two unlit (0.04): the middle is their mean."""
    normals = [[0, 0, 1], [0, 0, 1], [0, 1, 0], [0, 1, 0]]
    positions = [[-1, -1, 0], [-1, 1, 0], [1, 1, 0], [1, -1, 0]]
    scene = quad_scene(positions, [[0, 3, 2], [0, 2, 1]], normals=normals,
                       lights=[{"position": [0, 0, 1, 0], "diffuse": [3, 3, 3]}],
                       shading={"method": "gouraud"})
    image = refshade.render(scene, width=65, height=65)
    # column 32 of 65 is centred on x = 0, half way between both pairs of vertices
    centre_column = image[20:45, 32, 0]
    np.testing.assert_allclose(centre_column, (1.0 + 0.04) / 2, atol=1e-12)
    assert np.all(np.diff(image[32, 20:45, 0]) <= 1e-12)    # decreasing from the lit side


def test_provoking_flat_takes_the_last_vertex(quad_scene):
    normals = [[0, 0, 1], [0, 0.6, 0.8], [0.6, 0, 0.8]]
    positions = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]
    scene = quad_scene(positions, [[0, 1, 2]], normals=normals,
                       shading={"method": "flat", "flat": "provoking"})
    image = refshade.render(scene)
    covered = np.any(image != 0, axis=2)
    np.testing.assert_allclose(image[covered], 0.04 + 0.8 * 0.8)   # N.L = 0.8 at vertex 2
    polygon = refshade.render(scene, flat="polygon")
    np.testing.assert_allclose(polygon[covered], 0.04 + 0.8)        # the polygon normal is +z


def test_color_material_follows_vertex_colours(quad_scene):
    colors = [[0.5, 0, 0, 1], [0.5, 0, 0, 1], [0, 0.5, 0, 1], [0, 0.5, 0, 1]]
    scene = quad_scene(SQUARE, SQUARE_FACES, colors=colors, color_material={},
                       shading={"method": "gouraud"})
    image = refshade.render(scene, width=65, height=65)
    # ambient 0.2 + diffuse 1 (light along the normal): colour * 1.2, red bottom, green top
    y = (1 - 2 * 42.5 / 65) * np.tan(np.radians(30)) * 3      # world y of row 42 on the quad
    top = (y + 1) / 2                                         # weight of the green vertices
    np.testing.assert_allclose(image[42, 32], [0.6 * (1 - top), 0.6 * top, 0], atol=1e-12)
    without = quad_scene(SQUARE, SQUARE_FACES, colors=colors, shading={"method": "gouraud"})
    np.testing.assert_allclose(refshade.render(without, width=65, height=65)[32, 32], 0.04 + 0.8)


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_two_sided_lighting_uses_the_back_material(quad_scene, method):
    """The quad faces away from the camera; the light shines from the camera's side."""
    back_facing = [[0, 1, 2][::-1], [0, 2, 3][::-1]]
    common = dict(lights=[{"position": [0, 0, 1, 0]}], shading={"method": method},
                  back_material={"diffuse": [0, 0, 1], "ambient": [0, 0, 0]})
    one_sided = refshade.render(quad_scene(SQUARE, back_facing, **common))
    np.testing.assert_allclose(one_sided[INNER], 0.04)       # front material, normal away: ambient
    two_sided = refshade.render(quad_scene(SQUARE, back_facing, light_model={"two_side": True},
                                           **common))
    np.testing.assert_allclose(two_sided[INNER], np.broadcast_to([0, 0, 1.0], two_sided[INNER].shape))


def test_culling_removes_back_faces(quad_scene):
    back_facing = [[2, 1, 0], [3, 2, 0]]
    image = refshade.render(quad_scene(SQUARE, back_facing, shading={"cull": "back"}))
    assert np.all(image == 0)


def test_eight_lights_are_summed(quad_scene):
    lights = [{"position": [0, 0, 1, 0], "diffuse": [0.1, 0.1, 0.1]} for _ in range(8)]
    lights[0]["diffuse"] = [0.1, 0.1, 0.1]
    image = refshade.render(quad_scene(SQUARE, SQUARE_FACES, lights=lights))
    np.testing.assert_allclose(image[INNER], 0.04 + 8 * 0.1 * 0.8)


def test_supersampling_is_a_box_filter():
    scene = refshade.builtin_scene()
    small = refshade.render(scene, width=40, height=30, supersample=2)
    big = refshade.render(scene, width=80, height=60, supersample=1)
    np.testing.assert_allclose(small, big.reshape(30, 2, 40, 2, 3).mean(axis=(1, 3)), atol=1e-12)


def test_specular_models_differ_off_the_mirror_direction(quad_scene):
    light = {"position": [0.3, 0.0, 1.0, 0.0]}
    material = {"specular": [1, 1, 1], "shininess": 20.0, "diffuse": [0, 0, 0], "ambient": [0, 0, 0]}
    blinn = refshade.render(quad_scene(SQUARE, SQUARE_FACES, lights=[light], material=material))
    phong = refshade.render(quad_scene(SQUARE, SQUARE_FACES, lights=[light], material=material,
                                       shading={"specular": "phong"}))
    l = L.normalize(np.array([0.3, 0.0, 1.0]))
    z = np.array([0, 0, 1.0])
    np.testing.assert_allclose(blinn[32, 32], L.normalize(l + z)[2] ** 20)
    np.testing.assert_allclose(phong[32, 32], (L.reflect(l, z) @ z) ** 20)


def test_cli_renders_the_die_without_arguments(tmp_path):
    result = subprocess.run([sys.executable, "-m", "refshade", "render", "--size", "64x48"],
                            cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    image = refshade.load_image(tmp_path / "die.png")
    assert image.shape == (48, 64, 3) and image.std() > 0.05


def test_save_image_rounds_like_opengl(tmp_path):
    values = np.array([[[0.0, 0.5 / 255, 1.5 / 255], [1.0, 2.0, -1.0]]])
    refshade.save_image(values, tmp_path / "x.png")
    back = np.rint(refshade.load_image(tmp_path / "x.png") * 255)
    np.testing.assert_array_equal(back, [[[0, 0, 2], [255, 255, 0]]])   # round half to even
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]            # no temporary left


def test_every_render_path_chooses_its_engine_once(monkeypatch):
    """A render, a failing check with all its passes, a tool's rasterisation and a tiled
    render each ask ``choose_engine`` once per scene they draw: every pass of one scene (the
    envelope's, the mistakes') is drawn by one engine."""
    from refshade import _pipeline, engines
    from refshade.engines.lifecycle import start_compiled_engine
    from refshade.tools.check import check_image
    from refshade.tools.execution import Execution, render_tiled

    asked = []

    def counted(scene):
        asked.append(scene.shading.method)
        return engines.choose_engine(scene)

    # a failing check starts the compiled engine and finds its samples again with it: once
    # started, every pass of a scene is drawn by the engine the scene was sampled with
    start_compiled_engine(warm=False)
    monkeypatch.setattr(_pipeline, "choose_engine", counted)
    scene = refshade.builtin_scene()
    small = dict(width=64, height=48, supersample=1)
    image = refshade.render(scene, **small)
    assert len(asked) == 1
    asked.clear()
    verdict = check_image(_pipeline.with_overrides(scene, **small), image * 0.8)
    # the scene's passes, and the same scene by the exact method (the hint it may give)
    assert not verdict.passed and verdict.diagnosis and asked == ["phong", "exact"]
    asked.clear()
    _pipeline.rasterize_scene(scene, 64, 48)
    assert len(asked) == 1
    asked.clear()
    exact = _pipeline.with_overrides(scene, method="exact", **small)
    tiled = render_tiled(exact, Execution(), tile_rows=8)
    assert len(asked) == 6                         # one per tile: 48 rows in tiles of 8
    np.testing.assert_array_equal(tiled.image, refshade.render(exact))
