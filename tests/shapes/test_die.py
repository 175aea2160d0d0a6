"""The die: its layout (a standard right-handed die), its bevel, pips and face materials."""

import numpy as np
import pytest

from refshade.shapes import die as die_shape

from helpers import components, face_normals, mesh_of

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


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
