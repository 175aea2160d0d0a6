"""A folder replaced in one step: its next version built beside it, then swapped in.

:meth:`refshade.tools.outputs.OutputFolder.publish` builds the folder's next version in
a hidden *twin* beside it (in the same parent, so on the same file system): every entry
that stays is hard-linked in (the user's files keep their inodes, so an editor holding one
open still writes the file the folder shows), the new files are moved in, and the two
folders are exchanged with ``renameat2(RENAME_EXCHANGE)`` (Linux 3.15, glibc 2.28; see
rename(2)), one atomic step: a reader sees the old folder or the new one, never a mix.
The twin then holds the old version, and is emptied with care: a name that the new folder
holds as the same inode, or whose bytes refshade recorded, goes; anything else (a file
the user added or changed during the publish) is put back into the new folder if its name
is free, and otherwise kept where it is, never deleted.

Where the exchange is not possible (not Linux, a file system without it or without hard
links, a parent folder refshade may not write, more entries than :data:`MAX_ENTRIES`) the
caller publishes file by file behind its journal instead, as before.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import stat
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

TWIN_PREFIX = ".refshade-twin-"
MAX_ENTRIES = 100_000
"""Entries (files and folders, at any depth) a twin links before the exchange is given up
for the file-by-file publish: linking costs about 10 us each."""
MAX_DEPTH = 32
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


class CannotExchange(OSError):
    """The twin could not be built or swapped; nothing visible changed."""


def _renameat2() -> Callable[..., int] | None:
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        call = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    call.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    call.restype = ctypes.c_int
    return call


_CALL: list[Callable[..., int] | None] = []


def exchange(a: Path, b: Path) -> None:
    """Swap the folders at ``a`` and ``b`` atomically (CannotExchange where the system
    cannot)."""
    if not _CALL:
        _CALL.append(_renameat2())
    call = _CALL[0]
    if call is None:
        raise CannotExchange(errno.ENOSYS, "renameat2 is not available", str(b))
    import ctypes

    if call(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        code = ctypes.get_errno()
        raise CannotExchange(code, os.strerror(code), str(b))


def available() -> bool:
    """Whether :func:`exchange` can work here at all (the system call exists)."""
    if not _CALL:
        _CALL.append(_renameat2())
    return _CALL[0] is not None


def twin_key(folder: Path) -> str:
    """The part of a twin's name that ties it to ``folder``'s name (a hash: any length of
    name gives a valid twin name)."""
    return TWIN_PREFIX + hashlib.sha256(os.fsencode(folder.name)).hexdigest()[:16] + "-"


def new_twin(folder: Path) -> Path:
    """A new, empty, private twin beside ``folder`` (CannotExchange: the parent refuses)."""
    twin = folder.parent / (twin_key(folder) + os.urandom(6).hex())
    try:
        os.mkdir(twin, 0o700)
    except OSError as exc:
        raise CannotExchange(exc.errno, exc.strerror, str(twin)) from None
    return twin


def twins_of(folder: Path) -> Iterator[Path]:
    """Twins an interrupted publish of ``folder`` left beside it."""
    key = twin_key(folder)
    try:
        with os.scandir(folder.parent) as entries:
            found = [Path(e.path) for e in entries
                     if e.name.startswith(key) and e.is_dir(follow_symlinks=False)]
    except OSError:
        return
    yield from found


def link_tree(source: Path, target: Path, budget: list[int], depth: int = 0) -> None:
    """``target`` as ``source``'s copy made of hard links (folders made anew, with their
    modes; symlinks linked as themselves). CannotExchange once ``budget[0]`` entries are
    spent, past :data:`MAX_DEPTH`, or where a link is refused."""
    budget[0] -= 1
    if budget[0] < 0 or depth > MAX_DEPTH:
        raise CannotExchange(errno.E2BIG, "too many entries to link", str(source))
    try:
        info = os.lstat(source)
        if stat.S_ISDIR(info.st_mode):
            os.mkdir(target, 0o700)
            with os.scandir(source) as entries:
                names = [e.name for e in entries]
            for name in names:
                link_tree(source / name, target / name, budget, depth + 1)
            os.chmod(target, stat.S_IMODE(info.st_mode))
        else:
            os.link(source, target, follow_symlinks=False)
    except CannotExchange:
        raise
    except OSError as exc:
        raise CannotExchange(exc.errno, exc.strerror, str(source)) from None


def _same_inode(a: os.stat_result, b: os.stat_result | None) -> bool:
    return b is not None and (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except OSError:
        return None


def _never(path: Path, name: str) -> bool:
    return False


def clear(old: Path, new: Path, is_refshades: Callable[[Path, str], bool] = _never,
          own_files: tuple[str, ...] = (), own_folders: str = "", depth: int = 0) -> bool:
    """Empty the twin ``old`` against the folder ``new`` (see the module docstring) and
    remove it; False where something had to be kept in it.

    ``is_refshades(path, name)``: whether the file at ``path`` holds bytes refshade
    recorded for ``name`` (top level only: below it a twin holds links alone);
    ``own_files`` and folders named ``own_folders...``: refshade's bookkeeping at the top
    level (its manifest, journal, staging folders), removed outright."""
    kept = False
    try:
        with os.scandir(old) as entries:
            names = [e.name for e in entries]
    except OSError:
        return False
    for name in names:
        here, there = old / name, new / name
        info, theirs = _lstat(here), _lstat(there)
        if info is None:
            continue
        try:
            if _same_inode(info, theirs) and not stat.S_ISDIR(info.st_mode):
                os.unlink(here)
            elif stat.S_ISDIR(info.st_mode):
                if own_folders and name.startswith(own_folders):
                    shutil.rmtree(here, ignore_errors=True)
                elif theirs is not None and stat.S_ISDIR(theirs.st_mode):
                    if depth < MAX_DEPTH:
                        kept |= not clear(here, there, depth=depth + 1)
                    else:
                        kept = True
                elif theirs is None:
                    os.rename(here, there)           # a folder only the old version has
                else:
                    kept = True
            elif name in own_files or (stat.S_ISREG(info.st_mode) and is_refshades(here, name)):
                os.unlink(here)
            elif theirs is None:
                os.link(here, there, follow_symlinks=False)   # fails if the name was taken
                os.unlink(here)
            else:
                kept = True
        except OSError:
            kept = True
    if kept:
        return False
    try:
        os.rmdir(old)
    except OSError:
        return False
    return True
