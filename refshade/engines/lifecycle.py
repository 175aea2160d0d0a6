"""The compiled engine's life in a process: started once, by a tool or by a library user's
second render, warmed on request; the NumPy engine needs none.

The pipeline registers how to warm it (:func:`warm_with`: rendering a tiny scene with every
method loads each kernel from numba's cache), so that this module imports nothing above
the engines.
"""

from __future__ import annotations

import importlib.util
import threading
from collections.abc import Callable

_started = threading.Event()        # the compiled engine is loaded (warmed, or loading kernels as called)
_start_lock = threading.Lock()      # one start at a time (tools' threads)
_warm: list[Callable[[], object]] = []
_auto_start = True
_auto_renders = 0


def numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def warm_with(warm: Callable[[], object]) -> None:
    """How :func:`start_compiled_engine` warms the kernels (the pipeline's tiny renders)."""
    _warm[:] = [warm]


def started() -> bool:
    """Whether the compiled engine is started in this process."""
    return _started.is_set()


def start_compiled_engine(*, warm: bool = True) -> bool:
    """Start the compiled engine now (where numba is installed), so that every later
    ``engine = "auto"`` render in this process uses it: for tools that render many times
    (checks, sweeps, reports, batch checks). With ``warm``, its kernels are loaded from the
    cache here, once per process (:func:`refshade._pipeline.compile_engine`, about 1 s), so
    that the first render a tool times is not charged for them; without, each kernel loads
    when first called (a process that renders one scene loads only its kernels). Returns
    whether it started."""
    if not numba_installed():
        return False
    with _start_lock:
        if not _started.is_set():
            from . import numba_engine

            numba_engine.without_blas_probe()
            if warm:
                for warming in _warm:
                    warming()
            _started.set()
    return True


def auto_start(enabled: bool) -> None:
    """Whether a process's second ``auto`` render starts the compiled engine
    (:func:`count_render`): off where a process renders once (``refshade render``) and in
    the test suite (a test's engine is its scene's or its fixture's)."""
    global _auto_start
    _auto_start = enabled


def count_render(left_to_refshade: bool) -> None:
    """A library user's first small ``auto`` render runs in NumPy (starting numba would
    cost more than it); the second starts the compiled engine (about a second, each kernel
    loaded when first called), and every later one is compiled. Starting it in a thread
    beside the renders was measured slower: on two cores its imports held the GIL and the
    NumPy renders meanwhile ran 5x slower (``bench/check_speed.py``). ``left_to_refshade``:
    the render's engine is ``auto`` in float64."""
    global _auto_renders
    if not _auto_start or _started.is_set() or not left_to_refshade:
        return
    _auto_renders += 1
    if _auto_renders >= 2:
        start_compiled_engine(warm=False)
