"""The one resolver for every path an input file names, and the one way to read such a file.

A scene file names mesh files; an OBJ names MTL libraries; a glTF names buffers by URI.
Each such name is resolved here: relative to the file that names it, percent-decoded
where it is a URI (RFC 3986, as glTF 2.0 section 3.6.1 says buffer URIs are), and, unless
the user allowed outside paths, refused when it leaves the scene file's folder (``..``,
an absolute path, a symlink pointing out: the check is on the fully resolved path).
Only regular files are read: a device (``/dev/zero``), a FIFO (which would block) or a
socket is refused without being opened for reading. Files are opened with ``O_NONBLOCK``
and checked again on the open descriptor, so a name swapped for a FIFO after the check
cannot hang a run. This module imports nothing from the rest of refshade (a leaf).
"""

from __future__ import annotations

import os
import stat
import urllib.parse
from pathlib import Path
from typing import Any

MAX_TEXT_BYTES = 64 << 20
"""A scene file or manifest larger than this is not a scene file (a scene names its
meshes; it does not hold them)."""


class InputRefused(ValueError):
    """A named file refshade will not read; the message says why (the caller adds where)."""


def resolve(base: Path, name: str, root: Path | None, *, uri: bool = False) -> Path:
    """``name`` (relative to the folder ``base``) as an absolute, resolved path.

    Parameters
    ----------
    base : the folder of the file that names ``name``
    name : the name as written (a URI reference when ``uri``: percent-decoded)
    root : the folder every path must stay inside, or None when outside paths are allowed
    """
    if "\0" in name:
        raise InputRefused("the name holds a NUL character")
    if uri:
        parsed = urllib.parse.urlsplit(name)
        if parsed.scheme or parsed.netloc:
            raise InputRefused(f"only relative file URIs are read, not {parsed.scheme or 'a network'}:")
        name = urllib.parse.unquote(parsed.path)
    resolved = (base / name).resolve()
    if root is not None:
        top = root.resolve()
        if resolved != top and top not in resolved.parents:
            raise InputRefused(f"outside the scene file's folder ({top}); allow it with "
                               "--allow-outside-paths")
    return resolved


def regular_file_error(path: Path) -> str | None:
    """Why ``path`` cannot be read as a file (None: a regular file, through any symlink)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return f"cannot read ({exc.strerror or exc})"
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    if not stat.S_ISREG(mode):
        return "not a regular file (a device, FIFO or socket is never read)"
    return None


def _read_at_most(f: Any, expected: int, limit: int) -> bytes:
    """Up to ``limit + 1`` bytes of ``f``: the ``expected`` size first, then what it grew."""
    parts = [f.read(min(expected, limit) + 1)]
    total = len(parts[0])
    while total <= limit and len(parts[-1]):
        parts.append(f.read(min(1 << 20, limit + 1 - total)))
        total += len(parts[-1])
    return b"".join(parts)


def read_bytes(path: Path, limit: float | None = None, what: str = "file") -> bytes:
    """A regular file's bytes, at most ``limit`` of them (:class:`InputRefused` otherwise)."""
    error = regular_file_error(path)
    if error:
        raise InputRefused(error)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise InputRefused(f"cannot read ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise InputRefused("not a regular file (a device, FIFO or socket is never read)")
        if limit is not None and info.st_size > limit:
            raise InputRefused(f"{info.st_size:,} bytes, more than a {what} may have ({int(limit):,})")
        try:
            # never more than the limit, even from a file that grows while it is read (and
            # no buffer of the limit's size for a small file)
            data = f.read() if limit is None else _read_at_most(f, info.st_size, int(limit))
        except OSError as exc:
            raise InputRefused(f"cannot read ({exc.strerror or exc})") from None
        if limit is not None and len(data) > limit:
            raise InputRefused(f"more than a {what} may have ({int(limit):,} bytes)")
        return data
