"""Inline meshes and mesh files."""

import numpy as np
import pytest

import refshade

from helpers import mesh_of


def test_inline_mesh_keeps_order_winding_and_normals():
    positions = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    faces = [[0, 1, 2], [3, 2, 1]]
    mesh = mesh_of({"shape": "mesh", "positions": positions, "faces": faces,
                    "normals": [[0, 0, 2]] * 4})
    np.testing.assert_array_equal(mesh.faces, faces)
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 4)      # unit, as given


def test_mesh_file_through_trimesh(tmp_path):
    pytest.importorskip("trimesh")
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "s.toml").write_text('[[objects]]\nshape = "mesh"\npath = "tri.obj"\n')
    mesh = refshade.tessellate(refshade.load_scene(tmp_path / "s.toml"))[0]
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3)
