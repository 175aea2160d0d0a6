"""The capped cylinder: closed and outward, sharp cap edges, its exact surface, convergence."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.shapes import SHAPES

from helpers import face_normals, mesh_of

CYLINDER = SHAPES["cylinder"]


def test_cylinder_is_closed_and_faces_outwards():
    mesh = mesh_of({"shape": "cylinder", "radius": 0.7, "height": 1.5, "segments": 12})
    # welded by position, every edge is shared by exactly two triangles: no hole in the caps
    keys = np.round(mesh.positions / 1e-9).astype(np.int64)
    _, vertex = np.unique(keys, axis=0, return_inverse=True)
    f = vertex.ravel()[mesh.faces]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    centroids = mesh.positions[mesh.faces].mean(axis=1)
    assert np.all(np.sum(face_normals(mesh) * centroids, axis=1) > 0)       # outward
    assert len(mesh.faces) == CYLINDER.triangle_count(mesh_params(12))


def mesh_params(segments):
    return {**CYLINDER.defaults, "segments": segments}


def test_caps_are_flat_and_the_side_smooth():
    mesh = mesh_of({"shape": "cylinder", "segments": 16})
    on_cap = np.isclose(np.abs(mesh.normals[:, 1]), 1.0)
    side = ~on_cap
    np.testing.assert_allclose(np.abs(mesh.positions[on_cap, 1]), 1.0)     # the caps at +-h/2
    radial = mesh.positions[side] * [1.0, 0.0, 1.0]
    np.testing.assert_allclose(mesh.normals[side], radial / np.linalg.norm(radial, axis=1,
                                                                          keepdims=True), atol=1e-12)
    # the rim has two vertices at each point: one of the cap (flat), one of the side (smooth)
    rim = np.round(mesh.positions[np.isclose(np.abs(mesh.positions[:, 1]), 1.0)], 9)
    _, counts = np.unique(rim[np.linalg.norm(rim[:, [0, 2]], axis=1) > 0.5], axis=0,
                          return_counts=True)
    assert np.all(counts == 2)


def test_exact_hits_lie_on_the_cylinder_and_misses_miss():
    g = np.random.default_rng(7)
    params = {"radius": 0.8, "height": 1.4, "segments": 48}
    o = g.normal(size=(4000, 3)) * 3
    towards = g.uniform(-0.5, 0.5, (4000, 3)) - o
    d = np.where(g.uniform(size=(4000, 1)) < 0.5, towards, g.normal(size=(4000, 3)))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    entry, exit_ = CYLINDER.intersect(params, o, d)
    hit = np.isfinite(entry)
    assert 0.2 < hit.mean() < 1.0
    for t in (entry[hit], exit_[hit]):
        p = o[hit] + t[:, None] * d[hit]
        rho = np.hypot(p[:, 0], p[:, 2])
        on_side = np.isclose(rho, 0.8, atol=1e-9) & (np.abs(p[:, 1]) <= 0.7 + 1e-9)
        on_cap = np.isclose(np.abs(p[:, 1]), 0.7, atol=1e-9) & (rho <= 0.8 + 1e-9)
        assert np.all(on_side | on_cap)
    ts = np.linspace(-10, 10, 4001)
    p = o[~hit][:200, None, :] + ts[None, :, None] * d[~hit][:200, None, :]
    inside = (np.hypot(p[..., 0], p[..., 2]) < 0.8 - 1e-6) & (np.abs(p[..., 1]) < 0.7 - 1e-6)
    assert not inside.any()


def test_exact_normals_are_radial_on_the_side_and_axial_on_the_caps():
    params = {"radius": 1.0, "height": 2.0, "segments": 48}
    p = np.array([[1.0, 0.3, 0.0], [0.0, -0.5, -1.0], [0.2, 1.0, 0.1], [0.1, -1.0, -0.3]])
    np.testing.assert_allclose(CYLINDER.normal(params, p),
                               [[1, 0, 0], [0, 0, -1], [0, 1, 0], [0, -1, 0]], atol=1e-15)


def test_phong_converges_to_the_exact_cylinder():
    """Error against method 0 falls as the side gets more segments (a polygonal outline and
    interpolated normals approach the circle)."""
    base = refshade.load_scene(Path(__file__).resolve().parents[2] / "scenes" / "opengl"
                               / "cylinder.toml")

    def with_segments(n):
        obj = base.objects[0]
        return dataclasses.replace(base, objects=(dataclasses.replace(
            obj, params={**obj.params, "segments": n}),))

    exact = refshade.render(base, method="exact", supersample=2)
    errors = [np.sqrt(np.mean((refshade.render(with_segments(n), method="phong", supersample=2)
                               - exact) ** 2)) for n in (6, 12, 24, 48, 96, 192)]
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    # the rest is the outline's aliasing at 2 x 2 samples, not shading
    assert errors[-1] < 0.2 * errors[0] and errors[-1] < 0.01, errors


@pytest.mark.parametrize("key,value,reason", [("radius", 0.0, "must be in (0"),
                                              ("segments", 2, "must be in [3"),
                                              ("height", -1.0, "must be in (0")])
def test_bad_cylinder_keys_are_named(key, value, reason):
    with pytest.raises(refshade.SceneError) as info:
        refshade.scene_from_dict({"objects": [{"shape": "cylinder", key: value}]}, "c.toml")
    assert info.value.key == f"objects[0].{key}" and reason in info.value.reason
