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
    monkeypatch.setattr(mesh, "_obj_estimate", lambda path, raw: calls.append(path) or real(path, raw))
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
