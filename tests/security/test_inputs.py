"""Files a scene names are read only inside its folder, only when regular, only once, and
within the memory limit; hostile values end in one line (issue 23, reading and limits)."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
import tracemalloc
import warnings

import numpy as np
import pytest

from refshade import load_scene
from refshade._checks import SceneError
from refshade.meshfiles import MeshFileError, read_mesh_file
from refshade.shapes.mesh import file_estimate

from helpers import needs, one_error_line, run

TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def mesh_scene(folder, mesh="m.obj"):
    path = folder / "s.toml"
    path.write_text(f'[image]\nwidth = 24\nheight = 16\n[[lights]]\n[[objects]]\nshape = "mesh"\n'
                    f'path = "{mesh}"\n')
    return path


@pytest.mark.parametrize("name", ["/etc/passwd", "../outside.mtl", "sub/../../outside.mtl"])
def test_an_obj_cannot_read_a_library_outside_the_scene_folder(tmp_path, capsys, name):
    (tmp_path / "outside.mtl").write_text("newmtl secret\nKd 1 0 0\n")
    folder = tmp_path / "scene"
    folder.mkdir()
    (folder / "m.obj").write_text(f"mtllib {name}\n" + TRIANGLE_OBJ)
    rc, _, err = run(capsys, "render", mesh_scene(folder), "-o", folder / "o.png")
    assert rc == 2 and "mtllib" in one_error_line(err) and "--allow-outside-paths" in err
    assert not (folder / "o.png").exists()


def test_a_file_that_is_not_an_mtl_gives_one_short_warning(tmp_path):
    (tmp_path / "x.mtl").write_text("".join(f"secret-line-{i}:with:private:words\n" for i in range(50)))
    (tmp_path / "m.obj").write_text("mtllib x.mtl x.mtl x.mtl\n" + TRIANGLE_OBJ)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_mesh_file(tmp_path / "m.obj", tmp_path)
    texts = [str(w.message) for w in caught]
    assert len(texts) == 1 and "(and 49 more)" in texts[0]
    assert "private" not in texts[0]                       # a 16-character excerpt at most


def test_each_library_is_read_once_however_often_it_is_named(tmp_path, monkeypatch):
    from refshade.meshfiles import obj

    (tmp_path / "big.mtl").write_text("newmtl a\nKd 1 0 0\n")
    (tmp_path / "m.obj").write_text("mtllib big.mtl big.mtl ./big.mtl\nmtllib big.mtl\n" + TRIANGLE_OBJ)
    reads = []
    real = obj.read_mtl
    monkeypatch.setattr(obj, "read_mtl", lambda p: reads.append(p) or real(p))
    read_mesh_file(tmp_path / "m.obj", tmp_path)
    assert len(reads) == 1


def gltf_with_buffer(folder, uri: str):
    doc = {"asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 36}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}]}
    (folder / "m.gltf").write_text(json.dumps(doc))
    return folder / "m.gltf"


@pytest.mark.parametrize("uri", ["../outside.bin", "%2E%2E/outside.bin", "%2e%2e%2foutside.bin",
                                 "ABSOLUTE", "/dev/zero", "FIFO", "file:///etc/passwd",
                                 "http://example.com/x.bin"])
def test_a_gltf_buffer_uri_cannot_leave_the_folder_or_name_a_device(tmp_path, uri):
    (tmp_path / "outside.bin").write_bytes(np.zeros(9, np.float32).tobytes())
    folder = tmp_path / "scene"
    folder.mkdir()
    if uri == "FIFO":
        os.mkfifo(folder / "pipe.bin")
        uri = "pipe.bin"
    elif uri == "ABSOLUTE":
        uri = str(tmp_path / "outside.bin")
    path = gltf_with_buffer(folder, uri)
    code = ("import sys; from pathlib import Path; from refshade.meshfiles import read_mesh_file\n"
            f"read_mesh_file(Path({str(path)!r}), Path({str(folder)!r}))")
    # in a child, so that a regression that blocks on the FIFO fails instead of hanging
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "MeshFileError" in done.stderr and "buffers[0].uri" in done.stderr


def test_inside_paths_and_percent_escapes_still_read(tmp_path):
    (tmp_path / "my buffer.bin").write_bytes(np.eye(3, dtype=np.float32).tobytes())
    mesh = read_mesh_file(gltf_with_buffer(tmp_path, "my%20buffer.bin"), tmp_path)
    assert len(mesh.faces) == 1


def obj_text(vertices: int, faces: int, *, prefix="", end="\n") -> str:
    return ("".join(f"{prefix}v {i} {i % 5} {i % 3}{end}" for i in range(vertices))
            + "".join(f"{prefix}f {i + 1} {i + 2} {i + 3}{end}" for i in range(faces)))


@pytest.mark.parametrize("prefix, end", [(" ", "\n"), ("\t", "\r\n"), ("", "\r")])
def test_faces_are_counted_however_they_are_written(tmp_path, prefix, end):
    (tmp_path / "m.obj").write_bytes(obj_text(300, 200, prefix=prefix, end=end).encode())
    assert file_estimate(tmp_path / "m.obj").triangles == 200
    assert len(read_mesh_file(tmp_path / "m.obj").faces) == 200


def grid(n):
    side = int(np.sqrt(n / 2)) + 2
    xs, ys = np.meshgrid(np.arange(side), np.arange(side))
    positions = np.stack([xs.ravel(), ys.ravel(), (xs * ys % 7).ravel()], 1).astype(float)
    i = (np.arange(side - 1)[:, None] * side + np.arange(side - 1)[None, :]).ravel()
    faces = np.concatenate([np.stack([i, i + 1, i + side], 1), np.stack([i + 1, i + side + 1, i + side], 1)])
    return positions, faces


def write_grid(folder, kind, n):
    positions, faces = grid(n)
    if kind.startswith("obj"):
        lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in positions]
        if kind == "obj-vn":
            lines += ["vn 0 0 1"] + [f"f {a + 1}//1 {b + 1}//1 {c + 1}//1" for a, b, c in faces]
        elif kind == "obj-only-v":
            lines += ["f 1 2 3"]
        else:
            lines += ["s 1"] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
        (folder / "m.obj").write_text("\n".join(lines) + "\n")
        return folder / "m.obj"
    blob = positions.astype(np.float32).tobytes() + faces.astype(np.uint32).tobytes()
    doc = {"asset": {"version": "2.0"},
           "buffers": [{"uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
                        "byteLength": len(blob)}],
           "bufferViews": [{"buffer": 0, "byteLength": positions.size * 4},
                           {"buffer": 0, "byteOffset": positions.size * 4, "byteLength": faces.size * 4}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(positions), "type": "VEC3"},
                         {"bufferView": 1, "componentType": 5125, "count": faces.size, "type": "SCALAR"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "nodes": [{"mesh": 0}] * (3 if kind == "gltf-instanced" else 1),
           "scenes": [{"nodes": [0, 1, 2] if kind == "gltf-instanced" else [0]}]}
    (folder / "m.gltf").write_text(json.dumps(doc))
    return folder / "m.gltf"


@pytest.mark.parametrize("kind", ["obj", "obj-vn", "obj-only-v", "gltf", "gltf-instanced"])
def test_the_readers_peak_memory_is_within_their_estimate(tmp_path, kind):
    path = write_grid(tmp_path, kind, 20_000)
    estimate = file_estimate(path).reading_bytes
    tracemalloc.start()
    try:
        read_mesh_file(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # the guard must never under-count (peak <= estimate); 3x keeps it from refusing
    # files that would fit (the constants are rounded up from these measurements), beside
    # the OBJ reader's fixed buffers (OBJ_BYTES_BASE)
    from refshade.shapes.mesh import OBJ_BYTES_BASE

    assert peak <= estimate <= 3 * peak + OBJ_BYTES_BASE + 200_000, (kind, peak, estimate)


def test_a_gltf_mesh_drawn_by_many_nodes_is_counted_per_node(tmp_path):
    assert file_estimate(write_grid(tmp_path, "gltf-instanced", 2000)).triangles == \
        3 * file_estimate(write_grid(tmp_path, "gltf", 2000)).triangles


def test_an_accessor_without_a_buffer_view_cannot_allocate_past_the_limit(tmp_path, monkeypatch):
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.1")
    doc = {"asset": {"version": "2.0"},
           "accessors": [{"componentType": 5126, "count": 150_000_000, "type": "VEC3"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}]}
    (tmp_path / "m.gltf").write_text(json.dumps(doc))
    with pytest.raises(MeshFileError, match="over the memory limit"):
        read_mesh_file(tmp_path / "m.gltf")
    with pytest.raises(SceneError, match="over the limit"):
        from refshade._limits import check_memory

        check_memory(load_scene(mesh_scene(tmp_path, "m.gltf")))


def test_an_obj_of_vertices_only_is_refused_before_it_is_read(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.1")
    write_grid(tmp_path, "obj-only-v", 600_000)
    rc, _, err = run(capsys, "render", mesh_scene(tmp_path), "-o", tmp_path / "o.png")
    assert rc == 2 and "objects[0].path" in one_error_line(err) and "over the limit" in err


GOOD_GLTF = {"asset": {"version": "2.0"},
             "buffers": [{"uri": "data:application/octet-stream;base64,"
                                 + base64.b64encode(np.eye(3, dtype=np.float32).tobytes()).decode(),
                          "byteLength": 36}],
             "bufferViews": [{"buffer": 0, "byteLength": 36}],
             "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
             "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
             "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}]}
BAD_GLTF = {
    "string byteLength": ("buffers", 0, "byteLength", "36"),
    "negative byteOffset": ("bufferViews", 0, "byteOffset", -4),
    "negative accessor offset": ("accessors", 0, "byteOffset", -12),
    "float count": ("accessors", 0, "count", 3.5),
    "huge count": ("accessors", 0, "count", 10**30),
    "string componentType": ("accessors", 0, "componentType", "5126"),
    "list type": ("accessors", 0, "type", ["VEC3"]),
    "string bufferView": ("accessors", 0, "bufferView", "0"),
    "string stride": ("bufferViews", 0, "byteStride", "12"),
    "short matrix": ("nodes", 0, "matrix", [1, 0, 0]),
    "string rotation": ("nodes", 0, "rotation", "abcd"),
    "children int": ("nodes", 0, "children", 5),
    "children out of range": ("nodes", 0, "children", [7]),
    "mesh string": ("nodes", 0, "mesh", "0"),
    "primitives dict": ("meshes", 0, "primitives", {"a": 1}),
    "attributes list": ("meshes", 0, "primitives", [{"attributes": [0]}]),
    "material float": ("meshes", 0, "primitives", [{"attributes": {"POSITION": 0}, "material": 0.5}]),
    "mode string": ("meshes", 0, "primitives", [{"attributes": {"POSITION": 0}, "mode": "4"}]),
    "node not object": ("nodes", 0, None, 3),
    "scene nodes string": ("scenes", 0, "nodes", "0"),
    "huge translation": ("nodes", 0, "translation", [1e300, 0, 0]),
    "bool count": ("accessors", 0, "count", True),
}


@pytest.mark.parametrize("case", sorted(BAD_GLTF))
def test_a_gltf_value_of_the_wrong_kind_is_one_error(tmp_path, case):
    kind, index, key, value = BAD_GLTF[case]
    doc = json.loads(json.dumps(GOOD_GLTF))
    if key is None:
        doc[kind][index] = value
    else:
        doc[kind][index][key] = value
    (tmp_path / "m.gltf").write_text(json.dumps(doc))
    with pytest.raises(MeshFileError, match="m.gltf"):
        read_mesh_file(tmp_path / "m.gltf")


def test_a_gltf_nested_very_deeply_is_one_error(tmp_path):
    deep = "[" * 100_000 + "]" * 100_000
    (tmp_path / "m.gltf").write_text('{"asset": {"version": "2.0"}, "x": ' + deep + "}")
    with pytest.raises(MeshFileError, match="nested too deeply"):
        read_mesh_file(tmp_path / "m.gltf")


@pytest.mark.parametrize("text, message", [
    (TRIANGLE_OBJ.replace("f 1 2 3", "f 1 2 99999999999999999999"), "out of range"),
    (TRIANGLE_OBJ.replace("f 1", "s \u00b2\nf 1"), "group number"),
    (TRIANGLE_OBJ.replace("v 1 0 0", "v 1e300 0 0"), "finite numbers"),
    (TRIANGLE_OBJ.replace("v 1 0 0", "v nan 0 0"), "finite numbers"),
    (TRIANGLE_OBJ.replace("f 1 2 3", "f 1 2 -99999999999999999999999"), "out of range"),
])
def test_hostile_obj_values_are_one_error(tmp_path, text, message):
    (tmp_path / "m.obj").write_text(text)
    with pytest.raises(MeshFileError, match=message):
        read_mesh_file(tmp_path / "m.obj")


@needs("trimesh")
def test_a_ply_face_index_out_of_range_is_one_error(tmp_path):
    (tmp_path / "m.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                    "property float y\nproperty float z\nelement face 1\n"
                                    "property list uchar int vertex_indices\nend_header\n"
                                    "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    with pytest.raises(MeshFileError, match="out of range"):
        read_mesh_file(tmp_path / "m.ply")


@pytest.mark.parametrize("target", ["FIFO", "/dev/zero"])
def test_a_fifo_or_device_as_scene_is_refused_without_blocking(tmp_path, target):
    if target == "FIFO":
        os.mkfifo(tmp_path / "scene.toml")
        target = str(tmp_path / "scene.toml")
    done = subprocess.run([sys.executable, "-m", "refshade", "render", target, "-o",
                           str(tmp_path / "o.png")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "not a regular file" in one_error_line(done.stderr)


def test_a_toml_key_of_many_dotted_parts_is_refused_at_once(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[" + ".".join(["a"] * 100_000) + "]\n")
    with pytest.raises(SceneError, match="dotted parts"):
        load_scene(path)


@needs("png")
def test_an_image_declaring_more_pixels_than_the_limit_is_refused_before_decoding(tmp_path):
    import png

    path = tmp_path / "big.png"
    with open(path, "wb") as f:
        png.Writer(12000, 12000, greyscale=True, bitdepth=16).write(
            f, (np.zeros(12000, np.uint16) for _ in range(12000)))
    from refshade.image import read_image

    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="12000x12000 pixels"):
            read_image(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 << 20                             # nothing decoded


@needs("OpenEXR")
def test_an_exr_with_a_nan_pixel_is_refused(tmp_path, capsys):
    import OpenEXR

    from helpers import small_scene

    pixels = np.ones((24, 32, 3), np.float32)
    pixels[3, 3, 1] = np.nan
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"RGB": pixels}) as exr:
        exr.write(str(tmp_path / "nan.exr"))
    rc, _, err = run(capsys, "check", small_scene(tmp_path), tmp_path / "nan.exr")
    assert rc == 2 and "NaN" in one_error_line(err)


@pytest.mark.parametrize("flag", [["--tolerance", "nan"], ["--tolerance", "inf"], ["--share", "nan"]])
def test_numeric_flags_refuse_nan_and_infinity(tmp_path, capsys, flag):
    from helpers import small_scene

    scene = small_scene(tmp_path)
    run(capsys, "render", scene, "-o", tmp_path / "a.png", "-q")
    rc, _, err = run(capsys, "check", scene, tmp_path / "a.png", *flag)
    assert rc == 2 and flag[0] in one_error_line(err)


def test_the_stored_digest_covers_the_mtl(tmp_path):
    from refshade.tools.testing import scene_digest

    (tmp_path / "m.mtl").write_text("newmtl a\nKd 1 0 0\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nusemtl a\n" + TRIANGLE_OBJ)
    before = scene_digest(load_scene(mesh_scene(tmp_path)))
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 0 1 0\n")
    assert scene_digest(load_scene(mesh_scene(tmp_path))) != before
