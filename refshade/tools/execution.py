"""Where the tools' tasks run: in this process, on local worker processes, or on a Dask cluster.

``sweep``, ``report`` and ``check --manifest`` cut their work into tasks (one render,
one scene's page, one check) and hand them to :func:`executing`:

* no option: in this process, one task after the other;
* ``--workers N``: a :class:`distributed.LocalCluster` of N single-threaded worker
  processes on this machine, every port on 127.0.0.1, talking TLS with a certificate made
  for the run; no dashboard unless ``--dashboard`` asks for one (on a free port);
* ``--scheduler ADDRESS``: the same tasks on a cluster started with Dask's own
  ``dask scheduler`` and ``dask worker ADDRESS`` commands.

Results come back in submission order, whatever order the workers finish in, and the
client alone writes the output files, so a run gives the files a serial run gives
(timings aside). A task whose worker dies is run again by Dask's scheduler (up to its
``allowed-failures``). Progress follows the futures as they complete.

Tasks carry their input files. A scene's mesh files and a checked image travel as bytes
(:class:`Files`); a worker that sees the same file at the same path (one machine, or a
shared file system) reads it there, any other writes the bytes to a private folder and
reads them from it, so no shared file system is needed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from .._progress import report
from .._warnings import printable
from ..scene import Scene


class ExecutionError(RuntimeError):
    """No cluster to run on (cannot connect, Dask missing): a one-line message."""


# -- files that travel with a task --------------------------------------------------------

class Files:
    """Input files of a task, by their path on the client.

    A mesh file travels with every file it names (an OBJ's MTL libraries, a glTF's
    buffers: :func:`refshade.meshfiles.file_dependencies`), laid out as on the client
    relative to their common folder, so the reader finds them beside the copy.
    Only their paths are kept until the task is sent to another process: pickling reads
    the bytes (so a task run in this process reads nothing twice)."""

    def __init__(self) -> None:
        self.paths: list[str] = []
        self.together: dict[str, list[str]] = {}        # a file and the files it names
        self.contents: dict[str, bytes | None] = {}     # None: too large to send
        self.identity: dict[str, tuple[int, str]] = {}  # size and SHA-256, or size and time

    def __getstate__(self) -> dict[str, Any]:
        from .._memory import memory_limit_bytes
        from .._paths import InputRefused, read_bytes

        every = dict.fromkeys(p for path in self.paths for p in self.together[path])
        # a file travels as bytes up to what the readers read (an eighth of the memory
        # limit); a larger one as its identity only, read where it lies by a worker that
        # sees it (a PNG padded to a gigabyte is never read whole to be sent)
        limit = memory_limit_bytes() / 8
        contents: dict[str, bytes | None] = {}
        identity: dict[str, tuple[int, str]] = {}
        for p in every:
            info = os.stat(p)
            if info.st_size <= limit:
                try:
                    data = read_bytes(Path(p), limit, "file sent to a worker")
                except InputRefused as exc:
                    raise ExecutionError(f"{p}: {exc}") from None
                contents[p], identity[p] = data, (len(data), hashlib.sha256(data).hexdigest())
            else:
                contents[p], identity[p] = None, (info.st_size, f"time {info.st_mtime_ns}")
        return {"paths": self.paths, "together": self.together, "contents": contents,
                "identity": identity}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.paths, self.together, self.contents = state["paths"], state["together"], state["contents"]
        self.identity = state.get("identity", {})

    def _seen_here(self, p: str) -> bool:
        """Whether this process sees the client's file ``p`` at the same path: the same size
        and digest (read in pieces), or for a file too large to send, the same size and time."""
        size, digest = self.identity.get(p, (-1, ""))
        try:
            info = os.stat(p)
            if info.st_size != size:
                return False
            if digest.startswith("time "):
                return digest == f"time {info.st_mtime_ns}"
            hasher = hashlib.sha256()
            with open(p, "rb") as f:
                for piece in iter(lambda: f.read(1 << 20), b""):
                    hasher.update(piece)
            return hasher.hexdigest() == digest
        except OSError:
            return False

    def __bool__(self) -> bool:
        return bool(self.paths)

    def add(self, path: Path, named: Sequence[Path] = ()) -> Path:
        if str(path) not in self.paths:
            self.paths.append(str(path))
            self.together[str(path)] = [str(path), *(str(p) for p in named)]
        return path

    def add_scene(self, scene: Scene) -> Scene:
        from ..meshfiles import file_dependencies

        for obj in scene.objects:
            root = obj.params.get("_root")
            for value in obj.params.values():
                if isinstance(value, Path):
                    self.add(value, file_dependencies(value, Path(root) if root else None))
        return scene

    def _copies(self, path: Path, folder: Callable[[], Path]) -> tuple[Path, Path | None]:
        """Where this process reads ``path`` and the folder its copies share (None: the
        files themselves, when this process sees them with the same bytes)."""
        group = self.together.get(str(path), [str(path)])
        if any(p not in self.contents for p in group):
            return path, None
        if all(self._seen_here(p) for p in group):
            return path, None
        unsent = [p for p in group if self.contents[p] is None]
        if unsent:
            raise ExecutionError(f"{unsent[0]}: {self.identity[unsent[0]][0]:,} bytes, too large "
                                 "to send to a worker that does not see it (over an eighth of "
                                 "REFSHADE_MEMORY_LIMIT_GB): put it on a file system the "
                                 "workers share")
        common = Path(os.path.commonpath([str(Path(p).parent) for p in group]))
        top = folder() / hashlib.sha256(str(path).encode()).hexdigest()[:16]
        for p in group:
            copy = top / Path(p).relative_to(common)
            copy.parent.mkdir(parents=True, exist_ok=True)
            data = self.contents[p]
            assert data is not None
            copy.write_bytes(data)
        return top / path.relative_to(common), top

    def local(self, path: Path, folder: Callable[[], Path]) -> Path:
        """Where this process reads ``path``: the path itself if it holds the same bytes,
        else a copy written under ``folder()`` with the same file name (and the files it
        names beside it)."""
        return self._copies(path, folder)[0]

    def localised(self, scene: Scene, folder: Callable[[], Path]) -> Scene:
        """The scene with each mesh file path replaced by where this process reads it."""
        objects = []
        for obj in scene.objects:
            params = dict(obj.params)
            for key, value in obj.params.items():
                if isinstance(value, Path):
                    params[key], top = self._copies(value, folder)
                    if top is not None and params.get("_root"):
                        params["_root"] = str(top.resolve())   # the copies' folder is the scene's here
            objects.append(obj if params == obj.params else dataclasses.replace(obj, params=params))
        return dataclasses.replace(scene, objects=tuple(objects))


@contextlib.contextmanager
def landing() -> Iterator[Callable[[], Path]]:
    """A private folder for copies of a task's files, made only if one is needed."""
    made: list[tempfile.TemporaryDirectory[str]] = []

    def folder() -> Path:
        if not made:
            made.append(tempfile.TemporaryDirectory(prefix="refshade-task-"))
        return Path(made[0].name)

    try:
        yield folder
    finally:
        for tmp in made:
            tmp.cleanup()


# -- executions ---------------------------------------------------------------------------

OnResult = Callable[[int, Any], None] | None


class Execution:
    """Runs ``fn(*task)`` for each task; results in submission order. This one: in process.

    ``on_result(i, result)`` is called for each task in submission order, as soon as it and
    every task before it are done (to print a line per task while the others run)."""

    workers = 1
    where = "this process"

    def map(self, fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]],
            on_result: OnResult = None) -> list[Any]:
        results = []
        for i, task in enumerate(tasks):
            results.append(fn(*task))
            if on_result is not None:
                on_result(i, results[-1])
            report((i + 1) / len(tasks))
        return results


def _run_task(fn: Callable[..., Any], *args: Any) -> Any:
    """A task as a worker runs it: the allocator tuned once per process
    (:func:`refshade._heap.keep_freed_memory`), the compiled kernels on the worker's own
    threads (:func:`share_cores`), then ``fn``."""
    from .._heap import keep_freed_memory

    keep_freed_memory()
    try:
        from distributed import get_worker

        share_cores(int(get_worker().state.nthreads))
    except (ImportError, ValueError, AttributeError):     # not in a Dask worker
        pass
    return fn(*args)


def share_cores(threads: int) -> None:
    """Run this process's numba kernels on ``threads`` threads (a worker's own: one for
    ``--workers N``), not on every core: the workers are the parallelism. N workers each
    starting a kernel thread per core oversubscribe the cores, and OpenMP's spinning
    threads then made a 2-worker sweep on 2 cores 2.5x slower than one process
    (measured, bench/cluster.py); :mod:`refshade.engines.threads` keeps the count."""
    from ..engines import threads as kernel_threads

    kernel_threads.share_cores(threads)


class DaskExecution(Execution):
    """Tasks on a ``distributed.Client``: submitted at once, gathered in order."""

    def __init__(self, client: Any, where: str):
        self.client, self.where = client, where
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))

    def map(self, fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]],
            on_result: OnResult = None) -> list[Any]:
        from distributed import as_completed

        if not tasks:
            return []
        # input files go to the workers once, not once per task
        shipped: dict[int, Any] = {}

        def ship(arg: Any) -> Any:
            if not isinstance(arg, Files) or not arg:
                return arg
            if id(arg) not in shipped:
                [shipped[id(arg)]] = self.client.scatter([arg], broadcast=True)
            return shipped[id(arg)]

        # pure=False: equal tasks are still separate renders (a sweep times each one)
        futures = [self.client.submit(_run_task, fn, *map(ship, task), pure=False)
                   for task in tasks]
        given = 0
        for done, _ in enumerate(as_completed(futures, loop=self.client.loop), start=1):
            report(done / len(futures))
            while on_result is not None and given < len(futures) and futures[given].done():
                on_result(given, futures[given].result())
                given += 1
        return self.client.gather(futures)


@contextlib.contextmanager
def executing(workers: int | None = None, scheduler: str | None = None, *,
              dashboard: bool = False) -> Iterator[Execution]:
    """The execution the options ask for (see the module docstring); stops what it started.
    ``dashboard``: the local cluster serves Dask's dashboard on 127.0.0.1 (off by default)."""
    if workers is None and scheduler is None:
        yield Execution()
        return
    if workers is not None:
        check_workers(workers)
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)
    try:
        import distributed
    except ImportError:
        raise ExecutionError("--workers and --scheduler need Dask (pip install "
                             "'refshade[cluster]', or run ./setup.sh)") from None
    if scheduler is not None:
        security = _scheduler_security(scheduler, distributed)
        try:
            client = distributed.Client(scheduler, timeout="10s", set_as_default=False,
                                        security=security)
        except Exception as exc:  # noqa: BLE001 - a server that is not Dask's fails in any way
            raise ExecutionError(f"--scheduler: cannot reach a Dask scheduler at {printable(scheduler)} "
                                 f"({type(exc).__name__}: {printable(str(exc), 200)})") from None
        with client:
            yield DaskExecution(client, f"the Dask scheduler at {scheduler}")
        return
    import dask.config as dask_config

    security = _private_security()
    # Dask's scheduler serves HTTP whatever the dashboard: without one asked for, it serves
    # no route (its JSON and info pages list the workers' addresses), on a free port
    quiet: dict[str, Any] = {} if dashboard else {"distributed.scheduler.http.routes": [],
                                  "distributed.worker.http.routes": []}
    # one thread per worker process: the tasks are NumPy-heavy, one per core
    with dask_config.set(quiet), \
            distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  scheduler_kwargs={"dashboard": dashboard},
                                  silence_logs=50, security=security,
                                  protocol="tls://" if security else None) as cluster, \
            distributed.Client(cluster, set_as_default=False, security=security) as client:
        yield DaskExecution(client, f"{workers} local worker processes")


BYTES_PER_WORKER = 256 << 20
"""A worker process before any task: Python, NumPy, Dask's worker and refshade imported
(about 180 MB resident here), rounded up."""


def check_workers(workers: int) -> None:
    """Refuse more local workers than cores, or than the memory limit holds."""
    from .._memory import LIMIT_VARIABLE, human_bytes, memory_limit_bytes
    from ..engines.threads import usable_cores

    cores = usable_cores()
    if workers > cores:
        raise ExecutionError(f"--workers: at most {cores} on this machine (one per core), got {workers}")
    limit = memory_limit_bytes()
    if workers * BYTES_PER_WORKER > limit:
        raise ExecutionError(f"--workers: {workers} workers need about "
                             f"{human_bytes(workers * BYTES_PER_WORKER)}, over the memory limit of "
                             f"{human_bytes(limit)} (set {LIMIT_VARIABLE} to change it)")


SCHEDULER_SCHEMES = ("tcp", "tls")


def check_scheduler(address: str) -> str:
    """A scheduler address Dask's TCP or TLS comm can reach: ``[tcp|tls://]host:port``.
    TLS takes its certificates from Dask's configuration (``distributed.comm.tls``)."""
    import re

    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    match = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(\d{1,5})", rest)
    if scheme not in SCHEDULER_SCHEMES or match is None or not 0 < int(match.group(2)) < 65536:
        raise ExecutionError(f"--scheduler: expected tcp://HOST:PORT or tls://HOST:PORT, got "
                             f"'{printable(address, 80)}'")
    return f"{scheme}://{rest}"


TLS_SETTINGS = ("distributed.comm.tls.ca-file", "distributed.comm.tls.client.cert")


def _scheduler_security(scheduler: str, distributed: Any) -> Any:
    """Dask's configured security for ``scheduler``; for a ``tls://`` address without TLS
    settings, an :class:`ExecutionError` at once (Dask would try for seconds, then fail in a
    traceback)."""
    import dask

    security = distributed.security.Security()
    if scheduler.startswith("tls://"):
        missing = [key for key in TLS_SETTINGS if not dask.config.get(key, None)]
        if missing:
            raise ExecutionError(
                f"--scheduler {printable(scheduler, 80)}: TLS needs Dask's TLS settings, and "
                f"{', '.join(missing)} {'is' if len(missing) == 1 else 'are'} not set (in "
                "~/.config/dask/*.yaml, or DASK_DISTRIBUTED__COMM__TLS__CA_FILE and "
                "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT; docs/cluster.md)")
    return security


def _private_security() -> Any:
    """TLS with a certificate made for this run (``Security.temporary()``), so that nothing
    else on the machine can connect to the local cluster and run code in its workers;
    None where the ``cryptography`` package is missing (then plain TCP on 127.0.0.1)."""
    try:
        from distributed.security import Security

        return Security.temporary()
    except ImportError:
        return None


# -- a large render in tiles ----------------------------------------------------------------

def tile_task(scene: Scene, rows: range, aovs: bool, files: Files) -> Any:
    """Sample rows ``rows`` (whole pixel rows) of the exact method, box-filtered to pixels,
    where the execution puts them: only the tile's samples are ever in memory."""
    from .._pipeline import Sampled

    with landing() as folder:
        return Sampled(files.localised(scene, folder), keep=False, rows=rows).shade(aovs=aovs)


def whole_task(scene: Scene, aovs: bool, files: Files) -> Any:
    """A render in one piece (the rasterising methods have no tiles), where the execution puts it."""
    from .._pipeline import render_detailed

    with landing() as folder:
        return render_detailed(files.localised(scene, folder), margins=False, aovs=aovs)


def render_tiled(scene: Scene, execution: Execution, *, aovs: bool = False,
                 tile_rows: int | None = None) -> Any:
    """``render_detailed(scene, margins=False, aovs=aovs)`` with the work spread by ``execution``.

    The exact method is cut into tiles of whole pixel rows (``tile_rows`` sample rows, by
    default as many as :data:`refshade._pipeline.RAYS_PER_BAND` rays), each traced and
    box-filtered where the execution puts it, so that no process holds more than a tile's
    samples (a 4K render at 8 x 8 samples, refused in one process by the memory limit,
    runs in tiles); the image is the one-process image, since each row is traced and lit
    alone either way. The rasterising methods resolve depth over the whole frame and run
    as one task.
    """
    import numpy as np

    from .._limits import check_memory
    from .._pipeline import RAYS_PER_BAND, Rendered

    files = Files()
    files.add_scene(scene)
    if scene.shading.method != "exact":
        [rendered] = execution.map(whole_task, [(scene, aovs, files)])
        return rendered
    ss = scene.shading.supersample
    width, height = scene.image.width * ss, scene.image.height * ss
    step = tile_rows or RAYS_PER_BAND // width
    step = max(ss, step // ss * ss)                # whole pixel rows: the box filter's blocks
    check_memory(scene, samples_at_once=step * width)  # a tile at a time, and the whole image
    tasks = [(scene, range(start, min(start + step, height)), aovs, files)
             for start in range(0, height, step)]
    tiles = execution.map(tile_task, tasks)

    def joined(name: str) -> Any:
        parts = [getattr(t, name) for t in tiles]
        return None if parts[0] is None else np.concatenate(parts)

    return Rendered(joined("image"), joined("coverage"), joined("edge_margin"), joined("depth"),
                    joined("normal"))
