"""Where the tools write: never over, never beside, never instead of the user's files.

Every writer of the tools goes through this module.

*Output folders* (``report -o``, ``sweep``, ``figures``, ``--results``, the pytest
plugin's folders). A folder refshade writes into is new, empty, or one refshade made:
its manifest ``.refshade-output.json`` lists every file refshade wrote there with its
SHA-256. The manifest is data, not authority: an entry must name a plain file directly
inside the folder (no separator, no ``..``, no hidden name of refshade's own), or the
folder is refused as not refshade's. A file is replaced or deleted only when its bytes
at that moment match the recorded hash, judged on the file actually moved (see
:mod:`refshade._files`); a symlink is never followed, copied or counted as refshade's.

A run locks the folder (``flock`` on the folder itself: nothing is left behind) from its
first check to its last write, so two runs cannot interleave. It builds its files in a
hidden staging folder inside the output folder, then publishes them all at one instant:
the folder's next version is built in a hidden twin beside it (staying entries
hard-linked, new files moved in) and the two are swapped with one
``renameat2(RENAME_EXCHANGE)`` (:mod:`refshade.tools._swap`), so a reader sees the old
folder or the new one, never a mix. Where that cannot be done (not Linux, no hard links,
a parent folder refshade may not write) it publishes all or nothing behind a journal
naming the staged files and the stale ones, written before the files are moved in. An
interrupted run is finished (journal present) or undone (no journal, or a twin left
beside the folder) by the next run, which recognises the leftovers as refshade's and
cleans them.

*Single files* (``render -o`` and its AOVs, ``--diff``, ``--json``, ``--junit``,
``matrices -o``) replace only a file refshade wrote, recognised by a structured marker at
a fixed place: a PNG's or EXR's ``Software`` entry, a JSON document's top-level
``"written_by": "refshade"``, the XML processing instruction ``<?refshade?>`` after the XML
declaration; never by words anywhere in the text. The check is made before the work and
again on the file being replaced; files that go together (an image and its AOVs) are all
written before any of them takes its place.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from .._files import ReplaceIf, ReplaceRefused, _umask, is_plain_file, move_into
from . import _swap

MANIFEST = ".refshade-output.json"
JOURNAL = ".refshade-journal.json"
STAGING_PREFIX = ".refshade-build-"
IMAGE_SUFFIXES = (".png", ".exr", ".npy")
MAX_MANIFEST_BYTES = 16 << 20
MAX_REPORT_BYTES = 256 << 20
_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.tmp$|^\.(?P<old>.+)\.[0-9a-f]{8}\.old$")
"""The names :mod:`refshade._files` gives a temporary file and an aside copy."""
_SHA256 = re.compile(r"^[0-9a-f]{64}$")


class OutputError(ValueError):
    """A place the tools will not write to; the message names the user's path."""


def safe_name(text: str, limit: int = 120) -> str:
    """``text`` as a file or folder name: runs of anything but letters, digits, ``_ . [ ] -``
    become one ``-``; never empty, never hidden."""
    return re.sub(r"[^A-Za-z0-9_.\[\]-]+", "-", text).strip("-.")[:limit] or "unnamed"


def unique_names(texts: Iterable[str], limit: int = 120, *, reserved: Iterable[str] = (),
                 identities: Iterable[str] | None = None) -> list[str]:
    """A distinct :func:`safe_name` for each of ``texts`` (distinct texts give distinct
    names): a text that is not already a safe name, whose name another text also gets, or
    whose name is ``reserved`` (a file the caller writes beside them, e.g. ``index.html``)
    gets the first 8 hex digits of the SHA-256 of its identity appended (``die run`` ->
    ``die-run-5c1f...``). ``identities`` (default: the texts) tell entries of the same text
    apart: two scenes both named ``check-die`` from different folders. Names are compared
    without case, as a case-insensitive file system would."""
    texts = list(texts)
    keys = texts if identities is None else list(identities)
    plain = [safe_name(t, limit) for t in texts]
    blocked = {name.lower() for name in reserved}
    taken: dict[str, int] = {}
    for name in plain:
        taken[name.lower()] = taken.get(name.lower(), 0) + 1
    names = []
    for text, key, name in zip(texts, keys, plain):
        if name != text or taken[name.lower()] > 1 or name.lower() in blocked:
            name = f"{name[:limit - 9]}-{hashlib.sha256(key.encode('utf-8', 'replace')).hexdigest()[:8]}"
        names.append(name)
    if len({n.lower() for n in names}) < len(names):        # equal identities: the caller's mistake
        raise ValueError("two entries have the same name")
    return names


def _digest_file(path: Path) -> str | None:
    """SHA-256 of a regular file's bytes, read without following a symlink; None for
    anything else (a symlink, a folder, a FIFO, a missing file)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            return None
        digest = hashlib.sha256()
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _name_error(name: Any) -> str | None:
    """Why ``name`` cannot be a manifest entry (None: it can)."""
    if not isinstance(name, str) or not name or len(name) > 255:
        return "not a file name"
    if name in (".", "..") or "/" in name or "\\" in name or "\0" in name or os.sep in name:
        return "not a plain name inside the folder"
    if name in (MANIFEST, JOURNAL) or name.startswith((STAGING_PREFIX, _swap.TWIN_PREFIX)) \
            or _LEFTOVER.match(name):
        return "one of refshade's own bookkeeping names"
    return None


# -- single files ----------------------------------------------------------------------

def image_is_ours(path: Path) -> bool:
    from ..image import written_by_refshade

    return path.suffix.lower() != ".npy" and written_by_refshade(path)


XML_MARK = "<?refshade written-by=\"refshade\"?>"
"""The processing instruction every XML report of refshade's carries right after the XML
declaration: how refshade recognises its own XML."""
_XML_HEAD = re.compile(rb"^(\xef\xbb\xbf)?<\?xml[^>]{0,200}\?>\s{0,8}<\?refshade\s")


def report_is_ours(path: Path) -> bool:
    """A JSON document whose top level holds ``"written_by": "refshade"``, or an XML file
    whose second node is refshade's processing instruction."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return False
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_REPORT_BYTES:
            return False
        head = f.read(512)
        if _XML_HEAD.match(head):
            return True
        try:
            document = json.loads(head + f.read())
        except (ValueError, RecursionError):
            return False
    return isinstance(document, dict) and document.get("written_by") == "refshade"


def _check_file(path: Path, flag: str, ours: ReplaceIf, kinds: tuple[str, ...] | None) -> Path:
    text = f"{flag}: {path}" if flag else str(path)
    if str(path).endswith(("/", os.sep)) or path.is_dir():
        raise OutputError(f"{text}: is a folder; give a file name")
    if kinds is not None and path.suffix.lower() not in kinds:
        raise OutputError(f"{text}: refshade writes {', '.join(kinds)} images; "
                          f"{path.suffix or 'no extension'} is not one of them")
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"{text}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{text}: the folder {parent} is not writable")
    if os.path.lexists(path):
        if path.suffix.lower() == ".npy" and kinds is not None:
            raise OutputError(f"{text}: exists; a .npy cannot record that refshade wrote it, so "
                              "refshade never replaces one (choose another name, or remove it yourself)")
        if not (is_plain_file(path) and ours(path)):
            raise OutputError(f"{text}: exists and refshade did not write it; it is left alone "
                              "(choose another name, or remove it yourself)")
    return path


def check_output_file(path: Path, flag: str = "") -> Path:
    """Refuse, in one line naming ``path``, an output image refshade should not write."""
    return _check_file(Path(path), flag, image_is_ours, IMAGE_SUFFIXES)


def check_report_file(path: Path, flag: str) -> Path:
    """Refuse, naming ``flag`` and ``path``, a JSON or XML report that would replace a user's file."""
    return _check_file(Path(path), flag, report_is_ours, None)


def publish_files(writers: dict[Path, Callable[[Path], Any]], *, flags: dict[Path, str] | None = None
                  ) -> list[Path]:
    """Write each file with ``writers[path](staged_path)``, all of them before any takes
    its place, each then replacing only a file of refshade's (judged at the move).

    A failure while writing (a full disk) leaves every target as it was."""
    if not writers:
        return []
    flags = flags or {}
    stagings: dict[Path, Path] = {}
    try:
        staged: dict[Path, Path] = {}
        for target in writers:
            parent = target.parent
            if parent not in stagings:
                stagings[parent] = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=parent))
            staged[target] = stagings[parent] / f"{len(staged)}{target.suffix}"
            writers[target](staged[target])
        for target, new in staged.items():
            ours = report_is_ours if target.suffix.lower() in (".json", ".xml") else image_is_ours
            os.chmod(new, 0o666 & ~_umask())
            try:
                aside = move_into(new, target, ours, _aside(stagings[target.parent], target.name))
            except ReplaceRefused as exc:
                flag = flags.get(target, "")
                raise OutputError(f"{flag + ': ' if flag else ''}{target}: {exc.strerror}") from None
            if aside is not None:
                aside.unlink()
    finally:
        for folder in stagings.values():
            shutil.rmtree(folder, ignore_errors=True)
    return list(writers)


def write_text_file(path: Path, text: str, flag: str = "") -> Path:
    """``text`` (UTF-8) to ``path`` through :func:`publish_files`."""
    publish_files({path: lambda staged: staged.write_text(text, encoding="utf-8")},
                  flags={path: flag})
    return path


def finite_json(data: Any, path: str = "", found: list[str] | None = None) -> Any:
    """``data`` with every NaN or infinite float as None (JSON has no such numbers: ``jq``
    and ``JSON.parse`` refuse ``Infinity``); ``found`` collects where."""
    if isinstance(data, float) and not math.isfinite(data):
        if found is not None:
            found.append(path or "(the value)")
        return None
    if isinstance(data, dict):
        return {k: finite_json(v, f"{path}.{k}" if path else str(k), found) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite_json(v, f"{path}[{i}]", found) for i, v in enumerate(data)]
    return data


def json_text(data: Any) -> str:
    """JSON for people as well as machines: indented, each list of plain values (a vector, a
    matrix row) on one line. Always valid JSON: a non-finite number is written as null, and
    a top-level object says where under ``non_finite_as_null``."""
    found: list[str] = []
    data = finite_json(data, found=found)
    if found and isinstance(data, dict):
        data["non_finite_as_null"] = found
    text = json.dumps(data, indent=1, allow_nan=False)
    return re.sub(r"\[([^\[\]{}\"]*)\]", lambda m: "[" + re.sub(r"\s+", " ", m.group(1)).strip() + "]",
                  text) + "\n"


# -- output folders --------------------------------------------------------------------

def _aside(staging: Path, name: str) -> Path:
    """Where a file being replaced waits, inside the staging folder (apart from the staged
    files, whose names are plain)."""
    folder = staging / ".aside"
    folder.mkdir(exist_ok=True)
    return folder / name


class OutputFolder:
    """A folder the tools may write into (see the module docstring).

    Use it through :func:`building`, or ``with folder.locked(): ...`` around
    :meth:`check`, :meth:`stage` and :meth:`publish`.
    """

    def __init__(self, path: Path, *, force: bool = False):
        self.path, self.force = Path(path), force
        self.manifest: dict[str, dict[str, str]] = {}
        self._lock_fd: int | None = None
        self._twin_fds: list[int] = []
        self.created = False
        self.committed = False

    # the lock and what an interrupted run left

    @contextlib.contextmanager
    def locked(self, *, create: bool = True) -> Iterator[OutputFolder]:
        """Hold the folder (made if ``create`` and missing) for this run: another run that
        tries is refused at once. Leftovers of an interrupted run are finished or undone."""
        self._refuse_non_folder()
        if not self.path.exists():
            if not create:
                yield self
                return
            try:
                self.path.mkdir()
            except FileExistsError:
                pass
            except OSError as exc:
                raise OutputError(f"{self.path}: cannot make the folder ({exc.strerror})") from None
            else:
                self.created = True
        fd = self._lock_current()
        self._lock_fd = fd
        try:
            self.recover()
            yield self
        finally:
            self._lock_fd = None
            for held in [fd, *self._twin_fds]:
                os.close(held)
            self._twin_fds = []

    def _lock_current(self) -> int:
        """The lock on the folder now at the path. A publish swaps a new folder in under the
        same name, so a lock taken on a folder that was swapped out meanwhile is let go and
        taken again on the one that is there."""
        for _ in range(8):
            self._refuse_non_folder()
            fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise OutputError(f"{self.path}: another refshade run is writing this "
                                      "folder; run again when it has finished") from None
                raise
            held, there = os.fstat(fd), os.lstat(self.path)
            if (held.st_dev, held.st_ino) == (there.st_dev, there.st_ino):
                return fd
            os.close(fd)
        raise OutputError(f"{self.path}: another refshade run is writing this folder; "
                          "run again when it has finished")

    def _refuse_non_folder(self) -> None:
        if os.path.islink(self.path):
            raise OutputError(f"{self.path}: is a symlink; give the folder itself")
        if self.path.exists() and not self.path.is_dir():
            raise OutputError(f"{self.path}: is a file, not a folder")
        if not self.path.exists() and not self.path.parent.is_dir():
            raise OutputError(f"{self.path}: the folder {self.path.parent} does not exist")

    def _read_manifest(self, folder: Path | None = None) -> dict[str, dict[str, str]]:
        marker = (folder or self.path) / MANIFEST
        if not os.path.lexists(marker):
            return {}
        refused = OutputError(f"{self.path}: its {MANIFEST} is not refshade's; the folder is left alone")
        if not is_plain_file(marker) or marker.stat().st_size > MAX_MANIFEST_BYTES:
            raise refused
        try:
            data = json.loads(marker.read_bytes())
            if data.get("written_by") != "refshade":
                raise refused
            files = data["files"]
            manifest = {}
            for name, entry in files.items():
                sha, tool = entry["sha256"], entry["tool"]
                if _name_error(name) or not isinstance(sha, str) or not isinstance(tool, str) \
                        or not (sha == "" or _SHA256.match(sha)):
                    raise refused
                manifest[name] = {"sha256": sha, "tool": tool}
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
            raise refused from None
        return manifest

    def _save_manifest(self) -> None:
        from .._files import atomic_write

        with atomic_write(self.path / MANIFEST, "w") as f:
            json.dump({"written_by": "refshade", "files": dict(sorted(self.manifest.items()))},
                      f, indent=1)
            f.write("\n")

    def _is_recorded(self, name: str) -> bool:
        """``name`` holds the bytes the manifest recorded for it."""
        recorded = self.manifest.get(name, {}).get("sha256", "")
        return bool(recorded) and _digest_file(self.path / name) == recorded

    def recover(self) -> None:
        """Finish a publish whose journal was written, undo one whose was not, and remove
        the temporary and aside files of refshade's own writes."""
        if not self.path.is_dir():
            return
        self.manifest = self._read_manifest()
        journal = self.path / JOURNAL
        if os.path.lexists(journal):
            plan = self._read_journal(journal)
            if plan is not None:
                self._apply(plan, recovering=True)
            with contextlib.suppress(FileNotFoundError):
                journal.unlink()
        for twin in _swap.twins_of(self.path):
            self._clear_twin(twin)
        with os.scandir(self.path) as entries:
            for entry in entries:
                if entry.name.startswith(STAGING_PREFIX) and entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(entry.path, ignore_errors=True)
                    continue
                match = _LEFTOVER.match(entry.name)
                if match is None or not entry.is_file(follow_symlinks=False):
                    continue
                name = match.group("name") or match.group("old")
                if match.group("name") and (name in self.manifest or name == MANIFEST):
                    os.unlink(entry.path)          # a write of refshade's that never finished
                elif match.group("old") and name in self.manifest:
                    self._settle_aside(name, Path(entry.path))

    def _clear_twin(self, twin: Path) -> None:
        """Empty a twin an interrupted publish left (the folder's next version not yet
        swapped in, or its old one swapped out): what the folder holds as the same file, or
        what either version's manifest recorded, goes; anything else returns to the folder
        or stays in the twin (see :mod:`refshade.tools._swap`). A twin another user owns is
        not refshade's (planted by someone who may write the parent folder but not this
        one): it is left alone, and nothing of it enters the folder."""
        try:
            fd = os.open(twin, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        except OSError:
            return
        if os.fstat(fd).st_uid != os.geteuid():
            os.close(fd)
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return                                  # (a run still building it)
        try:
            try:
                recorded = [self.manifest, self._read_manifest(twin)]
            except OutputError:
                recorded = [self.manifest]

            def refshades(path: Path, name: str) -> bool:
                digest = _digest_file(path)
                return any(m.get(name, {}).get("sha256") == digest for m in recorded)

            _swap.clear(twin, self.path, refshades, (MANIFEST, JOURNAL), STAGING_PREFIX)
        finally:
            os.close(fd)

    def _settle_aside(self, name: str, aside: Path) -> None:
        """An aside copy left by a kill during a move: refshade's old bytes are removed; any
        other bytes go back under their name if it is free (else they stay, as the user's)."""
        target = self.path / name
        if _digest_file(aside) == self.manifest[name]["sha256"] and os.path.lexists(target):
            aside.unlink()
            return
        if not os.path.lexists(target):
            with contextlib.suppress(OSError):
                os.link(aside, target, follow_symlinks=False)
                aside.unlink()

    def _read_journal(self, journal: Path) -> dict[str, Any] | None:
        plan: Any = None
        try:
            plan = json.loads(journal.read_bytes()) if is_plain_file(journal) else None
            staging = plan["staging"]
            ok = (isinstance(staging, str) and staging.startswith(STAGING_PREFIX)
                  and _name_error(staging) is not None and "/" not in staging
                  and all(_name_error(n) is None and isinstance(s, str) and _SHA256.match(s)
                          for n, s in plan["files"].items())
                  and all(_name_error(n) is None for n in plan["stale"])
                  and isinstance(plan["tool"], str))
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            ok = False
        return plan if ok else None

    # refusing before any work

    def _theirs(self, enough: int = 4) -> list[str]:
        """Up to ``enough`` entries refshade did not write: names the manifest does not list
        (or lists but whose bytes changed, or that became symlinks), and folders without a
        manifest of their own (one level deep: the tools write flat)."""
        found = []
        with os.scandir(self.path) as entries:
            for entry in entries:
                if entry.name in (MANIFEST, JOURNAL) or (
                        entry.name.startswith((STAGING_PREFIX, _swap.TWIN_PREFIX))
                        and entry.is_dir(follow_symlinks=False)):
                    continue
                if entry.name in self.manifest and entry.is_file(follow_symlinks=False):
                    continue
                if entry.is_dir(follow_symlinks=False) and is_plain_file(Path(entry.path, MANIFEST)):
                    continue
                found.append(entry.name)
                if len(found) >= enough:
                    break
        return sorted(found)

    def check(self, names: Iterable[str] = ()) -> None:
        """Refuse (OutputError) a folder that is not refshade's, or a clash with a user's file
        (a name refshade would write that is not refshade's, or was changed since)."""
        self._refuse_non_folder()
        if not self.path.exists():
            return
        self.manifest = self._read_manifest()
        theirs = self._theirs()
        if theirs and not self.force:
            shown = ", ".join(theirs[:3]) + (" and more" if len(theirs) > 3 else "")
            raise OutputError(f"{self.path}: holds files refshade did not write ({shown}); write "
                              "to a new or empty folder, or add --force to write beside them "
                              "(nothing of yours is replaced or deleted)")
        for name in sorted(names):
            error = _name_error(name)
            if error:
                raise OutputError(f"{self.path}: {name!r}: {error}")
            target = self.path / name
            if not os.path.lexists(target):
                continue
            if name not in self.manifest:
                raise OutputError(f"{target}: is not refshade's and would be replaced; it is left "
                                  "alone (remove it yourself or write elsewhere)")
            if not self._is_recorded(name):
                raise OutputError(f"{target}: was changed since refshade wrote it; it is left alone "
                                  "(remove it yourself or write elsewhere)")

    # building and publishing

    def stage(self) -> Path:
        """A new hidden staging folder inside this one (see the module docstring)."""
        return Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.path))

    def publish(self, staging: Path, tool: str, *, adding: bool = False) -> list[Path]:
        """Move every file of ``staging`` in, all or nothing, and remove what an earlier run
        of the same tool wrote and this one did not, if it is still as refshade left it
        (``adding``: keep them; the run adds files one at a time)."""
        if self._lock_fd is None:
            raise RuntimeError("OutputFolder.publish outside OutputFolder.locked()")
        names = sorted(p.name for p in staging.iterdir() if is_plain_file(p))
        self.check(names)
        plan = {"staging": staging.name, "tool": tool,
                "files": {n: _digest_file(staging / n) for n in names},
                "stale": [] if adding else sorted(n for n, e in self.manifest.items()
                                                  if e["tool"] == tool and n not in names)}
        if not adding:
            try:
                self._publish_by_exchange(staging, plan)
            except _swap.CannotExchange:
                pass                                  # the journal's way, below
            else:
                shutil.rmtree(staging, ignore_errors=True)
                return [self.path / n for n in names]
        from .._files import atomic_write

        with atomic_write(self.path / JOURNAL, "w") as f:
            json.dump(plan, f)
        # from here the publish is decided: an interruption leaves the journal and the
        # staged files for the next run to finish
        self.committed = True
        self._apply(plan, recovering=False)
        (self.path / JOURNAL).unlink()
        shutil.rmtree(staging, ignore_errors=True)
        return [self.path / n for n in names]

    def _publish_by_exchange(self, staging: Path, plan: dict[str, Any]) -> None:
        """Publish ``plan`` in one step: the folder's next version built in a twin beside it
        (the entries that stay as hard links, the staged files moved in, the manifest
        first), swapped in with one ``renameat2(RENAME_EXCHANGE)``, the old version then
        emptied (:mod:`refshade.tools._swap`). CannotExchange: nothing visible changed and
        the staged files are back in ``staging``."""
        if not _swap.available():
            raise _swap.CannotExchange(errno.ENOSYS, "no renameat2", str(self.path))
        twin = _swap.new_twin(self.path)
        fd = os.open(twin, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        self._twin_fds.append(fd)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)       # held until this run ends
        files, stale = plan["files"], set(plan["stale"])
        manifest = {n: e for n, e in self.manifest.items() if n not in stale}
        manifest.update({n: {"sha256": sha, "tool": plan["tool"]} for n, sha in files.items()})
        gone = {n for n in stale if self._is_recorded(n)}   # a stale file the user changed stays
        moved: list[str] = []
        exchanged = False
        try:
            with open(twin / MANIFEST, "x", encoding="utf-8") as f:
                json.dump({"written_by": "refshade", "files": dict(sorted(manifest.items()))},
                          f, indent=1)
                f.write("\n")
            os.chmod(twin / MANIFEST, 0o666 & ~_umask())
            budget = [_swap.MAX_ENTRIES]
            with os.scandir(self.path) as entries:
                staying = [e.name for e in entries if e.name not in files and e.name not in gone
                           and e.name not in (MANIFEST, JOURNAL)
                           and not e.name.startswith((STAGING_PREFIX, _swap.TWIN_PREFIX))]
            for name in staying:
                _swap.link_tree(self.path / name, twin / name, budget)
            for name in files:
                os.rename(staging / name, twin / name)
                moved.append(name)
            os.chmod(twin, stat.S_IMODE(os.stat(self.path).st_mode))
            for name in files:
                if os.path.lexists(self.path / name) and not self._is_recorded(name):
                    raise OutputError(f"{self.path / name}: was changed while refshade was "
                                      "writing this folder; it is left alone and nothing was "
                                      "published")
            _swap.exchange(twin, self.path)
            exchanged = True
        except OSError as exc:
            if isinstance(exc, _swap.CannotExchange):
                raise
            raise _swap.CannotExchange(exc.errno, exc.strerror, str(twin)) from None
        finally:
            if not exchanged:
                for name in moved:
                    with contextlib.suppress(OSError):
                        os.rename(twin / name, staging / name)
                _swap.clear(twin, self.path, own_files=(MANIFEST,))
        self.committed = True
        old = {"files": self.manifest}
        self.manifest = manifest

        def recorded_before(path: Path, name: str) -> bool:
            sha = old["files"].get(name, {}).get("sha256", "")
            return bool(sha) and _digest_file(path) == sha

        _swap.clear(twin, self.path, recorded_before, (MANIFEST, JOURNAL), STAGING_PREFIX)

    def _apply(self, plan: dict[str, Any], *, recovering: bool) -> None:
        """Carry out a journal: move the staged files in (each replacing only refshade's
        recorded bytes), delete the stale files that are still refshade's, save the manifest.
        A refusal on a first run moves back what it had moved; on recovery the names that
        cannot be finished are left as they are."""
        staging = self.path / plan["staging"]
        done: list[tuple[str, Path | None]] = []
        for name, sha in plan["files"].items():
            target, new = self.path / name, staging / name
            if _digest_file(target) == sha:
                self.manifest[name] = {"sha256": sha, "tool": plan["tool"]}
                continue
            if not is_plain_file(new) or _digest_file(new) != sha:
                continue                              # (recovery) nothing left to move
            recorded = self.manifest.get(name, {}).get("sha256", "")

            def still_recorded(p: Path, r: str = recorded) -> bool:
                return bool(r) and _digest_file(p) == r

            try:
                aside = move_into(new, target, still_recorded, _aside(staging, name))
            except ReplaceRefused:
                if recovering:
                    continue
                self._undo(done)
                (self.path / JOURNAL).unlink(missing_ok=True)
                self.committed = False
                raise OutputError(f"{target}: was changed while refshade was writing this folder; "
                                  "it is left alone and nothing was published") from None
            done.append((name, aside))
            self.manifest[name] = {"sha256": sha, "tool": plan["tool"]}
        for name in plan["stale"]:
            recorded = self.manifest.get(name, {}).get("sha256", "")
            target = self.path / name
            if recorded and os.path.lexists(target):
                aside = _aside(staging, name) if staging.is_dir() else \
                    self.path / f".{name}.{os.urandom(4).hex()}.old"
                try:
                    os.rename(target, aside)
                except OSError:
                    continue
                if _digest_file(aside) == recorded:
                    aside.unlink()
                else:                                 # changed by the user: theirs now
                    with contextlib.suppress(OSError):
                        os.link(aside, target, follow_symlinks=False)
                        aside.unlink()
            self.manifest.pop(name, None)
        self._save_manifest()

    def _undo(self, done: list[tuple[str, Path | None]]) -> None:
        for name, aside in reversed(done):
            target = self.path / name
            with contextlib.suppress(OSError):
                target.unlink()
                if aside is not None:
                    os.link(aside, target, follow_symlinks=False)
                    aside.unlink()


def add_file(out: Path, name: str, save: Callable[[Path], Any], tool: str) -> Path:
    """One file ``name`` into the output folder ``out``, written by ``save(staged_path)``
    and published as :meth:`OutputFolder.publish` publishes (the folder's other files of
    ``tool`` are kept)."""
    folder = OutputFolder(out)
    with folder.locked():
        folder.check([name])
        staging = folder.stage()
        try:
            save(staging / name)
            [written] = folder.publish(staging, tool, adding=True)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return written


@contextlib.contextmanager
def building(out: Path, tool: str, *, force: bool = False) -> Iterator[Path]:
    """Build ``tool``'s outputs in a staging folder, then publish them into ``out``.

    ``out`` is locked and checked before the work starts and changed only once the work is
    finished: an interrupted or failed build leaves it as it was (a folder this run made is
    removed again)."""
    folder = OutputFolder(out, force=force)
    with folder.locked():
        folder.check()
        staging = folder.stage()
        try:
            yield staging
            folder.publish(staging, tool)
        except BaseException:
            if folder.committed:
                raise                                    # the next run finishes the publish
            shutil.rmtree(staging, ignore_errors=True)
            if folder.created:
                with contextlib.suppress(OSError):
                    folder.path.rmdir()              # only if still empty
            raise
