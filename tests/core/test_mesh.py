"""Vertex normals and the modelling transform of normals."""

import numpy as np

from refshade import vertex_normals

from helpers import mesh_of


def test_vertex_normal_is_the_average_of_adjacent_polygons():
    # a valley: two faces at +-45 degrees meeting along the x axis, normals (0, -+1, 1)/sqrt 2
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1], [1, 1, 1], [0, -1, 1], [1, -1, 1]], float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [0, 4, 5], [0, 5, 1]])
    n = vertex_normals(positions, faces)
    np.testing.assert_allclose(n[0], [0, 0, 1], atol=1e-12)        # on the crease: the mean of both
    np.testing.assert_allclose(n[2], np.array([0, -1, 1]) / np.sqrt(2), atol=1e-12)


def test_normals_that_cancel_become_zero_not_nan():
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    n = vertex_normals(positions, np.array([[0, 1, 2], [0, 2, 1]]))
    assert np.all(np.isfinite(n)) and np.all(n == 0)


def test_scaling_renormalises_normals_by_the_inverse_transpose():
    mesh = mesh_of({"shape": "sphere", "scale": [2.0, 1.0, 1.0], "segments": 16, "rings": 8})
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    p = mesh.positions
    gradient = np.stack([p[:, 0] / 4, p[:, 1], p[:, 2]], 1)   # ellipsoid x^2/4 + y^2 + z^2 = 1
    gradient /= np.linalg.norm(gradient, axis=1, keepdims=True)
    assert np.min(np.sum(gradient * mesh.normals, axis=1)) > np.cos(np.radians(15))
