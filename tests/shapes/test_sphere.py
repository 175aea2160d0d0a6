"""The UV sphere."""

import numpy as np

from helpers import face_normals, mesh_of


def test_sphere_is_outward_closed_and_smooth():
    mesh = mesh_of({"shape": "sphere", "radius": 2.0, "segments": 32, "rings": 16})
    np.testing.assert_allclose(np.linalg.norm(mesh.positions, axis=1), 2.0)
    centroid = mesh.positions[mesh.faces].mean(axis=1)
    assert np.all(np.sum(face_normals(mesh) * centroid, axis=1) > 0)
    radial = mesh.positions / 2.0
    assert np.degrees(np.arccos(np.clip(np.sum(radial * mesh.normals, 1), -1, 1))).max() < 1.0
    assert len(mesh.faces) == 2 * 32 * (16 - 1)
