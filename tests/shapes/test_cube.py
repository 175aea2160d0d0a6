"""The cube."""

import numpy as np

from helpers import face_normals, mesh_of


def test_cube_has_sharp_faces_and_subdivisions():
    mesh = mesh_of({"shape": "cube", "size": 3.0, "subdivisions": 2})
    assert len(mesh.faces) == 6 * 2 * 2 * 2
    np.testing.assert_allclose(np.abs(mesh.positions).max(axis=1), 1.5)
    np.testing.assert_allclose(face_normals(mesh), mesh.normals[mesh.faces[:, 0]], atol=1e-12)
