"""Writing files so that nothing is ever half-written, and timing what is written.

Every output goes to a temporary file with a unique name in the target's own folder
(so the final rename is atomic on one file system and two runs never share a name)
and replaces the target only once it is complete.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TypeVar

T = TypeVar("T")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb",
                 **open_options: Any) -> Iterator[IO[Any]]:
    """Open a unique temporary file beside ``path``; on success it replaces ``path``.

    On any error (or interruption) the temporary file is removed and ``path`` is left
    as it was. The file gets the permissions a new file would get (mkstemp makes 0600).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **open_options) as f:
            yield f
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_save(path: str | os.PathLike[str], save: Callable[[IO[bytes]], Any]) -> Path:
    """``save(f)`` into a file object, atomically replacing ``path`` (see :func:`atomic_write`)."""
    with atomic_write(path, "wb") as f:
        save(f)
    return Path(path)


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and its wall-clock time in seconds (``time.perf_counter``)."""
    t0 = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - t0
