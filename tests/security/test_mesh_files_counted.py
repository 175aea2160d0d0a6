"""Mesh files counted whole before they are read (issue 36, items 1 and 5): every line of
every kind counts in an OBJ's estimate, unused ones too; a file too large for the limit is
refused from its size, unread; the estimate is made once per file and stays within a small
part of the limit itself. Each attack runs capped at 1 GiB of address space."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

import refshade

from helpers import one_error_line

TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _render(folder: Path, mesh: str, *, limit_gb="0.1", memory_gb=1.0, timeout=60):
    (folder / "s.toml").write_text(f'[[lights]]\n[[objects]]\nshape = "mesh"\npath = "{mesh}"\n')
    cap = int(memory_gb * 2**30)

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    return subprocess.run([sys.executable, "-m", "refshade", "render", "s.toml", "-o", "s.png",
                           "--size", "32x24"], cwd=folder, capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit,
                          env={**os.environ, "REFSHADE_MEMORY_LIMIT_GB": limit_gb})


@pytest.mark.parametrize("filler", ["x\n", "frob 1 2 3\n", "vt 0 0\n", "# a comment\n"])
def test_millions_of_lines_of_any_kind_count_against_the_limit(tmp_path, filler):
    """One face and 6 M lines of another statement (2 GiB peak at a 0.1 GiB limit before)."""
    (tmp_path / "m.obj").write_text(TRIANGLE + filler * 6_000_000)
    done = _render(tmp_path, "m.obj")
    assert done.returncode == 2, done.stderr
    message = one_error_line(done.stderr)
    assert "m.obj" in message and ("over the limit" in message or "may have" in message)
    assert not (tmp_path / "s.png").exists()


def test_a_file_larger_than_the_limit_reads_is_refused_from_its_size(tmp_path):
    """A sparse 1.5 GiB OBJ and .gltf: refused at once, never read (minutes and a
    MemoryError traceback before)."""
    for name in ("big.obj", "big.gltf"):
        with open(tmp_path / name, "wb") as f:
            f.truncate(3 << 29)
        done = _render(tmp_path, name, limit_gb="0.5", timeout=20)
        assert done.returncode == 2 and name in one_error_line(done.stderr), done.stderr
        assert "MemoryError" not in done.stderr and "Traceback" not in done.stderr


def test_the_estimate_is_made_once_per_file(tmp_path, monkeypatch):
    from refshade.shapes import mesh

    (tmp_path / "m.obj").write_text(TRIANGLE * 10)
    (tmp_path / "s.toml").write_text('[[lights]]\n[[objects]]\nshape = "mesh"\npath = "m.obj"\n')
    mesh._file_estimate.cache_clear()
    calls = []
    real = mesh._obj_estimate
    monkeypatch.setattr(mesh, "_obj_estimate", lambda raw: calls.append(len(raw)) or real(raw))
    scene = refshade.load_scene(tmp_path / "s.toml")
    refshade.render(scene, width=32, height=24)
    refshade.render(scene, width=32, height=24)
    assert len(calls) == 1


def test_the_estimate_counts_what_the_readers_split(tmp_path):
    """Indented faces, CRLF, tabs, a continuation and no-break spaces never make it count
    fewer triangles than the reader draws."""
    from refshade.meshfiles import read_mesh_file
    from refshade.shapes.mesh import file_estimate

    square = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    for text in (square + "  f 1 2 3 4\n", (square + "f 1 2 3 4\n").replace("\n", "\r\n"),
                 square + "f\t1\t2\t3\t4\n", square + "f 1 2 \\\n 3 4\n",
                 square + "f 1\u00a02 3 4\n"):
        path = tmp_path / "t.obj"
        path.write_bytes(text.encode("utf-8"))
        try:
            drawn = len(read_mesh_file(path).faces)
        except Exception:  # noqa: BLE001 - a file the reader refuses needs no bound
            continue
        assert file_estimate(path).triangles >= drawn, text


def _fan(count: int, height: float) -> str:
    import numpy as np

    angle = np.linspace(0, 2 * np.pi, count, endpoint=False)
    rows = [f"v 0 0 {height}"] + [f"v {np.cos(a):.9f} {np.sin(a):.9f} 0" for a in angle]
    rows += [f"f 1 {2 + i} {2 + (i + 1) % count}" for i in range(count)]
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize("height", [0.0, 0.5])
def test_a_fan_of_32000_triangles_with_a_crease_angle_is_fast(tmp_path, height):
    """Item 4: 32,000 triangles around one apex, flat (one normal) or a cone (32,000
    normals, each face's neighbours an arc of them): over a minute before, a few seconds
    now (the k-d tree of mesh._sums_within_angle). Bounded by the subprocess timeout; the
    render's own time is under 2 s here."""
    (tmp_path / "fan.obj").write_text(_fan(32_000, height))
    (tmp_path / "s.toml").write_text(
        '[camera]\neye = [0, 0, 3]\n[[lights]]\n[[objects]]\nshape = "mesh"\npath = "fan.obj"\n'
        'normals = "smooth"\ncrease_angle = 30\n')
    done = subprocess.run([sys.executable, "-m", "refshade", "render", "s.toml", "-o", "s.png",
                           "--size", "32x24"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr


def test_normals_scattered_around_one_apex_stay_within_time_and_memory():
    """Item 4's worst case: 20,000 faces at one position with normals all over the sphere
    (no order to exploit). The search's frontier is worked in bounded pieces: the traced
    peak stays under 150 MiB (about 60 MiB measured; the naive pairs would take 3 GiB)."""
    import tracemalloc

    import numpy as np

    from refshade.mesh import smooth_normals

    rng = np.random.default_rng(3)
    n = 20_000
    spokes = rng.normal(size=(n, 3))
    positions = np.r_[[[0.0, 0.0, 0.0]], spokes, spokes + 0.3 * rng.normal(size=(n, 3))]
    faces = np.c_[np.zeros(n, dtype=int), 1 + np.arange(n), 1 + n + np.arange(n)]
    tracemalloc.start()
    try:
        smooth_normals(positions, faces, 30.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 150 << 20


def test_creased_normals_are_the_rules_pair_by_pair():
    """The grouping changes no normal: against the rule written out naively, on meshes
    whose faces share normals (a cube's sides split into triangles) and on random ones."""
    import numpy as np

    from refshade.mesh import corner_angles, smooth_normals

    def naive(positions, faces, angle):
        merged, pid = np.unique(positions, axis=0, return_inverse=True)
        fm = pid.ravel()[faces]
        p = merged[fm]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        w = corner_angles(merged, fm)
        out = np.zeros((len(faces), 3, 3))
        for f in range(len(faces)):
            for k in range(3):
                total = np.zeros(3)
                for g in range(len(faces)):
                    for j in range(3):
                        if fm[g, j] == fm[f, k] and n[f] @ n[g] >= np.cos(np.radians(angle)):
                            total += w[g, j] * n[g]
                out[f, k] = total / np.linalg.norm(total)
        return out

    rng = np.random.default_rng(7)
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    cube_faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                           [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    cases = [(cube, cube_faces)]
    for _ in range(3):
        grid = rng.integers(0, 3, size=(12, 3)).astype(float)
        cases.append((grid, rng.integers(0, 12, size=(20, 3))))
    for positions, faces in cases:
        keep = [f for f in faces if len(set(map(tuple, positions[f]))) == 3 and np.linalg.norm(
            np.cross(positions[f[1]] - positions[f[0]], positions[f[2]] - positions[f[0]])) > 0]
        faces = np.array(keep)
        for angle in (30.0, 89.0):
            new_positions, new_faces, normals, _ = smooth_normals(positions, faces, angle)
            expected = naive(positions, faces, angle)
            np.testing.assert_allclose(normals[new_faces], expected, atol=1e-12)


@pytest.mark.parametrize("degrees", [1.0, 30.0, 90.0, 150.0])
def test_sums_within_an_angle_are_the_pairs_summed(degrees):
    """The tree's search sums what the rule names: against every pair compared, for groups
    far above a leaf (several levels of boxes), normals on a circle (a cone), scattered, and
    repeated along the axes (cosines of exactly 0 and 1: at 90 degrees the limit is 6e-17,
    so a dot of 0 is out, and the margin must send those boxes to the pair test)."""
    import numpy as np

    from refshade.mesh import _sums_within_angle

    limit = float(np.cos(np.radians(degrees)))
    rng = np.random.default_rng(11)
    circle = np.linspace(0, 2 * np.pi, 700, endpoint=False)
    cone = np.c_[np.cos(circle), np.sin(circle), np.full(700, 0.4)]
    axes = np.repeat(np.r_[np.eye(3), -np.eye(3)], 50, axis=0)
    normals = np.r_[cone, rng.normal(size=(900, 3)), axes, rng.normal(size=(40, 3))]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    group = np.r_[np.zeros(700), np.ones(900), np.full(300, 2), rng.integers(3, 9, 40)].astype(int)
    shuffle = rng.permutation(len(group))
    group, normals = group[shuffle], normals[shuffle]
    value, weight = rng.normal(size=(len(group), 3)), rng.uniform(0.1, 3, len(group))
    summed, scaled = _sums_within_angle(group, normals, value, weight, limit)
    a, b = normals[:, None, :], normals[None, :, :]
    cosine = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]
    counted = (group[:, None] == group[None, :]) & (cosine >= limit)
    np.testing.assert_allclose(summed, counted @ value, rtol=0, atol=1e-9)   # sums of ~1000 terms
    np.testing.assert_allclose(scaled, counted @ weight, rtol=0, atol=1e-9)


def test_random_obj_files_read_within_their_estimate(tmp_path_factory):
    """A property test (hypothesis): whatever a valid OBJ holds (vertices, normals, faces of
    3 to 6 corners, unknown statements, comments, blank lines, tabs, CRLF, indentation that
    sends it to the line-by-line reader), the reader's traced peak is within the estimate
    the memory limit is checked with."""
    import tracemalloc
    import warnings as warnings_module

    hypothesis = pytest.importorskip("hypothesis")
    st = hypothesis.strategies
    from refshade.meshfiles import read_mesh_file
    from refshade.shapes.mesh import _file_estimate, file_estimate

    warm = tmp_path_factory.mktemp("warm") / "w.obj"
    warm.write_text(TRIANGLE)
    with warnings_module.catch_warnings():
        warnings_module.simplefilter("ignore")
        read_mesh_file(warm)           # what a first read imports is the process's, not the file's

    @hypothesis.settings(max_examples=25, deadline=None, derandomize=True, database=None,
                         suppress_health_check=list(hypothesis.HealthCheck))
    @hypothesis.given(vertices=st.integers(3, 3000), faces=st.integers(1, 3000),
                      corners=st.integers(3, 6), normals=st.booleans(),
                      other=st.integers(0, 20_000), gap=st.sampled_from([" ", "\t", "  "]),
                      crlf=st.booleans(), indent=st.booleans(), seed=st.integers(0, 2**16))
    def within(vertices, faces, corners, normals, other, gap, crlf, indent, seed):
        import numpy as np

        rng = np.random.default_rng(seed)
        lines = [f"v{gap}{x:.5f}{gap}{y:.5f}{gap}{z:.5f}" for x, y, z in rng.random((vertices, 3))]
        if normals:
            lines.append("vn 0 0 1")
        index = rng.integers(1, vertices + 1, size=(faces, corners))
        form = "{}//1" if normals else "{}"
        lines += ["f" + "".join(gap + form.format(i) for i in row) for row in index]
        kinds = ["frob 1 2", "# a comment", "", "g part", "s 1", "vt 0.5 0.5", "o thing"]
        lines += [kinds[k] for k in rng.integers(0, len(kinds), size=other)]
        order = rng.permutation(len(lines) - vertices) + vertices
        body = lines[:vertices] + [lines[i] for i in order]
        if indent:
            body[-1] = "  " + body[-1]
        text = ("\r\n" if crlf else "\n").join(body) + "\n"
        path = tmp_path_factory.mktemp("obj") / "m.obj"
        path.write_text(text, newline="")
        _file_estimate.cache_clear()
        estimate = file_estimate(path).reading_bytes
        tracemalloc.start()
        try:
            with warnings_module.catch_warnings():
                warnings_module.simplefilter("ignore")
                read_mesh_file(path)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak <= estimate, (peak, estimate, vertices, faces, corners, other, indent)

    within()
