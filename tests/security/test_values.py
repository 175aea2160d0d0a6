"""Values and small files read within bounds (issue 36, items 8, 10 and 16): a vertex file
compared with the scene before it is read, a hash library that is a regular file of bounded
size and depth, JSON that is always JSON, no NumPy warning on stderr."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.tools.outputs import OutputError, json_text
from refshade.tools.testing import _read_library

from helpers import one_error_line, run, small_scene

SCENES = Path(__file__).resolve().parents[2] / "scenes"
DIE = SCENES / "check" / "die.toml"


def _refshade(*args, memory_gb: float = 1.5, timeout: float = 60):
    """``refshade ARGS`` in a process with an address-space cap (what an attacker's input
    must stay under) and a time limit."""
    cap = int(memory_gb * 2**30)

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    return subprocess.run([sys.executable, "-m", "refshade", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, preexec_fn=limit,
                          env={**os.environ, "REFSHADE_MEMORY_LIMIT_GB": "0.5"})


def test_json_is_always_json():
    text = json_text({"a": float("inf"), "b": [1.0, float("nan")], "c": {"d": -float("inf")}})
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert data["a"] is None and data["b"] == [1.0, None] and data["c"]["d"] is None
    assert data["non_finite_as_null"] == ["a", "b[1]", "c.d"]


def test_an_image_of_huge_values_is_one_line_and_no_warning(tmp_path):
    image = refshade.render(DIE)
    image[10:20, 10:20] = 1e308
    np.save(tmp_path / "big.npy", image)
    done = _refshade("check", DIE, tmp_path / "big.npy", "--json", "-")
    assert done.returncode == 2
    assert done.stdout == "" and "Warning" not in done.stderr
    assert "big.npy" in one_error_line(done.stderr) and "magnitude" in done.stderr


def test_vertices_of_huge_values_are_one_line(tmp_path, capsys):
    from refshade.tools.vertices import used_vertices

    scene = refshade.load_scene(DIE)
    from refshade.tools.export import lit_vertices
    count = len(lit_vertices(scene))
    assert count >= len(used_vertices(scene))
    np.save(tmp_path / "v.npy", np.full((count, 2, 3), 1e308))
    rc, out, err = run(capsys, "check", DIE, "--vertices", tmp_path / "v.npy", "--json", "-")
    assert rc == 2 and out == "" and "beyond" in one_error_line(err)


def test_a_sparse_vertex_file_is_refused_by_its_size_before_it_is_read(tmp_path):
    big = tmp_path / "v.bin"
    with open(big, "wb") as f:
        f.truncate(700 << 20)                 # 700 MiB of holes: nothing to read quickly
    done = _refshade("check", DIE, "--vertices", big, memory_gb=1.0, timeout=30)
    assert done.returncode == 2 and "bytes" in one_error_line(done.stderr)


def test_a_csv_far_larger_than_the_scene_needs_is_refused(tmp_path, capsys):
    big = tmp_path / "v.csv"
    big.write_bytes(b"0.5,0.5,0.5\n" * 3_000_000)            # 36 MB for a die of few vertices
    rc, _, err = run(capsys, "check", DIE, "--vertices", big)
    assert rc == 2 and "v.csv" in one_error_line(err)


def test_a_npy_declaring_two_to_the_34_values_is_refused_from_its_header(tmp_path):
    header = {"descr": "<f8", "fortran_order": False, "shape": (1 << 34,)}
    path = tmp_path / "v.npy"
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, header)
        f.write(b"\0" * 64)
    done = _refshade("check", DIE, "--vertices", path, memory_gb=1.0, timeout=30)
    assert done.returncode == 2 and "declares" in one_error_line(done.stderr)
    assert "MemoryError" not in done.stderr and "Traceback" not in done.stderr


def test_a_deeply_nested_hash_library_is_one_line(tmp_path):
    path = tmp_path / "hashes.json"
    path.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(OutputError, match="hashes.json.*nested deeper"):
        _read_library(path)


def test_a_hash_library_that_is_a_device_or_a_fifo_is_refused_unread(tmp_path):
    with pytest.raises(OutputError, match="not a regular file"):
        _read_library(Path("/dev/zero"))
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    result: list[BaseException] = []

    def read():
        try:
            _read_library(fifo)
        except OutputError as exc:
            result.append(exc)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(10)
    assert not reader.is_alive(), "reading a FIFO hung"
    assert result and "not a regular file" in str(result[0])


def test_a_hostile_hash_library_in_a_pytest_run_is_one_line(tmp_path):
    """The plugin's path (an INTERNALERROR with RecursionError before)."""
    scene = small_scene(tmp_path)
    (tmp_path / "test_it.py").write_text(
        "import pytest, refshade\n\n"
        f"@pytest.mark.refshade({str(scene)!r})\ndef test_one():\n"
        f"    return refshade.render({str(scene)!r})\n")
    (tmp_path / "hashes.json").write_text("{" * 100_000)
    done = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q",
                           "--refshade-hash-library", "hashes.json"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    text = done.stdout + done.stderr
    assert "INTERNALERROR" not in text and "RecursionError" not in text
    assert "--refshade-hash-library" in text and "hashes.json" in text


def test_an_image_that_is_a_fifo_is_refused_unopened(tmp_path, capsys):
    fifo = tmp_path / "image.png"
    os.mkfifo(fifo)
    result: list[int] = []
    reader = threading.Thread(target=lambda: result.append(run(capsys, "check", DIE, fifo)[0]),
                              daemon=True)
    reader.start()
    reader.join(20)
    assert not reader.is_alive(), "checking a FIFO hung"
    assert result == [2]
