"""A sweep on two local Dask worker processes against the same sweep in one process.

    .venv/bin/python bench/cluster.py        # prints the table, writes reports/cluster-bench.txt

Measured in one run on this machine: the serial sweep, the same sweep on a
``LocalCluster`` of 2 single-threaded worker processes (the cluster's start-up timed
apart), the speed-up, and the overhead of one task (a trivial task's round trip through
the scheduler, against a call in process). Two ceilings put the speed-up in context: the
same render tasks on two plain processes without Dask (``concurrent.futures``), and a
compute-bound pure-Python task, serial against the 2 Dask workers. Not a unit test: the
numbers belong to the machine.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from refshade._files import atomic_write  # noqa: E402
from refshade.tools import sweep  # noqa: E402
from refshade.tools.execution import Execution, executing  # noqa: E402

OPTIONS = {"levels": (1, 2, 4, 8), "supersamples": (1, 2, 4), "reference_supersample": 8,
           "repeats": 3, "progress": False}
"""``refshade sweep``'s own settings, one tessellation level fewer (the finest doubles the time)."""
TRIVIAL_TASKS = 400
ROUNDS = int(os.environ.get("REFSHADE_BENCH_ROUNDS", "3"))
"""Serial and distributed sweeps alternate this many times: this machine's timings drift
by tens of per cent from one minute to the next, so the speed-up is the median of the
rounds' ratios."""


def noop(x: int) -> int:
    return x


def burn(n: int) -> int:
    """Pure Python arithmetic: compute-bound, no memory traffic."""
    total = 0
    for i in range(n):
        total += i * i
    return total


def render_tasks(cases):
    """The sweep's render tasks, as :func:`refshade.tools.sweep._sweep` makes them."""
    from refshade.tools.execution import Files

    jobs = [(c, m, k, ss) for c in cases for m in sweep.METHODS
            for k in ((0,) if m == "exact" else OPTIONS["levels"]) for ss in OPTIONS["supersamples"]]
    return ([(c.scene, "exact", OPTIONS["reference_supersample"], 0, Files()) for c in cases]
            + [(sweep._with_params(c.scene, **c.refine(k)) if k else c.scene, m, ss,
                OPTIONS["repeats"], Files()) for c, m, k, ss in jobs])


def plain_processes(tasks) -> float:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawned, not forked: a fork of a process whose numba kernels ran OpenMP threads aborts
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(noop, range(4)))                                 # started and warm
        return seconds(lambda: list(pool.map(_render, tasks, chunksize=4)))


def _render(task):
    from refshade.tools.execution import share_cores

    share_cores(1)              # one kernel thread per process, as a Dask worker of one thread
    return sweep.render_task(*task)[1]


def seconds(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    import statistics

    cases = sweep.default_cases()
    sweep.run_sweep(cases[:1], **{**OPTIONS, "levels": (1,)})          # warm imports
    inline = seconds(lambda: Execution().map(noop, [(i,) for i in range(TRIVIAL_TASKS)]))
    pool = plain_processes(render_tasks(cases))
    burns = [(3_000_000,)] * 8
    burn_serial = seconds(lambda: Execution().map(burn, burns))
    start = time.perf_counter()
    rounds = []
    with executing(workers=2) as execution:
        startup = time.perf_counter() - start
        execution.map(noop, [(i,) for i in range(20)])                  # warm the workers
        for _ in range(ROUNDS):
            serial = seconds(lambda: sweep.run_sweep(cases, **OPTIONS))
            spread = seconds(lambda: sweep.run_sweep(cases, execution=execution, **OPTIONS))
            rounds.append((serial, spread))
        trivial = seconds(lambda: execution.map(noop, [(i,) for i in range(TRIVIAL_TASKS)]))
        burn_spread = seconds(lambda: execution.map(burn, burns))
    serial, spread = (statistics.median(r[i] for r in rounds) for i in (0, 1))
    speedup = statistics.median(a / b for a, b in rounds)
    tasks = len(cases) * (1 + len(OPTIONS["supersamples"]) * (3 * len(OPTIONS["levels"]) + 1))
    lines = [
        f"refshade sweep, {len(cases)} cases x 4 methods x levels {OPTIONS['levels']} x "
        f"supersamples {OPTIONS['supersamples']}, repeats {OPTIONS['repeats']} ({tasks} render "
        f"tasks), {os.cpu_count()} cores; medians of {ROUNDS} alternating rounds",
        f"{'one process':<34} {serial:8.2f} s",
        f"{'2 local Dask workers':<34} {spread:8.2f} s   speed-up {speedup:.2f}x "
        f"(rounds: {', '.join(f'{a / b:.2f}x' for a, b in rounds)})",
        f"{'  cluster start-up (not included)':<34} {startup:8.2f} s",
        f"overhead per task: {1e3 * (trivial - inline) / TRIVIAL_TASKS:.2f} ms "
        f"({TRIVIAL_TASKS} trivial tasks through the scheduler against calls in process)",
        "ceilings:",
        f"{'  the renders on 2 plain processes':<34} {pool:8.2f} s   against the first serial "
        f"round {rounds[0][0] / pool:.2f}x (no Dask: what two processes of renders get "
        "from these cores)",
        f"{'  pure-Python tasks, 2 Dask workers':<34} {burn_spread:8.2f} s   speed-up "
        f"{burn_serial / burn_spread:.2f}x (compute-bound: what the execution layer gets)",
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    with atomic_write(ROOT / "reports" / "cluster-bench.txt", "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
