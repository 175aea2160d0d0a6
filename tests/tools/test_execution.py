"""sweep, report and check --manifest on a real Dask cluster: two worker processes here.

Every cluster listens on 127.0.0.1 only (its dashboard on a free port there) and is closed
by its test.
Outputs are compared with a serial run's; timings, which depend on what else the cores
were doing, are the only thing left out.
"""

import contextlib
import json
import os
import re
import signal
import threading

import numpy as np
import pytest

import refshade
from refshade._progress import listening
from refshade.image import save_image
from refshade.tools import batch as batches
from refshade.tools import sweep
from refshade.tools.execution import DaskExecution, Execution, Files, landing

from helpers import needs, run, small_scene

pytestmark = needs("distributed", "scipy")

QUICK = {"levels": (1, 3), "supersamples": (1, 2), "reference_supersample": 3, "repeats": 1,
         "progress": False}


@pytest.fixture(scope="module")
def cluster():
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=50) as local, \
            distributed.Client(local, set_as_default=False) as client:
        yield local, client


def without_times(rows):
    return [{k: v for k, v in vars(r).items() if k != "seconds"} for r in rows]


def test_a_sweep_on_two_workers_gives_the_serial_rows(cluster):
    _, client = cluster
    cases = sweep.default_cases(64, 48)[:3]
    serial = sweep.run_sweep(cases, **QUICK)
    distributed_rows = sweep.run_sweep(cases, execution=DaskExecution(client, "test"), **QUICK)
    assert without_times(distributed_rows) == without_times(serial)   # same floats, same order
    assert all(r.seconds > 0 for r in distributed_rows)


def kernel_threads() -> int:
    from refshade.engines import lifecycle, threads

    with lifecycle.using("jit"):       # numba's build: its thread pool's count too
        import numba

        import refshade

        refshade.render({"image": {"width": 16, "height": 12}, "lights": [{}],
                         "objects": [{"shape": "sphere"}]}, engine="numba")
        assert numba.get_num_threads() == threads.kernel_threads()
    return threads.kernel_threads()     # the ahead-of-time build's threads per kernel


@needs("numba")
def test_a_single_threaded_worker_runs_its_kernels_on_one_thread(cluster):
    """Two workers on two cores: each worker's compiled kernels on its one thread, not one
    per core (which oversubscribed the cores)."""
    _, client = cluster
    assert DaskExecution(client, "test").map(kernel_threads, [()] * 4) == [1] * 4


def test_a_killed_worker_s_tasks_run_again_and_the_sweep_is_complete(cluster, monkeypatch):
    local, client = cluster
    # no progress bar of its own, so that the sweep's progress reaches the listener below
    monkeypatch.setattr(sweep, "Progress", lambda *a, **k: contextlib.nullcontext())
    cases = sweep.default_cases(64, 48)[:2]
    serial = sweep.run_sweep(cases, **QUICK)
    victim = next(iter(client.run(os.getpid).values()))
    killed = threading.Event()

    def kill_once(done):                      # a worker dies a third of the way through
        if done > 0.3 and not killed.is_set():
            killed.set()
            os.kill(victim, signal.SIGKILL)

    with listening(kill_once):
        rows = sweep.run_sweep(cases, execution=DaskExecution(client, "test"), **QUICK)
    assert killed.is_set()
    assert without_times(rows) == without_times(serial)
    client.wait_for_workers(2, timeout=60)    # the nanny restarted it for the next test


def test_a_batch_check_on_two_workers_gives_the_serial_results(cluster, tmp_path):
    _, client = cluster
    scene = small_scene(tmp_path)
    image = refshade.render(scene)
    cases = []
    for i, picture in enumerate([image, image * 0.8, image, np.clip(image + 0.05, 0, 1)]):
        save_image(picture, tmp_path / f"c{i}.png")
        cases.append(f'[[case]]\nscene = "small.toml"\nimage = "c{i}.png"\n')
    (tmp_path / "m.toml").write_text("\n".join(cases))

    def checked(execution):
        batch = batches.read_manifest(tmp_path / "m.toml", {})
        lines = []
        batches.run_batch(batch, execution=execution,
                          on_case=lambda c: lines.append(batches.case_line(c)))
        report = batches.as_json(batch)
        for case in report["cases"]:
            case.pop("seconds")
        report.pop("seconds")
        return lines, report

    assert checked(DaskExecution(client, "test")) == checked(Execution())


@needs("jinja2", "matplotlib")
def test_a_report_on_two_workers_writes_the_serial_files(cluster, tmp_path):
    from refshade.tools import report

    _, client = cluster
    scenes = [refshade.builtin_scene_path("die-matte"), small_scene(tmp_path)]
    mine = tmp_path / "mine"
    mine.mkdir()
    save_image(refshade.render(scenes[1]) * 0.9, mine / "small.png")
    options = {"progress": False, "images": mine, "peers": False, "max_width": 96}
    serial = report.build_report(scenes, tmp_path / "serial", **options)
    spread = report.build_report(scenes, tmp_path / "spread", execution=DaskExecution(client, "t"),
                                 **options)
    names = sorted(p.name for p in serial.parent.iterdir())
    assert names == sorted(p.name for p in spread.parent.iterdir())
    for name in names:
        a, b = (serial.parent / name).read_bytes(), (spread.parent / name).read_bytes()
        if name.endswith(".html"):              # run times differ: every "1.234 s" left out
            a, b = (re.sub(rb"\d+\.\d{3}", b"T", x) for x in (a, b))
        if name == ".refshade-output.json":     # the hashes of the HTML pages differ with them
            a, b = (sorted(json.loads(x)["files"]) for x in (a, b))
        assert a == b, name


def test_the_command_line_runs_a_manifest_on_local_workers(tmp_path, capsys):
    scene = small_scene(tmp_path)
    save_image(refshade.render(scene), tmp_path / "a.png")
    (tmp_path / "m.toml").write_text('[[case]]\nscene = "small.toml"\nimage = "a.png"\n')
    rc, out, _ = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--workers", "2")
    assert rc == 0 and "1 cases: 1 passed" in out


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    scene = small_scene(tmp_path)
    save_image(refshade.render(scene), tmp_path / "a.png")
    (tmp_path / "m.toml").write_text('[[case]]\nscene = "small.toml"\nimage = "a.png"\n')
    rc, _, err = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--scheduler",
                     "tcp://127.0.0.1:9")
    assert rc == 2 and err.startswith("refshade: error: --scheduler: cannot reach") \
        and len(err.strip().splitlines()) == 1


def test_files_travel_with_a_task_when_the_worker_cannot_see_them(tmp_path):
    import pickle

    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    files = Files()
    files.add(mesh)
    shipped = pickle.loads(pickle.dumps(files))     # what a worker receives
    mesh.unlink()                                   # a worker on another machine
    with landing() as folder:
        here = shipped.local(mesh, folder)
        assert here != mesh and here.name == "tri.obj" and here.read_bytes().startswith(b"v 0")
    assert not here.exists()                        # the copy goes with the task


def test_local_workers_listen_on_the_loopback_only():
    from refshade.tools.execution import executing

    with executing(workers=2) as execution:
        info = execution.client.scheduler_info()
        addresses = [info["address"], *info["workers"]]
        link = execution.client.dashboard_link
        assert execution.map(pow, [(2, 3), (3, 2)]) == [8, 9]
    loopback = ("tcp://127.0.0.1:", "tls://127.0.0.1:")
    assert len(addresses) == 3 and all(a.startswith(loopback) for a in addresses)
    assert link.startswith("http://127.0.0.1:") and ":8787" not in link


@pytest.mark.slow
def test_the_documented_dask_commands_run_a_batch_check(tmp_path, capsys):
    """docs/cluster.md: ``dask scheduler`` and ``dask worker`` as documented
    (loopback only, dashboards on free ports), then ``refshade check --scheduler``."""
    import shutil
    import subprocess
    import sys
    import time
    from pathlib import Path

    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    scheduler_file = tmp_path / "scheduler.json"
    started = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                 "--dashboard-address", "127.0.0.1:0",
                                 "--scheduler-file", str(scheduler_file)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        started.append(subprocess.Popen([dask, "worker", address, "--host", "127.0.0.1",
                                         "--nworkers", "2", "--nthreads", "1",
                                         "--dashboard-address", "127.0.0.1:0"],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        import distributed

        with distributed.Client(address, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=60)
        scene = small_scene(tmp_path)
        save_image(refshade.render(scene), tmp_path / "a.png")
        save_image(refshade.render(scene) * 0.5, tmp_path / "b.png")
        (tmp_path / "m.toml").write_text('[[case]]\nscene = "small.toml"\nimage = "a.png"\n'
                                         '[[case]]\nscene = "small.toml"\nimage = "b.png"\n')
        rc, out, _ = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--scheduler", address)
        assert rc == 1 and "2 cases: 1 passed, 1 failed" in out
    finally:
        for process in reversed(started):
            process.terminate()
        for process in started:
            process.wait(timeout=30)


@pytest.mark.parametrize("supersample", [1, 2])
def test_an_exact_render_in_tiles_is_the_one_process_image(cluster, supersample):
    from refshade._pipeline import render_detailed
    from refshade.tools.execution import render_tiled

    _, client = cluster
    scene = refshade.scene_from_dict({
        "image": {"width": 60, "height": 45}, "shading": {"method": "exact",
                                                          "supersample": supersample},
        "lights": [{"position": [1, 2, 3, 1]}], "objects": [{"shape": "die"}]})
    whole = render_detailed(scene, margins=False, aovs=True)
    # tiles of 6 sample rows: 8 to 15 tasks, the last one short
    tiled = render_tiled(scene, DaskExecution(client, "test"), aovs=True, tile_rows=6)
    for name in ("image", "coverage", "depth", "normal"):
        assert np.array_equal(getattr(tiled, name), getattr(whole, name)), name


def test_render_on_workers_writes_the_same_png(tmp_path, capsys):
    scene = small_scene(tmp_path)
    rc, _, _ = run(capsys, "render", scene, "--method", "exact", "-o", tmp_path / "a.png", "-q")
    rc2, _, _ = run(capsys, "render", scene, "--method", "exact", "-o", tmp_path / "b.png", "-q",
                    "--workers", "2")
    assert rc == rc2 == 0
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
