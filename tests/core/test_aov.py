"""The depth and normal images (``render --aov``) against the projection and the surface."""

import numpy as np
import pytest
from conftest import SQUARE, SQUARE_FACES

import refshade
from refshade._pipeline import render_detailed


def depth_of(z_eye, near, far, fovy=60.0):
    """Window z of an eye-space depth: the perspective matrix written out independently
    (gluPerspective's third and fourth rows), then glDepthRange(0, 1)."""
    clip_z = (far + near) / (near - far) * z_eye + 2 * far * near / (near - far)
    clip_w = -z_eye
    return (clip_z / clip_w + 1) / 2


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_a_tilted_quad_has_its_plane_s_depth_at_every_pixel(quad_scene, method):
    # the quad z = 0.3 x tilted away from the eye (at z = 3): depth varies across the image
    tilted = [[x, y, 0.3 * x] for x, y, _ in SQUARE]
    scene = quad_scene(tilted, SQUARE_FACES, shading={"method": method},
                       camera={"eye": [0, 0, 3], "fovy": 60.0, "near": 0.5, "far": 20.0})
    r = render_detailed(scene, aovs=True)
    h, w = r.depth.shape
    # the eye ray through pixel (x, y) meets the plane at z_eye = -3 + 0.3 x_world
    t = np.tan(np.radians(30))
    cx = (2 * (np.arange(w) + 0.5) / w - 1) * t
    z_eye = -3 / (1 + 0.3 * cx)                     # x_world = -cx z_eye; z_eye = -3 + 0.3 x
    expected = np.broadcast_to(depth_of(z_eye, 0.5, 20.0), (h, w))
    inside = r.coverage == 1
    assert inside.sum() > 500
    assert np.abs(r.depth - expected)[inside].max() < 1e-9   # float64 arithmetic only
    assert np.all(r.depth[r.coverage == 0] == 1.0)          # the cleared depth buffer


def test_flat_normal_is_the_face_s_and_phong_s_the_interpolated(quad_scene):
    normals = [[-0.6, 0, 0.8], [0.6, 0, 0.8], [0.6, 0, 0.8], [-0.6, 0, 0.8]]
    scene = quad_scene(SQUARE, SQUARE_FACES, normals=normals)
    flat = render_detailed(scene, aovs=True, method="flat")
    phong = render_detailed(scene, aovs=True, method="phong")
    inside = flat.coverage == 1
    assert np.allclose(flat.normal[inside], [0, 0, 1])
    # Phong: the normal turns from left to right, unit length everywhere
    row = phong.normal[32, inside[32]]
    assert row[0, 0] < -0.5 and row[-1, 0] > 0.5
    assert np.allclose(np.linalg.norm(row, axis=1), 1.0)


def test_exact_sphere_normal_points_from_the_centre():
    scene = refshade.scene_from_dict({
        "image": {"width": 48, "height": 48}, "camera": {"eye": [0, 0, 4], "fovy": 40.0},
        "shading": {"method": "exact"}, "lights": [{"position": [0, 0, 1, 0]}],
        "objects": [{"shape": "sphere", "radius": 1.0}]})
    r = render_detailed(scene, aovs=True)
    ys, xs = np.nonzero(r.coverage == 1)
    # the eye ray through each pixel, its nearest hit on the unit sphere centred at z_eye = -4
    t = np.tan(np.radians(20))
    d = np.stack([(2 * (xs + 0.5) / 48 - 1) * t, (1 - 2 * (ys + 0.5) / 48) * t, -np.ones(len(xs))], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    c = np.array([0, 0, -4.0])
    b = d @ c
    s = b - np.sqrt(b * b - (c @ c - 1))
    p = s[:, None] * d
    assert np.abs(r.normal[ys, xs] - (p - c)).max() < 1e-9
    assert np.abs(r.depth[ys, xs] - depth_of(p[:, 2], 0.1, 100.0)).max() < 1e-9
