"""Shapes: the die's layout and bevel, the sphere, the cube, inline and file meshes, normals."""

import numpy as np
import pytest

import refshade
from helpers import face_normals
from refshade import vertex_normals
from refshade.shapes import die as die_shape

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def mesh_of(obj, **scene):
    return refshade.tessellate(refshade.scene_from_dict({"objects": [obj], **scene}))[0]


def components(faces):
    """Connected components of triangles sharing a vertex (union-find on vertices)."""
    parent = {}

    def find(a):
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b, c in faces:
        for u, v in ((a, b), (b, c)):
            parent[find(u)] = find(v)
    return len({find(a) for a, _, _ in faces})


def pip_counts(mesh):
    """Number of pips (connected pip polygons) on the face whose normal is each axis."""
    pip_id = len(mesh.materials) - 1
    pips = mesh.faces[mesh.material_ids == pip_id]
    n = face_normals(mesh)[mesh.material_ids == pip_id]
    axis = np.argmax(n @ AXES.T, axis=1)
    return {tuple(AXES[k].astype(int)): components(pips[axis == k]) for k in range(6)}


@pytest.mark.parametrize("bevel", [0.0, 0.16])
def test_die_opposite_faces_sum_to_seven(bevel):
    counts = pip_counts(mesh_of({"shape": "die", "bevel": bevel}))
    assert sorted(counts.values()) == [1, 2, 3, 4, 5, 6]
    for axis, count in counts.items():
        assert count + counts[tuple(-np.array(axis))] == 7


def test_die_is_right_handed():
    """1, 2, 3 counter-clockwise around their corner seen from outside: det[n1 n2 n3] > 0."""
    counts = pip_counts(mesh_of({"shape": "die"}))
    normal = {c: np.array(a) for a, c in counts.items()}
    assert np.linalg.det(np.stack([normal[1], normal[2], normal[3]])) > 0


def test_die_follows_its_modelling_transform():
    counts = pip_counts(mesh_of({"shape": "die", "rotate": [[90.0, 0, 1, 0]]}))
    assert counts[(1, 0, 0)] == 1          # face 1 (+z) turned to +x by glRotate(90, 0, 1, 0)


def test_pips_are_discs_of_the_given_radius():
    size, bevel, radius = 2.0, 0.2, 0.15
    mesh = mesh_of({"shape": "die", "size": size, "bevel": bevel, "pip_radius": radius,
                    "subdivisions": 8})
    on_front = mesh.material_ids == 1
    corners = mesh.positions[mesh.faces[on_front]].reshape(-1, 3)
    front = corners[np.isclose(corners[:, 2], 1.0)]
    centre = die_shape.pip_centres(1, size, bevel)[0]
    r = np.hypot(front[:, 0] - centre[0], front[:, 1] - centre[1])
    assert r.max() == pytest.approx(radius, rel=1e-12)        # vertices on the circle


def test_bevelled_die_is_closed_and_smooth():
    mesh = mesh_of({"shape": "die", "bevel": 0.2, "subdivisions": 4})
    # every edge shared by two triangles once the per-material copies are merged by position
    keys = np.unique(np.round(mesh.positions, 9), axis=0, return_inverse=True)[1].ravel()
    f = keys[mesh.faces]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    assert np.all(count == 2)
    # vertex normals: unit, and close to the rounded box's true normal (within a segment angle)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, rtol=1e-12)
    h = 1.0 - 0.2
    true = mesh.positions - np.clip(mesh.positions, -h, h)
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.sum(true * mesh.normals, axis=1), -1, 1)))
    assert angle.max() < 45.0 / 4             # one bevel segment is 45/subdivisions degrees
    # faces wind counter-clockwise seen from outside
    assert np.all(np.sum(face_normals(mesh) * true[mesh.faces[:, 0]], axis=1) > 0)


def test_sharp_die_keeps_face_normals():
    mesh = mesh_of({"shape": "die", "bevel": 0.0})
    assert np.all(np.isclose(np.abs(mesh.normals).max(axis=1), 1.0))      # axis-aligned normals


def test_face_materials_index_faces_by_pip_count():
    mats = [{"diffuse": [i / 10, 0, 0]} for i in range(1, 7)]
    mesh = mesh_of({"shape": "die", "face_materials": mats})
    assert len(mesh.materials) == 7
    counts = pip_counts(mesh)
    for axis, count in counts.items():
        body = (mesh.material_ids != 6) & (face_normals(mesh) @ np.array(axis) > 0.999)
        assert set(mesh.material_ids[body]) == {count - 1}


def test_sphere_is_outward_closed_and_smooth():
    mesh = mesh_of({"shape": "sphere", "radius": 2.0, "segments": 32, "rings": 16})
    np.testing.assert_allclose(np.linalg.norm(mesh.positions, axis=1), 2.0)
    centroid = mesh.positions[mesh.faces].mean(axis=1)
    assert np.all(np.sum(face_normals(mesh) * centroid, axis=1) > 0)
    radial = mesh.positions / 2.0
    assert np.degrees(np.arccos(np.clip(np.sum(radial * mesh.normals, 1), -1, 1))).max() < 1.0
    assert len(mesh.faces) == 2 * 32 * (16 - 1)


def test_cube_has_sharp_faces_and_subdivisions():
    mesh = mesh_of({"shape": "cube", "size": 3.0, "subdivisions": 2})
    assert len(mesh.faces) == 6 * 2 * 2 * 2
    np.testing.assert_allclose(np.abs(mesh.positions).max(axis=1), 1.5)
    np.testing.assert_allclose(face_normals(mesh), mesh.normals[mesh.faces[:, 0]], atol=1e-12)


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
