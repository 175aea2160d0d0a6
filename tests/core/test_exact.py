"""Method 0 (exact): analytic surfaces, and the other methods converging to it."""

import dataclasses

import numpy as np
import pytest

import refshade
from refshade._pipeline import render_detailed
from refshade._raster import SUBPIXEL
from refshade.lighting import normalize
from refshade.shapes import SHAPES
from refshade.shapes.die import intersect_rounded_box


def die_scene(**params):
    base = refshade.builtin_scene()
    obj = dataclasses.replace(base.objects[0], params={**base.objects[0].params, **params})
    return dataclasses.replace(base, objects=(obj,), image=dataclasses.replace(
        base.image, width=160, height=120))


def test_sphere_intersection_is_analytic():
    o = np.array([[0.0, 0.0, 5.0], [0.0, 3.0, 5.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    entry, exit_ = SHAPES["sphere"].intersect({"radius": 2.0}, o, d)
    np.testing.assert_allclose([entry[0], exit_[0]], [3.0, 7.0])
    assert np.isinf(entry[1])                                  # misses


def test_rounded_box_hits_lie_on_the_surface():
    g = np.random.default_rng(3)
    half, radius = 0.7, 0.3
    o = g.normal(size=(5000, 3)) * 4
    towards = g.uniform(-1, 1, (5000, 3)) * 0.8 - o
    d = normalize(np.where(g.uniform(size=(5000, 1)) < 0.5, towards, g.normal(size=(5000, 3))))
    entry, exit_ = intersect_rounded_box(o, d, half, radius)
    hit = np.isfinite(entry)
    assert 0.3 < hit.mean() < 1.0
    for t in (entry[hit], exit_[hit]):
        p = o[hit] + t[:, None] * d[hit]
        distance = np.linalg.norm(p - np.clip(p, -half, half), axis=1)
        np.testing.assert_allclose(distance, radius, atol=1e-9)   # distance to the inner box
    # a miss really misses: sample along the ray, never inside
    miss = np.flatnonzero(~hit)[:200]
    ts = np.linspace(0, 12, 2000)
    p = o[miss, None, :] + ts[None, :, None] * d[miss, None, :]
    assert np.all(np.linalg.norm(p - np.clip(p, -half, half), axis=2) > radius - 1e-3)


def test_exact_equals_phong_on_a_flat_faced_cube():
    """The cube's interpolated normals are its face normals: the same equation, same points."""
    scene = refshade.scene_from_dict({
        "image": {"width": 120, "height": 90}, "camera": {"eye": [2.5, 2.0, 3.5]},
        "light_model": {"local_viewer": True},
        "lights": [{"position": [2.0, 3.0, 1.0, 1.0], "quadratic_attenuation": 0.05,
                    "spot_cutoff": 40.0, "spot_direction": [-2.0, -3.0, -1.0], "spot_exponent": 3.0},
                   {"position": [-1.0, 0.5, 1.0, 0.0], "diffuse": [0.3, 0.2, 0.1]}],
        "objects": [{"shape": "cube", "rotate": [[20.0, 0, 1, 0]],
                     "material": {"specular": [0.8, 0.8, 0.8], "shininess": 40.0}}]})
    for model in ("blinn", "phong"):
        ref = render_detailed(scene, method="exact", specular=model)
        phong = render_detailed(scene, method="phong", specular=model)
        # away from the cube's edges, where a pixel centre within a snapping step of an edge
        # may belong to the other face in the rasteriser
        inner = (ref.coverage == 1) & (phong.coverage == 1) & (phong.edge_margin > 2 / SUBPIXEL)
        assert inner.sum() > 3000
        np.testing.assert_allclose(phong.image[inner], ref.image[inner], rtol=0, atol=1e-12)


def rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_phong_approaches_exact_on_the_bevelled_die():
    ref = refshade.render(die_scene(subdivisions=4), method="exact", supersample=1)
    errors = [rmse(refshade.render(die_scene(subdivisions=n), method="phong", supersample=1), ref)
              for n in (1, 2, 4, 8)]
    assert errors == sorted(errors, reverse=True) and errors[-1] < errors[0] / 3, errors


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_tessellated_sphere_converges_to_exact(method):
    def sphere(n):
        return refshade.scene_from_dict({
            "image": {"width": 96, "height": 96}, "camera": {"eye": [0, 0, 4.0], "fovy": 35.0},
            "lights": [{"position": [1.0, 1.5, 2.0, 1.0]}],
            "objects": [{"shape": "sphere", "segments": 2 * n, "rings": n,
                         "material": {"specular": [0.7, 0.7, 0.7], "shininess": 20.0}}]})

    ref = refshade.render(sphere(8), method="exact", supersample=2)
    errors = [rmse(refshade.render(sphere(n), method=method, supersample=2), ref)
              for n in (6, 12, 24, 48, 96)]
    assert errors == sorted(errors, reverse=True), errors
    assert errors[-1] < errors[0] / 4, errors


def test_exact_pips_are_circles():
    """Pip pixels on the front face, head on, cover pi r^2 of the face's projected area."""
    scene = refshade.scene_from_dict({
        "image": {"width": 200, "height": 200, "background": [1, 1, 1]},
        "camera": {"eye": [0, 0, 30.0], "fovy": 4.0},
        "light_model": {"ambient": [1, 1, 1]},
        "objects": [{"shape": "die", "bevel": 0.0, "pip_radius": 0.3,
                     "material": {"ambient": [1, 1, 1], "diffuse": [0, 0, 0]},
                     "pip_material": {"ambient": [0, 0, 0], "diffuse": [0, 0, 0]}}]})
    image = refshade.render(scene, method="exact", supersample=4)
    # one pip on face 1; pixel size in world units at z = 1: 2 * 29 * tan(2 deg) / 200
    pixel = 2 * 29 * np.tan(np.radians(2)) / 200
    dark = (1 - image[..., 0]).sum() * pixel**2
    assert dark == pytest.approx(np.pi * 0.3**2, rel=0.01)


def test_a_mesh_has_no_exact_surface():
    scene = refshade.scene_from_dict({"objects": [{"shape": "mesh", "positions": [[0, 0, 0], [1, 0, 0],
                                                                               [0, 1, 0]],
                                                   "faces": [[0, 1, 2]]}]})
    with pytest.raises(refshade.SceneError, match=r"objects\[0\]\.shape: .*analytic surface"):
        refshade.render(scene, method="exact")


def test_exact_inside_a_sphere_sees_the_back_face_and_culls_like_opengl():
    scene = refshade.load_scene(
        __import__("pathlib").Path(__file__).resolve().parents[2] / "scenes/stiff/camera-inside.toml")
    a = render_detailed(scene, method="exact")
    b = render_detailed(scene, method="phong")
    assert np.all(a.coverage == 1)
    np.testing.assert_allclose(a.image, b.image, atol=0.02)      # 48 x 24 sphere vs the true one
    assert render_detailed(scene, method="exact", cull="back").coverage.sum() == 0
