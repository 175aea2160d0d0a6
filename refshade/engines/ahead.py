"""The compiled engine's kernels built ahead of time: an extension module that loads in a
millisecond, with no numba in the process.

A fresh process that starts numba's just-in-time build pays for numba's import, its type
registries and the cached kernels' loading (0.4 to 1.2 s on the 2-core machine,
``bench/check_speed.py``) before its first compiled pixel. ``./setup.sh`` therefore builds
the same kernels (:mod:`refshade.engines.numba_kernels`, :mod:`refshade.engines.numba_rays`)
once more with numba's ahead-of-time compiler (``numba.pycc``), into
``_ahead_<digest>.<suffix>.so`` beside this file, as scikit-image and scikit-learn build
their compiled modules with the system's compiler. The digest is of the kernels' sources
(:data:`SOURCES`): a kernel edited after the build makes a new name, so a stale module is
never loaded (the just-in-time build serves until ``./setup.sh`` runs again).

The two builds run one source and give the same bits (``tests/core/test_ahead.py``); the
ahead-of-time one runs on one thread (``prange`` is ``range`` there) and the kernels that
only write into given arrays (:data:`WRITES_ONLY`) are built without numba's reference
counting, whose atomic counts on every array read of the lighting loop made a serial build
2.5x slower than the parallel one on one thread.

numba's ahead-of-time wrappers convert their arguments without checking them (a float32
array where float64 is declared is read as float64, or crashes the process), so each kernel
is called through :func:`_guarded`, which checks every argument against :data:`ARGUMENTS`,
the one table of the kernels' argument types that the build also reads.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .._warnings import RefshadeWarning
from .records import LightArrays, MaterialArrays

HERE = Path(__file__).resolve().parent
SOURCES = (HERE / "numba_kernels.py", HERE / "numba_rays.py", HERE / "records.py",
           HERE.parent / "lighting.py", Path(__file__).resolve())
"""The files the kernels' machine code depends on: their source, the records and the
lighting constants they read, and this module (the table and the build's options)."""

_MATERIAL = "f8[2] f8[2] f8[2] f8[2] f8[1]"
_LIGHTS = "f8[2] f8[2] f8[2] f8[2] f8[2] f8[2] f8[1] f8[1] f8[1] f8[2]"
RECORDS = {"material": (MaterialArrays, _MATERIAL), "lights": (LightArrays, _LIGHTS)}
"""The named tuples of arrays the kernels take, field by field."""

ARGUMENTS = {
    "_phong_pixels": "i8[1] i8[1] int int i8[1] f8[3] i8[1] b1[1] i8[2] i8[1] f8[1] f8[2] f8[2] "
                     "material material f8[2] i8[1] i8[1] lights f8[1] bool bool float int",
    "_gouraud_pixels": "i8[1] i8[1] int int i8[1] f8[3] i8[1] b1[1] i8[2] f8[2] f8[2] bool "
                       "f8[1] f8[2]",
    "_flat_pixels": "i8[1] i8[1] i8[1] b1[1] f8[2] f8[2] f8[1] f8[2]",
    "_points": "f8[2] f8[2] i8[1] b1[1] material material lights f8[1] bool bool float int",
    "_owners": "i8[2] i8[2] i8[2] i8[2] f8[2] int int int int int float",
    "_owned": "i8[1] int",
    "_box_mean": "f8[2] int int int",
    "_weights": "i8[1] f8[3] i8[1] int",
    "_classify": "f8[2] i8[2] float",
    "_setup": "f8[2] i8[2] f8[3] bool i8[1] int int int int",
    "_depth_planes": "f8[2] f8[2] f8[2]",
    "_weight_planes": "f8[2] f8[2] f8[2] f8[3] i8[1]",
    "_box": "f8[2] f8[2] float",
    "_sphere": "f8[2] f8[2] float",
    "_cylinder": "f8[2] f8[2] float float float float",
    "_rounded_box": "f8[2] f8[2] float float float",
}
"""Each kernel's arguments as the engine passes them: ``f8[n]`` / ``i8[n]`` / ``b1[n]`` an
``n``-dimensional C-contiguous float64 / int64 / bool array, ``int`` / ``float`` / ``bool``
a Python scalar, ``material`` / ``lights`` a record of :data:`RECORDS`. Return types are
numba's inference, as in the just-in-time build (``tests/core/test_ahead.py`` checks the
table against the signatures numba's own dispatch gives)."""

WRITES_ONLY = frozenset({"_phong_pixels", "_gouraud_pixels", "_flat_pixels"})
"""The kernels that allocate nothing (they write into the image they are given): built
without numba's reference counting."""

_ARRAY = re.compile(r"(f8|i8|b1)\[(\d)\]")
_DTYPES = {"f8": np.dtype(np.float64), "i8": np.dtype(np.int64), "b1": np.dtype(np.bool_)}
_NAME = re.compile(r"_ahead_[0-9a-f]{16}")


def digest() -> str:
    """The kernels' build identity: SHA-256 of :data:`SOURCES` (each a few tens of kB, read
    once per process) and of NumPy's version (the module's wrappers are compiled against
    NumPy's C interface), 16 hex digits."""
    sha = hashlib.sha256(np.__version__.encode())
    for path in SOURCES:
        sha.update(path.read_bytes())
    return sha.hexdigest()[:16]


def module_name() -> str:
    return f"_ahead_{digest()}"


def module_path(directory: Path = HERE) -> Path:
    """Where the module for these sources is (or would be) built."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return directory / f"{module_name()}{suffix}"


# -- loading: no numba ----------------------------------------------------------------------

def _checker(token: str) -> Callable[[object], bool]:
    """Whether a value is of the type ``token`` names (see :data:`ARGUMENTS`)."""
    if token in RECORDS:
        record, fields = RECORDS[token]
        checks = [_checker(field) for field in fields.split()]

        def is_record(v: object) -> bool:
            return (isinstance(v, record) and isinstance(v, tuple) and len(v) == len(checks)
                    and all(check(x) for check, x in zip(checks, v)))

        return is_record
    if token == "int":
        return lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
    if token == "float":
        return lambda v: isinstance(v, (float, np.floating))
    if token == "bool":
        return lambda v: isinstance(v, (bool, np.bool_))
    match = _ARRAY.fullmatch(token)
    if match is None:
        raise ValueError(f"unknown argument type {token!r} in ahead.ARGUMENTS")
    dtype, ndim = _DTYPES[match[1]], int(match[2])
    return lambda v: (isinstance(v, np.ndarray) and v.dtype == dtype and v.ndim == ndim
                      and v.flags.c_contiguous and v.flags.aligned)


def _guarded(name: str, kernel: Callable[..., Any]) -> Callable[..., Any]:
    """``kernel`` called only with the arguments :data:`ARGUMENTS` gives it (a TypeError
    naming the argument otherwise): the build's wrapper would read any memory as declared."""
    tokens = ARGUMENTS[name].split()
    checks = [_checker(token) for token in tokens]

    def call(*arguments: object) -> Any:
        if len(arguments) != len(checks):
            raise TypeError(f"{name} takes {len(checks)} arguments, got {len(arguments)}")
        for i, (check, value) in enumerate(zip(checks, arguments)):
            if not check(value):
                raise TypeError(f"{name}: argument {i} must be {tokens[i]}, got "
                                f"{getattr(value, 'dtype', type(value).__name__)}"
                                f"{getattr(value, 'shape', '')}")
        return kernel(*arguments)

    call.__name__ = name
    return call


def load(directory: Path = HERE) -> SimpleNamespace | None:
    """The ahead-of-time kernels for these sources, each behind its argument check; None
    where they are not built (or were built from other sources)."""
    path = module_path(directory)
    if not path.is_file():
        return None
    name = path.name.split(".", 1)[0]
    spec = importlib.util.spec_from_file_location(
        name, path, loader=importlib.machinery.ExtensionFileLoader(name, str(path)))
    if spec is None or spec.loader is None:
        return None
    try:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except (ImportError, OSError) as exc:       # a damaged file, a library gone from the system
        warnings.warn(f"{path}: the ahead-of-time kernels did not load ({exc}); numba's own "
                      "build serves (./setup.sh builds them again)", RefshadeWarning, stacklevel=2)
        return None
    return SimpleNamespace(**{kernel: _guarded(kernel, getattr(module, kernel))
                              for kernel in ARGUMENTS})


# -- building: numba's ahead-of-time compiler -------------------------------------------------

def _numba_type(token: str) -> Any:
    types: Any = importlib.import_module("numba.core.types")

    if token in RECORDS:
        record, fields = RECORDS[token]
        return types.NamedTuple([_numba_type(field) for field in fields.split()], record)
    scalars = {"int": types.int64, "float": types.float64, "bool": types.boolean}
    if token in scalars:
        return scalars[token]
    match = _ARRAY.fullmatch(token)
    assert match is not None, token
    element = {"f8": types.float64, "i8": types.int64, "b1": types.boolean}[match[1]]
    return types.Array(element, int(match[2]), "C")


def signature(name: str) -> tuple[Any, ...]:
    """A kernel's argument types as numba's (:data:`ARGUMENTS`)."""
    return tuple(_numba_type(token) for token in ARGUMENTS[name].split())


def toolchain_missing() -> str | None:
    """What the build lacks on this machine, in words (None: nothing): numba's ahead-of-time
    compiler links a C extension, so it needs Python's C compiler and Python's headers."""
    import shutil
    import sysconfig

    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None:
        return f"no C compiler ({compiler}; ./setup.sh installs gcc)"
    headers = Path(sysconfig.get_paths()["include"]) / "Python.h"
    if not headers.is_file():
        return f"no Python headers ({headers}; Debian's python3-dev has them)"
    return None


def _dispatchers() -> dict[str, Any]:
    from . import numba_kernels

    found = {name.rsplit(".", 1)[1]: d for name, d in numba_kernels.kernels().items()}
    if set(found) != set(ARGUMENTS):
        raise RuntimeError(f"ahead.ARGUMENTS lists {sorted(ARGUMENTS)}, the kernels are {sorted(found)}")
    return found


def build(directory: Path = HERE) -> Path:
    """Compile every kernel ahead of time into :func:`module_path` (about 20 s, one core),
    written under a temporary name and renamed into place; then remove the modules this
    function built earlier for other sources (files named ``_ahead_<16 hex digits>.*``).
    Each kernel keeps its own numba options (``error_model``, ``nogil``: the wrapper lets
    other threads run); the :data:`WRITES_ONLY` ones are built without reference counts."""
    with warnings.catch_warnings():
        # numba marks pycc "pending deprecation" until its successor ships (docs/performance.md)
        warnings.simplefilter("ignore")
        pycc_compiler: Any = importlib.import_module("numba.pycc.compiler")
        CC: Any = importlib.import_module("numba.pycc").CC

    target = module_path(directory)
    name = target.name.split(".", 1)[0]
    options = {}
    cc = CC(name)
    cc.verbose = False
    for kernel, dispatcher in _dispatchers().items():
        cc.export(kernel, signature(kernel))(dispatcher.py_func)
        options[dispatcher.py_func] = (kernel, dispatcher.targetoptions)
    compile_extra = pycc_compiler.compile_extra

    def with_kernel_options(typing: Any, context: Any, function: Any, args: Any, return_type: Any,
                            flags: Any, locals: Any, library: Any) -> Any:
        kernel, own = options[function]
        flags = flags.copy()
        flags.error_model = own.get("error_model", "python")
        flags.release_gil = bool(own.get("nogil", False))
        flags.nrt = kernel not in WRITES_ONLY
        return compile_extra(typing, context, function, args, return_type, flags,
                             locals=locals, library=library)

    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory, prefix=".ahead-build-") as scratch:
        cc.output_dir = scratch
        pycc_compiler.compile_extra = with_kernel_options
        try:
            cc.compile()
        finally:
            pycc_compiler.compile_extra = compile_extra
        built = next(Path(scratch).glob(f"{name}.*"))
        os.replace(built, target)
    ours = re.compile(_NAME.pattern + re.escape(importlib.machinery.EXTENSION_SUFFIXES[0]))
    for old in directory.glob("_ahead_*"):
        if old != target and ours.fullmatch(old.name) and old.is_file() and not old.is_symlink():
            old.unlink()
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m refshade.engines.ahead``: build the module unless it is built (``--force``:
    again)."""
    import time

    args = sys.argv[1:] if argv is None else argv
    start = time.perf_counter()
    if module_path().is_file() and "--force" not in args:
        print(f"refshade: the ahead-of-time kernels are built ({module_path().name})")
        return 0
    missing = toolchain_missing()
    if missing is not None:
        print(f"refshade: the ahead-of-time kernels cannot be built here: {missing}", file=sys.stderr)
        return 1
    path = build()
    print(f"refshade: built the ahead-of-time kernels ({path.name}, {time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
