"""A task's files reach workers that cannot see the client's folder; the local cluster
admits nobody else; bad addresses and worker counts end in one line (issue 23, cluster)."""

from __future__ import annotations

import pickle
import shutil
import socket
import threading

import numpy as np
import pytest

from refshade import load_scene, render
from refshade.tools.execution import ExecutionError, Files, check_workers, executing, landing

from helpers import needs, one_error_line, run

OBJ = ("mtllib materials/m.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
       "usemtl red\nf 1 2 3\nusemtl green\nf 1 3 4\n")


def write_scene(folder, kind):
    (folder / "materials").mkdir(parents=True)
    (folder / "materials" / "m.mtl").write_text("newmtl red\nKd 1 0 0\nnewmtl green\nKd 0 1 0\n")
    mesh = "m.obj"
    if kind == "obj":
        (folder / "m.obj").write_text(OBJ)
    else:
        import json

        positions = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0]], np.float32)
        (folder / "data.bin").write_bytes(positions.tobytes())
        (folder / "m.gltf").write_text(json.dumps({
            "asset": {"version": "2.0"}, "buffers": [{"uri": "data.bin", "byteLength": 36}],
            "bufferViews": [{"buffer": 0, "byteLength": 36}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
            "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}]}))
        mesh = "m.gltf"
    (folder / "s.toml").write_text(
        '[image]\nwidth = 32\nheight = 24\n[camera]\neye = [0, 0, 4]\n[[lights]]\n'
        f'[[objects]]\nshape = "mesh"\npath = "{mesh}"\n')
    return folder / "s.toml"


@pytest.mark.parametrize("kind", ["obj", "gltf"])
def test_a_worker_that_cannot_see_the_client_folder_gets_every_file_the_scene_reads(tmp_path, kind):
    client = tmp_path / "client"
    scene = load_scene(write_scene(client, kind))
    expected = render(scene)
    files = Files()
    files.add_scene(scene)
    sent = pickle.dumps((scene, files))          # what Dask sends the worker
    shutil.rmtree(client)                        # the worker's machine has no such folder
    scene_there, files_there = pickle.loads(sent)
    with landing() as folder:
        image = render(files_there.localised(scene_there, folder))
    np.testing.assert_array_equal(image, expected)      # the same render, bit for bit


def test_too_many_workers_are_refused_in_one_line(capsys, monkeypatch):
    with pytest.raises(ExecutionError, match="at most"):
        check_workers(1000)
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.1")
    with pytest.raises(ExecutionError, match="memory limit"):
        check_workers(1)


@pytest.mark.parametrize("address", ["tls://", "ucx://1.2.3.4:8786", "inproc://x", "",
                                     "tcp://host:99999", "tcp://a b:1"])
def test_a_scheduler_address_dask_cannot_use_is_one_line(tmp_path, capsys, address):
    with pytest.raises(SystemExit) as exit_status:          # a usage mistake: argparse's exit
        run(capsys, "render", "--scheduler", address, "-o", tmp_path / "o.png")
    assert exit_status.value.code == 2 and "--scheduler" in one_error_line(capsys.readouterr().err)


@needs("distributed")
def test_a_server_that_is_not_dask_is_one_error():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]

    def answer():                                # a huge length prefix, then nothing
        for _ in range(4):
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.sendall(b"\xff" * 64)
            conn.close()

    threading.Thread(target=answer, daemon=True).start()
    with pytest.raises(ExecutionError, match="--scheduler"), executing(None, f"tcp://127.0.0.1:{port}"):
        pass
    server.close()


@needs("distributed", "cryptography")
def test_the_local_cluster_admits_only_this_run():
    with executing(1, None) as execution:
        address = execution.client.scheduler.address
        assert address.startswith("tls://")
        from distributed import Client

        with pytest.raises(Exception):         # noqa: B017 - no certificate: no connection
            Client(address, timeout="3s", set_as_default=False)
        assert execution.map(pow, [(2, 5)]) == [32]


@needs("distributed")
def test_a_tls_scheduler_without_tls_settings_is_one_line_at_once(tmp_path, monkeypatch):
    """Issue 36, item 18 (a traceback after 22.8 s before)."""
    import time

    import dask

    monkeypatch.setattr(dask, "config", dask.config)
    with dask.config.set({"distributed.comm.tls.ca-file": None,
                          "distributed.comm.tls.client.cert": None}):
        start = time.monotonic()
        with pytest.raises(ExecutionError, match="TLS needs Dask's TLS settings.*ca-file"), \
                executing(None, "tls://127.0.0.1:1"):
            pass
        assert time.monotonic() - start < 2.0          # decided before any connection


def _http_status(port: int, path: str) -> int:
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as response:
            return response.status
    except urllib.error.HTTPError as exc:
        return exc.code


@needs("distributed", "cryptography")
def test_the_local_cluster_serves_no_page_unless_the_dashboard_is_asked_for():
    """Issue 36, item 18: Dask's scheduler listens for HTTP whatever the dashboard; its JSON
    and info pages list the workers' addresses to anyone on the machine."""
    with executing(1, None) as execution:
        port = execution.client.scheduler_info()["services"]["dashboard"]
        for page in ("/json/identity.json", "/info/main/workers.html", "/status"):
            assert _http_status(port, page) == 404, page
    with executing(1, None, dashboard=True) as execution:
        port = execution.client.scheduler_info()["services"]["dashboard"]
        assert _http_status(port, "/json/identity.json") == 200


@needs("distributed", "cryptography")
def test_a_padded_image_is_not_read_whole_to_be_sent_to_a_worker(tmp_path):
    """Issue 36, item 6: a 64 x 48 PNG padded to 1.2 GiB (sparse) checked on one local
    worker, in a process capped at 2.5 GiB: the worker reads it where it lies (a
    MemoryError traceback from the serialiser before)."""
    import os
    import resource
    import subprocess
    import sys

    scene = tmp_path / "s.toml"
    scene.write_text('[image]\nwidth = 64\nheight = 48\n[[lights]]\n[[objects]]\nshape = "sphere"\n')
    image = tmp_path / "s.png"
    from refshade import save_image

    save_image(render(load_scene(scene)), image)
    with open(image, "r+b") as f:
        f.truncate(1200 << 20)
    (tmp_path / "m.toml").write_text('[[case]]\nscene = "s.toml"\nimage = "s.png"\n')
    cap = int(2.5 * 2**30)
    done = subprocess.run(
        [sys.executable, "-m", "refshade", "check", "--manifest", "m.toml", "--workers", "1"],
        cwd=tmp_path, capture_output=True, text=True, timeout=180,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (cap, cap)),
        env={**os.environ, "REFSHADE_MEMORY_LIMIT_GB": "0.5"})
    assert done.returncode == 0, done.stdout + done.stderr
    assert "MemoryError" not in done.stderr and "1 passed" in done.stdout
