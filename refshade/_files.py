"""Writing files so that nothing is ever half-written, and nothing of the user's replaced.

Every output goes to a temporary file with a unique name in the target's own folder
(so the final move is atomic on one file system and two runs never share a name) and
takes the target's place only once it is complete. Where an existing target may be
replaced only if it is refshade's (``replace_if``), the decision is taken on the file
that is actually replaced, at the moment of the move: the target is first renamed aside
(an atomic step that captures whatever is there, a symlink as the link itself), the
aside copy is judged, and the new file is hard-linked into the empty name, which fails
rather than replaces if anything appeared there meanwhile. A file that is not refshade's
goes back where it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TypeVar

T = TypeVar("T")
ReplaceIf = Callable[[Path], bool]


class ReplaceRefused(OSError):
    """The file at the target is not one refshade may replace; it was left as it was."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def is_plain_file(path: Path) -> bool:
    """A regular file, not a symlink (``lstat``)."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def _link_into(new: Path, target: Path) -> None:
    """``new`` takes the name ``target``, which must be free (never replaces)."""
    try:
        os.link(new, target, follow_symlinks=False)
    except OSError as exc:
        if exc.errno == errno.EEXIST:
            raise ReplaceRefused(errno.EEXIST, "appeared while refshade was writing it; it is "
                                 "left alone", str(target)) from None
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        # a file system without hard links: the name was checked free just now
        if os.path.lexists(target):
            raise ReplaceRefused(errno.EEXIST, "appeared while refshade was writing it; it is "
                                 "left alone", str(target)) from None
        os.replace(new, target)
        return
    os.unlink(new)


def move_into(new: Path, target: Path, replace_if: ReplaceIf | None,
              aside: Path | None = None) -> Path | None:
    """Move the finished file ``new`` to ``target``.

    ``replace_if`` None: replace whatever is there (``os.replace``). Otherwise an existing
    target is renamed to ``aside`` (default: a unique hidden name beside it), judged there,
    and either kept aside (returned: the caller removes it or moves it back) or restored
    (:class:`ReplaceRefused`)."""
    if replace_if is None:
        os.replace(new, target)
        return None
    if aside is None:
        aside = target.with_name(f".{target.name}.{os.urandom(4).hex()}.old")
    try:
        os.rename(target, aside)
    except FileNotFoundError:
        _link_into(new, target)
        return None
    if not (is_plain_file(aside) and replace_if(aside)):
        _link_into(aside, target)          # the user's file goes back under its name
        raise ReplaceRefused(errno.EEXIST, "exists and refshade did not write it (or it was "
                             "changed since); it is left alone", str(target))
    try:
        _link_into(new, target)
    except BaseException:
        with contextlib.suppress(OSError):
            _link_into(aside, target)
        raise
    return aside


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb", *,
                 replace_if: ReplaceIf | None = None, **open_options: Any) -> Iterator[IO[Any]]:
    """Open a unique temporary file beside ``path``; on success it takes ``path``'s place
    (see :func:`move_into` for ``replace_if``).

    On any error (or interruption) the temporary file is removed and ``path`` is left
    as it was. The file gets the permissions a new file would get (mkstemp makes 0600).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **open_options) as f:
            yield f
        os.chmod(tmp, 0o666 & ~_umask())
        aside = move_into(Path(tmp), path, replace_if)
        if aside is not None:
            aside.unlink()
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_save(path: str | os.PathLike[str], save: Callable[[IO[bytes]], Any], *,
                replace_if: ReplaceIf | None = None) -> Path:
    """``save(f)`` into a file object, atomically taking ``path``'s place (see
    :func:`atomic_write`)."""
    with atomic_write(path, "wb", replace_if=replace_if) as f:
        save(f)
    return Path(path)


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and its wall-clock time in seconds (``time.perf_counter``)."""
    t0 = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - t0
