"""How many threads the compiled engine's kernels run on, chosen per render.

In order: ``REFSHADE_THREADS`` (a positive integer, at most numba's thread count
``NUMBA_NUM_THREADS``; anything else is an error naming it); a count fixed by the process's role
(:func:`share_cores`: a Dask worker runs its kernels on its own threads); one thread in a
pytest-xdist worker (``PYTEST_XDIST_WORKER``: the workers are the parallelism); otherwise
the usable cores (the affinity mask) less the other threads runnable right now (the
kernel's count of runnable tasks, ``/proc/loadavg``, read in microseconds), at least one.
A busy neighbour on every core then gets one kernel thread beside it rather than two that
wait on each other (OpenMP's threads also wait passively: ``OMP_WAIT_POLICY=PASSIVE``,
:mod:`refshade.engines.numba_engine`).
"""

from __future__ import annotations

import os

VARIABLE = "REFSHADE_THREADS"
_fixed: int | None = None


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask; ``os.cpu_count()`` elsewhere)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _runnable_elsewhere() -> int:
    """Threads runnable on this machine now besides the caller (0 where unknown)."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            running = int(f.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return 0
    return max(0, running - 1)


def kernel_threads() -> int:
    """The thread count for this render's kernels (see the module docstring)."""
    given = os.environ.get(VARIABLE, "").strip()
    if given:
        from .._checks import SceneError

        if not (given.isdigit() and int(given) >= 1):
            raise SceneError(VARIABLE, "", f"must be a positive whole number of threads, got {given!r}")
        return int(given)
    if _fixed is not None:
        return _fixed
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return 1
    cores = usable_cores()
    return max(1, cores - min(_runnable_elsewhere(), cores - 1))


def share_cores(threads: int) -> None:
    """Fix this process's kernel threads at ``threads`` (a Dask worker's own: one for
    ``--workers N``): N workers each starting a kernel thread per core oversubscribe the
    cores (a 2-worker sweep on 2 cores ran 2.5x slower than one process, bench/cluster.py)."""
    global _fixed
    _fixed = max(1, int(threads))
