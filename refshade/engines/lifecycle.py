"""The compiled engine's life in a process: which build of its kernels runs, started
once, by a tool or by a library user's render; the NumPy engine needs none.

Two builds of the same kernels (:mod:`refshade.engines.numba_kernels`) give the same bits:
- ``"ahead"``: compiled ahead of time by ``./setup.sh`` (:mod:`refshade.engines.ahead`);
  starting it loads an extension module in about a millisecond, and numba is not imported.
  Each kernel call runs on one thread; the engine splits a band over its threads
  (:mod:`refshade.engines.numba_engine`). Chosen wherever it is built for the current sources.
- ``"jit"``: numba's just-in-time build, whose kernels spread over numba's threads; starting
  it imports numba and loads the cached kernels (about a second). Where the other is not
  built, or where ``REFSHADE_KERNELS=jit`` asks for it.

The pipeline registers how to warm the just-in-time build (:func:`warm_with`: rendering a
tiny scene with every method loads each kernel from numba's cache), so that this module
imports nothing above the engines.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace

VARIABLE = "REFSHADE_KERNELS"
FORMS = ("ahead", "jit")

_started = threading.Event()        # the compiled engine is loaded (warmed, or loading kernels as called)
_start_lock = threading.RLock()     # one start at a time (tools' threads); the warm-up re-enters
_warm: list[Callable[[], object]] = []
_auto_start = True
_auto_renders = 0
_kernels: SimpleNamespace | None = None
_form: str | None = None
_ahead_built: bool | None = None


def numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def warm_with(warm: Callable[[], object]) -> None:
    """How :func:`start_compiled_engine` warms the kernels (the pipeline's tiny renders)."""
    _warm[:] = [warm]


def wanted_form() -> str | None:
    """``REFSHADE_KERNELS`` (``ahead`` or ``jit``; anything else is an error naming it), or
    None: the ahead-of-time build where it is built."""
    given = os.environ.get(VARIABLE, "").strip()
    if not given:
        return None
    if given not in FORMS:
        from .._checks import SceneError

        raise SceneError(VARIABLE, "", f"must be one of {', '.join(FORMS)}, got {given!r}")
    return given


def ahead_built() -> bool:
    """Whether the ahead-of-time kernels are built for the current sources (checked once per
    process) and not declined by ``REFSHADE_KERNELS=jit``; an error naming the variable where
    ``REFSHADE_KERNELS=ahead`` asks for them and they are not built."""
    global _ahead_built
    wanted = wanted_form()
    if wanted == "jit":
        return False
    if _ahead_built is None:
        from . import ahead

        _ahead_built = ahead.module_path().is_file()
    if wanted == "ahead" and not _ahead_built:
        from .._checks import SceneError

        raise SceneError(VARIABLE, "", "the ahead-of-time kernels are not built for these "
                         "sources: run ./setup.sh, or leave REFSHADE_KERNELS unset")
    return _ahead_built


def compiled_available() -> bool:
    """Whether this process can run the compiled engine (either build)."""
    return ahead_built() or numba_installed()


def form() -> str | None:
    """The started build (``"ahead"`` or ``"jit"``), None before the start."""
    return _form


def kernels() -> SimpleNamespace:
    """The started build's kernels by name, starting the engine (unwarmed) if it is not."""
    if _kernels is None and not start_compiled_engine(warm=False):
        raise RuntimeError("the compiled engine needs numba: pip install 'refshade[fast]'")
    assert _kernels is not None
    return _kernels


class _BlasProbe:
    """numba's ``_HAVE_BLAS`` answered when numba code first asks (``if not _HAVE_BLAS``, in
    its ``np.dot``/``np.vdot`` typing), by numba's own probe, once: the same answer it would
    have given at import, only later."""

    def __bool__(self) -> bool:
        from numba.np import arraymath

        answer = bool(arraymath._check_blas())  # type: ignore[no-untyped-call]
        arraymath._HAVE_BLAS = answer
        return answer


def without_blas_probe() -> None:
    """Import numba's array-math registry without its import-time BLAS probe
    (``numba.np.linalg.ensure_blas`` imports ``scipy.linalg``: 0.3 to 0.4 s of a cold
    start, for ``np.dot`` and kin, which refshade's kernels do not call). SciPy is hidden
    during the import, and the probe's answer is replaced by :class:`_BlasProbe`, which
    asks the same probe when numba code first needs it, so other numba code in the process
    behaves as it would have. Nothing where SciPy or the registry is already imported."""
    if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        return
    sys.modules["scipy.linalg"] = None  # type: ignore[assignment]   # import raises ImportError
    try:
        from numba.np import arraymath
    finally:
        del sys.modules["scipy.linalg"]
    arraymath._HAVE_BLAS = _BlasProbe()


def _jit_kernels() -> SimpleNamespace:
    without_blas_probe()
    from . import numba_kernels

    return SimpleNamespace(**{name.rsplit(".", 1)[1]: kernel
                              for name, kernel in numba_kernels.kernels().items()})


def _load(wanted: str, directory: Path | None) -> SimpleNamespace:
    if wanted not in FORMS:
        raise ValueError(f"unknown build {wanted!r} ({', '.join(FORMS)})")
    if wanted == "jit":
        if not numba_installed():
            raise ValueError("numba's just-in-time build needs numba")
        return _jit_kernels()
    from . import ahead

    loaded = ahead.load() if directory is None else ahead.load(directory)
    if loaded is None:
        raise ValueError("the ahead-of-time kernels are not built for these sources (./setup.sh)")
    return loaded


def use_form(wanted: str, directory: Path | None = None) -> None:
    """Run ``wanted``'s build from now on in this process (``directory``: where an
    ahead-of-time module was built, if not beside :mod:`.ahead`); a ValueError where it
    cannot run here."""
    global _kernels, _form
    loaded = _load(wanted, directory)
    with _start_lock:
        _kernels, _form = loaded, wanted
        _started.set()


@contextlib.contextmanager
def using(wanted: str, directory: Path | None = None) -> Iterator[None]:
    """``wanted``'s build inside the block, the build that ran before after it (or none
    started): :func:`refshade._pipeline.compile_engine` compiles numba's own build so, and
    tests and benchmarks compare the two."""
    global _kernels, _form
    before = (_kernels, _form, _started.is_set())
    use_form(wanted, directory)
    try:
        yield
    finally:
        with _start_lock:
            _kernels, _form = before[0], before[1]
            if not before[2]:
                _started.clear()


def ready() -> bool:
    """Whether the compiled engine runs here without a start's cost: started, or built
    ahead of time (its start is a millisecond)."""
    return started() or ahead_built()


def started() -> bool:
    """Whether the compiled engine is started in this process."""
    return _started.is_set()


def start_compiled_engine(*, warm: bool = True) -> bool:
    """Start the compiled engine now, so that every later ``engine = "auto"`` render in this
    process uses it: for tools that render many times (checks, sweeps, reports, batch
    checks). The ahead-of-time build where it is built (about a millisecond); otherwise
    numba's (where installed), whose kernels, with ``warm``, are loaded from the cache here,
    once per process (:func:`refshade._pipeline.compile_engine`, about 1 s), so that the
    first render a tool times is not charged for them; without, each kernel loads when first
    called (a process that renders one scene loads only its kernels). Returns whether it
    started."""
    global _kernels, _form
    with _start_lock:
        if not _started.is_set():
            loaded = None
            if ahead_built():
                from . import ahead

                loaded = ahead.load()
            if loaded is not None:
                _kernels, _form = loaded, "ahead"
            else:
                if not numba_installed():
                    return False
                _kernels, _form = _jit_kernels(), "jit"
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
