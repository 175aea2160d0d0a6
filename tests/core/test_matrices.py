"""``refshade.matrices`` against look-at and perspective built another way, and the image."""

import json

import numpy as np
import pytest

import refshade

from helpers import run

SCENE = {
    "image": {"width": 80, "height": 50},
    "camera": {"eye": [3.0, 2.0, 4.0], "target": [0.5, -0.2, 0.1], "up": [0.1, 1.0, 0.0],
               "fovy": 42.0, "near": 0.7, "far": 30.0},
    "lights": [{"position": [1.0, 5.0, 2.0, 1.0], "spot_direction": [0.0, -1.0, 0.2]},
               {"position": [0.0, 1.0, 1.0, 0.0]}],
    "objects": [{"shape": "cube", "translate": [0.5, 0.0, -0.5], "rotate": [[30, 0, 1, 0]],
                 "scale": [1.0, 0.5, 2.0]}],
}


@pytest.fixture
def m():
    return {k: np.asarray(v) if isinstance(v, list) else v
            for k, v in refshade.matrices(refshade.scene_from_dict(SCENE)).items()}


def test_view_puts_the_eye_at_the_origin_looking_down_minus_z(m):
    view, cam = m["view"], SCENE["camera"]
    eye, target, up = (np.array(cam[k] + [1.0]) for k in ("eye", "target", "up"))
    assert np.allclose(view @ eye, [0, 0, 0, 1])
    distance = np.linalg.norm((target - eye)[:3])
    assert np.allclose(view @ target, [0, 0, -distance, 1])       # on the -z axis
    r = view[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    u = r @ up[:3]
    assert abs(u[0]) < 1e-12 and u[1] > 0                          # up stays in the y-z plane, upward
    assert np.allclose(view[3], [0, 0, 0, 1])


def test_projection_is_glfrustum_of_the_field_of_view(m):
    cam = SCENE["camera"]
    n, f = cam["near"], cam["far"]
    top = n * np.tan(np.radians(cam["fovy"] / 2))
    right = top * 80 / 50
    left, bottom = -right, -top
    # glFrustum, OpenGL 2.1 section 2.11.1 (written from the frustum's planes, not the cotangent)
    frustum = np.array([
        [2 * n / (right - left), 0, (right + left) / (right - left), 0],
        [0, 2 * n / (top - bottom), (top + bottom) / (top - bottom), 0],
        [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
        [0, 0, -1, 0]])
    assert np.allclose(m["projection"], frustum, rtol=1e-12, atol=1e-12)


def test_model_and_normal_matrices_keep_normals_perpendicular(m):
    obj = m["objects"][0]
    model, model_view = np.asarray(obj["model"]), np.asarray(obj["model_view"])
    assert np.allclose(model_view, m["view"] @ model)
    # a corner of the cube lands where translate / rotate / scale put it
    angle = np.radians(30)
    rot_y = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    corner = np.array([0.5, 0.5, 0.5])
    assert np.allclose((model @ [*corner, 1])[:3], rot_y @ (corner * [1, 0.5, 2]) + [0.5, 0, -0.5])
    # a tangent and a normal of a face stay perpendicular under the non-uniform scale
    tangent, normal = np.array([1.0, 0.0, -1.0]), np.array([1.0, 0.0, 1.0])
    for matrix, key in ((model_view, "normal_matrix"), (model, "world_normal_matrix")):
        moved = np.asarray(obj[key]) @ normal
        assert abs(moved @ (matrix[:3, :3] @ tangent)) < 1e-12


def test_lights_are_in_eye_space(m):
    view = m["view"]
    point, directional = m["lights"]
    assert np.allclose(point["position"], view @ np.array(SCENE["lights"][0]["position"]))
    assert np.allclose(directional["position"], view @ np.array(SCENE["lights"][1]["position"]))
    d = view[:3, :3] @ np.array([0.0, -1.0, 0.2])
    assert np.allclose(point["spot_direction"], d / np.linalg.norm(d))


def test_a_point_projects_to_the_pixel_refshade_draws_it_at(m):
    # a small sphere at a world point: its pixels' centre is where the matrices and the
    # viewport put the point (to a quarter of a pixel: the sphere's outline is sampled)
    point = np.array([0.8, 0.3, -0.4])
    scene = refshade.scene_from_dict({**SCENE, "objects": [
        {"shape": "sphere", "radius": 0.06, "translate": point.tolist()}],
        "image": {"width": 400, "height": 250}, "shading": {"method": "exact"}})
    mats = refshade.matrices(scene)
    clip = np.asarray(mats["projection"]) @ np.asarray(mats["view"]) @ [*point, 1]
    ndc = clip[:3] / clip[3]
    vp = mats["viewport"]
    x = (ndc[0] + 1) / 2 * vp["width"]
    y = (1 - ndc[1]) / 2 * vp["height"]                          # image row 0 at the top
    coverage = refshade.render_detailed(scene).coverage
    ys, xs = np.nonzero(coverage)
    assert len(xs) > 20
    assert abs(xs.mean() + 0.5 - x) < 0.25 and abs(ys.mean() + 0.5 - y) < 0.25


def test_the_command_prints_the_same_json(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[image]\nwidth = 80\nheight = 50\n[[objects]]\nshape = "cube"\n')
    rc, out, _ = run(capsys, "matrices", path)
    assert rc == 0
    assert json.loads(out) == refshade.matrices(path)
    rc, _, _ = run(capsys, "matrices", path, "-o", tmp_path / "m.json")
    assert rc == 0 and json.loads((tmp_path / "m.json").read_text())["view"] == json.loads(out)["view"]


ORTHO = {**SCENE, "camera": {**SCENE["camera"], "projection": "orthographic", "height": 3.0}}


def test_orthographic_projection_is_glortho_of_the_volume():
    m = refshade.matrices(refshade.scene_from_dict(ORTHO))
    n, f, h = 0.7, 30.0, 3.0
    r, t = h / 2 * 80 / 50, h / 2
    # glOrtho(-r, r, -t, t, n, f), OpenGL 2.1 section 2.11.1, written out
    expected = np.array([[1 / r, 0, 0, 0], [0, 1 / t, 0, 0],
                         [0, 0, -2 / (f - n), -(f + n) / (f - n)], [0, 0, 0, 1]])
    assert np.allclose(m["projection"], expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method", ["phong", "exact"])
def test_an_orthographic_sphere_is_a_circle_of_its_own_size(method):
    # a sphere of radius 0.6 in a volume 3 high on 300 rows: a disc of radius 60 pixels, at
    # any distance and off the axis too (no perspective: no foreshortening)
    scene = refshade.scene_from_dict({
        "image": {"width": 300, "height": 300}, "shading": {"method": method},
        "camera": {"eye": [0, 0, 9], "projection": "orthographic", "height": 3.0},
        "lights": [{"position": [0, 0, 1, 0]}],
        "objects": [{"shape": "sphere", "radius": 0.6, "translate": [0.6, 0.3, -2.0],
                     "segments": 256, "rings": 128}]})
    coverage = refshade.render_detailed(scene).coverage
    ys, xs = np.nonzero(coverage)
    assert abs(coverage.sum() / (np.pi * 60 ** 2) - 1) < 0.01     # tessellation: 0.1 %
    assert abs(xs.mean() + 0.5 - 210) < 0.1 and abs(ys.mean() + 0.5 - 120) < 0.1


def test_orthographic_exact_and_phong_agree_and_a_local_viewer_is_at_the_eye_origin():
    """Under glOrtho, ``local_viewer`` lights with the direction to the eye-coordinate origin
    (OpenGL 2.1, 2.14.1), in both methods; without it the view direction is (0, 0, 1)."""
    base = {"image": {"width": 120, "height": 90},
            "camera": {"eye": [2, 1.5, 5], "projection": "orthographic", "height": 3.0},
            "lights": [{"position": [1, 2, 3, 1]}],
            "objects": [{"shape": "sphere", "radius": 1.0, "segments": 256, "rings": 128,
                         "material": {"specular": [0.8, 0.8, 0.8], "shininess": 40.0}}]}
    for model in ({}, {"local_viewer": True}):
        scene = {**base, "light_model": model}
        exact = refshade.render_detailed({**scene, "shading": {"method": "exact"}})
        phong = refshade.render_detailed({**scene, "shading": {"method": "phong"}})
        inside = (exact.coverage == 1) & (phong.coverage == 1)
        assert np.abs(exact.image - phong.image)[inside].max() < 2 / 255     # tessellation only
    infinite = refshade.render_detailed({**base, "shading": {"method": "exact"}}, aovs=True)
    local = refshade.render({**base, "light_model": {"local_viewer": True},
                             "shading": {"method": "exact"}})
    # the highlight moves: the sphere is 5.8 units from the eye, so the view vectors of its
    # visible points turn by up to 10 degrees, and the shininess-40 lobe follows them (16
    # levels here; 8 is far above any rounding)
    assert np.abs(local - infinite.image).max() > 8 / 255
    # the one point where both viewers agree is straight ahead of the eye: the pixel whose
    # view ray passes through the eye-coordinate origin, the image's centre
    centre = (45, 60)
    assert np.abs(local[centre] - infinite.image[centre]).max() < 1 / 255


def test_orthographic_depth_of_a_facing_plane_is_glortho_s():
    scene = refshade.scene_from_dict({
        "image": {"width": 40, "height": 30},
        "camera": {"eye": [0, 0, 4], "projection": "orthographic", "height": 2.0, "near": 1.0,
                   "far": 9.0},
        "lights": [{"position": [0, 0, 1, 0]}],
        "objects": [{"shape": "mesh", "positions": [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]],
                     "faces": [[0, 1, 2], [0, 2, 3]]}]})
    depth = refshade.render_detailed(scene, aovs=True).depth
    z_ndc = -2 / 8 * -4.0 - 10 / 8                      # glOrtho's third row at z_eye = -4
    assert np.allclose(depth, (z_ndc + 1) / 2, atol=1e-12)


def test_points_and_vectors_are_transformed_as_the_matrix_product_summed_left_to_right():
    from refshade.transforms import apply_linear, apply_point, homogeneous

    g = np.random.default_rng(3)
    m, p = g.normal(size=(4, 4)), g.normal(size=(50, 3))
    w = np.concatenate([p, np.ones((50, 1))], axis=1)
    np.testing.assert_allclose(homogeneous(m, p), w @ m.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(apply_point(m, p), (w @ m.T)[:, :3], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(apply_point(m, p), apply_point(m[:3], p))
    # the order is fixed: ((m0 x + m1 y) + m2 z), whatever BLAS would do
    expected = (m[1, 0] * p[:, 0] + m[1, 1] * p[:, 1]) + m[1, 2] * p[:, 2]
    np.testing.assert_array_equal(apply_linear(m[:3, :3], p)[:, 1], expected)
