"""The memory limit: refused before anything is allocated, meshes counted from their files."""

import pytest

import refshade
from refshade.shapes import mesh as mesh_shape


def ply_header_claiming(faces: int) -> bytes:
    return (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
            b"property float y\nproperty float z\n"
            + f"element face {faces}\n".encode() + b"property list uchar int vertex_indices\n"
            b"end_header\n")


def test_a_mesh_file_over_the_limit_is_refused_before_loading(tmp_path, monkeypatch):
    path = tmp_path / "huge.ply"
    path.write_bytes(ply_header_claiming(1_300_000))            # 1.3 M triangles claimed
    scene_file = tmp_path / "s.toml"
    scene_file.write_text('[[objects]]\nshape = "mesh"\npath = "huge.ply"\n')
    scene = refshade.load_scene(scene_file)

    def never(*args, **kwargs):
        raise AssertionError("the file was read before the memory check")

    monkeypatch.setattr(mesh_shape, "read_mesh_file", never)
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.5")
    with pytest.raises(refshade.SceneError) as info:
        refshade.render(scene, width=64, height=48)
    assert info.value.key == "objects[0].path" and "1,300,000 triangles" in info.value.reason


def test_a_mesh_file_within_the_limit_renders(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.icosphere(subdivisions=1).export(tmp_path / "ball.ply")
    (tmp_path / "s.toml").write_text('[[objects]]\nshape = "mesh"\npath = "ball.ply"\n'
                                     '[[lights]]\n')
    image = refshade.render(refshade.load_scene(tmp_path / "s.toml"), width=32, height=24)
    assert image.max() > 0.1


def test_an_image_over_the_limit_names_the_image(monkeypatch):
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.01")
    with pytest.raises(refshade.SceneError) as info:
        refshade.render(refshade.builtin_scene(), width=4000, height=3000)
    assert info.value.key == "image"
