"""Issue 36, item 15: a folder refshade publishes is entirely old or entirely new at every
instant, not only after the next run (its next version is swapped in whole with Linux's
renameat2(RENAME_EXCHANGE); elsewhere the journal's file-by-file publish stays)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from refshade.tools import _swap
from refshade.tools.outputs import JOURNAL, MANIFEST, OutputFolder, building

pytestmark = pytest.mark.skipif(not _swap.available(), reason="renameat2 is not available here")

FILES = 40
PUBLISHER = textwrap.dedent(f"""
    import sys, pathlib
    from refshade.tools.outputs import building
    out, version = pathlib.Path(sys.argv[1]), sys.argv[2]
    with building(out, "report") as staging:
        for i in range({FILES}):
            (staging / f"f{{i:02d}}.png").write_bytes(version.encode() * 2000)
    print("done", flush=True)
""")


def observe(out, seen: list, stop: threading.Event) -> None:
    """What someone reading the folder sees: its listing and every file, read through one
    handle on the folder (a reader that holds the folder sees one version of it). A read
    during which that folder was swapped out is not counted: the retired version is being
    emptied, and a reader who opens the folder again gets the new one."""
    while not stop.is_set():
        try:
            fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
        except OSError:
            continue
        try:
            names = os.listdir(fd)
            versions = set()
            for name in names:
                if name.endswith(".png"):
                    file = os.open(name, os.O_RDONLY, dir_fd=fd)
                    try:
                        versions.add(os.read(file, 3))
                    finally:
                        os.close(file)
            sample = (frozenset(versions), sum(n.endswith(".png") for n in names),
                      JOURNAL in names)
        except FileNotFoundError:
            sample = ("a file vanished while the folder was read", 0, False)
        try:
            held, there = os.fstat(fd), os.lstat(out)
            if (held.st_dev, held.st_ino) == (there.st_dev, there.st_ino):
                seen.append(sample)
        except FileNotFoundError:
            pass
        finally:
            os.close(fd)


def test_a_publish_killed_at_any_moment_shows_one_version_at_every_instant(tmp_path):
    """A reader watching the folder while publishes are killed at random moments never
    sees a mix of versions, a missing file or the journal; right after each kill (before
    any recovery) the folder is one version, and the next run removes the twin left beside
    it."""
    out = tmp_path / "out"
    publish = [sys.executable, "-c", PUBLISHER, str(out)]
    subprocess.run([*publish, "v00"], check=True, timeout=60)
    seen: list = []
    stop = threading.Event()
    watcher = threading.Thread(target=observe, args=(out, seen, stop), daemon=True)
    watcher.start()
    rng = random.Random(5)
    current = b"v00"
    try:
        for attempt in range(10):
            version = f"v{attempt + 1:02d}".encode()
            child = subprocess.Popen([*publish, version.decode()], stdout=subprocess.PIPE)
            time.sleep(rng.uniform(0.05, 0.6))                    # a kill -9 at a random moment
            child.send_signal(signal.SIGKILL)
            child.wait()
            found = {p.read_bytes()[:3] for p in out.iterdir() if p.suffix == ".png"}
            assert found in ({current}, {version}), (attempt, found)   # before any recovery
            current = found.pop()
            with OutputFolder(out).locked():                      # the next run's recovery
                pass
            assert not [p for p in tmp_path.iterdir() if p.name.startswith(_swap.TWIN_PREFIX)]
    finally:
        stop.set()
        watcher.join(10)
    assert len(seen) > 50                                   # the watcher did watch
    for versions, count, journal in seen:
        assert len(versions) == 1 and count == FILES and not journal, (versions, count, journal)
    assert sorted(os.listdir(out)) == [MANIFEST] + [f"f{i:02d}.png" for i in range(FILES)]


def test_the_users_files_and_folders_keep_their_inodes_through_a_publish(tmp_path):
    """With --force the user's files beside the output stay the very same files (an editor
    holding one open still writes the one the folder shows), their folders too, and the
    folder keeps its mode."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "drafts").mkdir()
    (out / "drafts" / "a.txt").write_text("draft")
    os.symlink("notes.txt", out / "link")
    out.chmod(0o750)
    before = {p: os.lstat(out / p).st_ino for p in ("notes.txt", "drafts/a.txt", "link")}
    for version in (b"1", b"2"):
        with building(out, "report", force=True) as staging:
            (staging / "index.html").write_bytes(version)
    assert {p: os.lstat(out / p).st_ino for p in before} == before
    assert (out / "notes.txt").read_text() == "mine" and os.readlink(out / "link") == "notes.txt"
    assert (out / "index.html").read_bytes() == b"2"
    assert oct(out.stat().st_mode & 0o777) == oct(0o750)
    assert sorted(os.listdir(tmp_path)) == ["out"]            # no twin left beside it


def test_what_appears_in_the_old_version_during_the_swap_is_kept(tmp_path):
    """Emptying the old version: a file the new one holds as the same inode goes, bytes
    refshade recorded go, a file only the old one has goes back into the folder, and one
    whose name the new version took stays in the twin (never deleted)."""
    new, old = tmp_path / "out", tmp_path / (_swap.twin_key(tmp_path / "out") + "x")
    new.mkdir()
    old.mkdir()
    (new / "kept.txt").write_text("same")
    os.link(new / "kept.txt", old / "kept.txt")
    (old / "report.png").write_bytes(b"refshade's old")
    (old / "late.txt").write_text("the user's, written during the swap")
    (old / "index.html").write_text("the user's edit")
    (new / "index.html").write_text("refshade's new")
    emptied = _swap.clear(old, new, lambda path, name: path.read_bytes() == b"refshade's old")
    assert not emptied and sorted(os.listdir(old)) == ["index.html"]
    assert (old / "index.html").read_text() == "the user's edit"
    assert (new / "late.txt").read_text() == "the user's, written during the swap"
    assert sorted(os.listdir(new)) == ["index.html", "kept.txt", "late.txt"]


def test_where_the_swap_cannot_be_made_the_journal_publishes(tmp_path, monkeypatch):
    """A parent folder refshade may not write (no twin beside it), or a link refused: the
    file-by-file publish, as before, with the same result."""
    out = tmp_path / "out"
    with building(out, "report") as staging:
        (staging / "a.png").write_bytes(b"1")

    def refused(folder):
        raise _swap.CannotExchange(13, "Permission denied", str(folder))

    monkeypatch.setattr(_swap, "new_twin", refused)
    with building(out, "report") as staging:
        (staging / "a.png").write_bytes(b"2")
        (staging / "b.png").write_bytes(b"2")
    assert (out / "a.png").read_bytes() == b"2" and (out / "b.png").read_bytes() == b"2"
    assert sorted(os.listdir(out)) == [MANIFEST, "a.png", "b.png"]


@pytest.mark.skipif(os.geteuid() != 0, reason="planting a folder of another user needs root")
def test_a_twin_planted_by_another_user_is_left_alone(tmp_path):
    """Someone who may write the parent folder plants a twin of the output folder with a
    file and a folder in it: the next run's recovery brings nothing of it into the folder
    (it is not refshade's) and does not touch it."""
    out = tmp_path / "out"
    with building(out, "report") as staging:
        (staging / "index.html").write_bytes(b"1")
    planted = tmp_path / (_swap.twin_key(out) + "planted")
    planted.mkdir()
    (planted / "evil.html").write_text("planted")
    (planted / "sub").mkdir()
    for path in (planted / "evil.html", planted / "sub", planted):
        os.chown(path, 54321, 54321)
    with building(out, "report") as staging:
        (staging / "index.html").write_bytes(b"2")
    assert sorted(os.listdir(out)) == [MANIFEST, "index.html"]
    assert sorted(os.listdir(planted)) == ["evil.html", "sub"]
