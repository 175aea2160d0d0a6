"""Where the tools write: never over, never beside, never instead of the user's files.

A folder refshade writes into is either new, empty, or one refshade made: the manifest
``.refshade-output.json`` inside lists every file refshade wrote there with its SHA-256.
A folder holding anything else is refused unless ``--force`` is given, and even then a
file of the user's is never replaced or deleted: a name clash is refused before anything
is written. Every file goes in atomically (:mod:`refshade._files`). A single output file
(``render -o``) may replace only a PNG that refshade wrote (it says so in the PNG).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from .._files import atomic_save, atomic_write

MANIFEST = ".refshade-output.json"
IMAGE_SUFFIXES = (".png", ".exr", ".npy")


class OutputError(ValueError):
    """A place the tools will not write to; the message names the user's path."""


def safe_name(text: str, limit: int = 120) -> str:
    """``text`` as a file or folder name: runs of anything but letters, digits, ``_ . [ ] -``
    become one ``-``; never empty, never hidden."""
    return re.sub(r"[^A-Za-z0-9_.\[\]-]+", "-", text).strip("-.")[:limit] or "unnamed"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_output_file(path: Path) -> Path:
    """Refuse, in one line naming ``path``, an output file refshade should not write."""
    from ..image import written_by_refshade

    text = str(path)
    if text.endswith(("/", os.sep)) or path.is_dir():
        raise OutputError(f"{text}: is a folder; give the image's file name (NAME.png)")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise OutputError(f"{text}: refshade writes {', '.join(IMAGE_SUFFIXES)} images; "
                          f"{path.suffix or 'no extension'} is not one of them")
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"{text}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{text}: the folder {parent} is not writable")
    if path.exists() and path.suffix.lower() == ".npy":
        raise OutputError(f"{text}: exists; a .npy cannot record that refshade wrote it, so "
                          "refshade never replaces one (choose another name, or remove it yourself)")
    if path.exists() and not written_by_refshade(path):
        raise OutputError(f"{text}: exists and refshade did not write it; it is left alone "
                          "(choose another name, or remove it yourself)")
    return path


REPORT_MARK = "written by refshade"
"""Every JSON and XML report refshade writes carries this text near its start."""


def json_text(data: Any) -> str:
    """JSON for people as well as machines: indented, each list of plain values (a vector, a
    matrix row) on one line."""
    text = json.dumps(data, indent=1)
    return re.sub(r"\[([^\[\]{}\"]*)\]", lambda m: "[" + re.sub(r"\s+", " ", m.group(1)).strip() + "]",
                  text) + "\n"


def check_report_file(path: Path, flag: str) -> Path:
    """Refuse, naming ``flag`` and ``path``, a JSON or XML report that would replace a user's file."""
    text = str(path)
    if text.endswith(("/", os.sep)) or path.is_dir():
        raise OutputError(f"{flag}: {text}: is a folder; give a file name")
    if not path.parent.is_dir():
        raise OutputError(f"{flag}: {text}: the folder {path.parent} does not exist")
    if path.exists():
        try:
            with open(path, encoding="utf-8", errors="replace") as f:
                head = f.read(4096)
            ours = REPORT_MARK in head or '"written_by": "refshade"' in head
        except OSError:
            ours = False
        if not ours:
            raise OutputError(f"{flag}: {text}: exists and refshade did not write it; it is left "
                              "alone (choose another name, or remove it yourself)")
    return path


def _copy(source: Path, into: IO[bytes]) -> None:
    with open(source, "rb") as f:
        shutil.copyfileobj(f, into)


class OutputFolder:
    """A folder the tools may write into (see the module docstring).

    ``check()`` refuses before any work; ``publish(built, tool)`` moves a finished build
    in file by file, each atomically, after recording the names in the manifest (so an
    interrupted run still knows what it wrote), and then removes what an earlier run of
    the same tool wrote and this one did not, if it is still as refshade left it.
    """

    def __init__(self, path: Path, *, force: bool = False):
        self.path, self.force = Path(path), force
        self.manifest: dict[str, dict[str, str]] = {}

    def _read_manifest(self) -> dict[str, dict[str, str]]:
        marker = self.path / MANIFEST
        if not marker.is_file():
            return {}
        try:
            files = json.loads(marker.read_text())["files"]
            return {str(name): {"sha256": str(entry["sha256"]), "tool": str(entry["tool"])}
                    for name, entry in files.items()}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            raise OutputError(f"{self.path}: its {MANIFEST} is not refshade's; the folder is left "
                              "alone") from None

    def _theirs(self, enough: int = 4) -> list[str]:
        """Up to ``enough`` entries refshade did not write: files the manifest does not list,
        folders without a manifest of their own (one level deep: the tools write flat)."""
        found = []
        with os.scandir(self.path) as entries:
            for entry in entries:
                if entry.name == MANIFEST or entry.name in self.manifest:
                    continue
                if entry.is_dir(follow_symlinks=False) and Path(entry.path, MANIFEST).is_file():
                    continue
                found.append(entry.name)
                if len(found) >= enough:
                    break
        return sorted(found)

    def check(self, names: Iterable[str] = ()) -> None:
        """Refuse (OutputError) a folder that is not refshade's, or a clash with a user's file."""
        if self.path.exists() and not self.path.is_dir():
            raise OutputError(f"{self.path}: is a file, not a folder")
        if not self.path.exists():
            if not self.path.parent.is_dir():
                raise OutputError(f"{self.path}: the folder {self.path.parent} does not exist")
            return
        self.manifest = self._read_manifest()
        theirs = self._theirs()
        if theirs and not self.force:
            shown = ", ".join(theirs[:3]) + (" and more" if len(theirs) > 3 else "")
            raise OutputError(f"{self.path}: holds files refshade did not write ({shown}); write "
                              "to a new or empty folder, or add --force to write beside them "
                              "(nothing of yours is replaced or deleted)")
        clash = sorted(n for n in names if n not in self.manifest and (self.path / n).exists())
        if clash:
            raise OutputError(f"{self.path / clash[0]}: is not refshade's and would be replaced; "
                              "it is left alone (remove it yourself or write elsewhere)")

    def _save_manifest(self) -> None:
        with atomic_write(self.path / MANIFEST, "w") as f:
            json.dump({"written_by": "refshade", "files": dict(sorted(self.manifest.items()))},
                      f, indent=1)
            f.write("\n")

    def publish(self, built: Path, tool: str) -> list[Path]:
        """Move every file of the folder ``built`` in (see the class docstring)."""
        names = sorted(p.name for p in built.iterdir() if p.is_file())
        self.check(names)
        self.path.mkdir(parents=True, exist_ok=True)
        before = dict(self.manifest)
        for name in names:
            self.manifest[name] = {"sha256": before.get(name, {}).get("sha256", ""), "tool": tool}
        self._save_manifest()
        written = []
        for name in names:
            target = self.path / name
            atomic_save(target, functools.partial(_copy, built / name))
            self.manifest[name]["sha256"] = _digest(target)
            written.append(target)
        for name, entry in before.items():
            stale = self.path / name
            if (name not in names and entry["tool"] == tool and stale.is_file()
                    and entry["sha256"] and _digest(stale) == entry["sha256"]):
                stale.unlink()
                del self.manifest[name]
        self._save_manifest()
        return written


@contextlib.contextmanager
def building(out: Path, tool: str, *, force: bool = False) -> Iterator[Path]:
    """Build ``tool``'s outputs in a private temporary folder, then publish them into ``out``.

    ``out`` is checked before the work starts and touched only once it is finished: an
    interrupted or failed build leaves it exactly as it was."""
    folder = OutputFolder(out, force=force)
    folder.check()
    with tempfile.TemporaryDirectory(prefix="refshade-build-") as tmp:
        yield Path(tmp)
        folder.publish(Path(tmp), tool)
