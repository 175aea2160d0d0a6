"""The output folder never changes a file refshade did not write (issue 23, data loss)."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import xml.etree.ElementTree as ET

import pytest

from refshade.tools import _swap, outputs
from refshade.tools.outputs import MANIFEST, OutputError, OutputFolder, add_file, building


@pytest.fixture(autouse=True, params=["exchange", "journal"])
def publish_way(request, monkeypatch):
    """Every folder promise holds both ways a folder is published: swapped in whole (Linux's
    renameat2) and, where that cannot be, file by file behind the journal."""
    if request.param == "journal":
        monkeypatch.setattr(_swap, "_CALL", [None])
    elif not _swap.available():
        pytest.skip("renameat2 is not available here")
    return request.param


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def publish(folder, files: dict[str, bytes], tool: str = "report", **options):
    with building(folder, tool, **options) as staging:
        for name, data in files.items():
            (staging / name).write_bytes(data)


def plant_manifest(folder, files: dict[str, str]):
    folder.mkdir(exist_ok=True)
    (folder / MANIFEST).write_text(json.dumps({
        "written_by": "refshade",
        "files": {name: {"sha256": digest, "tool": "report"} for name, digest in files.items()}}))


@pytest.mark.parametrize("entry", ["../victim.txt", "ABSOLUTE", "sub/../../victim.txt", "..", "a\\b"])
def test_a_planted_manifest_cannot_name_a_file_outside_the_folder(tmp_path, entry):
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"precious")
    name = str(victim) if entry == "ABSOLUTE" else entry
    plant_manifest(tmp_path / "out", {name: sha(b"precious")})
    with pytest.raises(OutputError, match="not refshade's"):
        publish(tmp_path / "out", {"index.html": b"new"})
    assert victim.read_bytes() == b"precious"


def test_a_file_refshade_wrote_and_the_user_edited_is_never_replaced(tmp_path):
    out = tmp_path / "out"
    publish(out, {"index.html": b"v1", "a.png": b"v1"})
    (out / "index.html").write_bytes(b"my notes")
    with pytest.raises(OutputError, match="changed since refshade wrote it"):
        publish(out, {"index.html": b"v2", "a.png": b"v2"})
    assert (out / "index.html").read_bytes() == b"my notes"
    assert (out / "a.png").read_bytes() == b"v1"                # all or nothing


def test_an_edited_stale_file_is_left_and_an_unedited_one_removed(tmp_path):
    out = tmp_path / "out"
    publish(out, {"index.html": b"v1", "old.png": b"v1", "edited.png": b"v1"})
    (out / "edited.png").write_bytes(b"mine now")
    publish(out, {"index.html": b"v2"}, force=True)
    assert not (out / "old.png").exists()
    assert (out / "edited.png").read_bytes() == b"mine now"
    assert "edited.png" not in json.loads((out / MANIFEST).read_text())["files"]


def test_a_symlink_in_place_of_a_recorded_file_is_neither_followed_nor_replaced(tmp_path):
    out = tmp_path / "out"
    publish(out, {"index.html": b"v1"})
    secret = tmp_path / "secret"
    secret.write_bytes(b"v1")
    (out / "index.html").unlink()
    (out / "index.html").symlink_to(secret)
    with pytest.raises(OutputError):
        publish(out, {"index.html": b"v2"})
    assert secret.read_bytes() == b"v1" and (out / "index.html").is_symlink()


def test_two_runs_into_one_folder_cannot_interleave(tmp_path):
    out = tmp_path / "out"
    with OutputFolder(out).locked(), pytest.raises(OutputError, match="another refshade run"):
        publish(out, {"index.html": b"second"})


def test_an_interrupted_write_leaves_nothing_that_refuses_the_next_run(tmp_path):
    out = tmp_path / "out"
    publish(out, {"index.html": b"v1"})
    (out / ".index.html.abcd1234.tmp").write_bytes(b"half")         # a kill during atomic_write
    (out / f"{outputs.STAGING_PREFIX}x1y2z3").mkdir()                # a kill during the build
    (out / f"{outputs.STAGING_PREFIX}x1y2z3" / "index.html").write_bytes(b"half")
    publish(out, {"index.html": b"v2"})
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "index.html"]
    assert (out / "index.html").read_bytes() == b"v2"


def test_a_failed_build_leaves_the_folder_and_the_temporary_folder_as_they_were(tmp_path):
    out = tmp_path / "out"
    publish(out, {"index.html": b"v1"})
    before = set(os.listdir(tempfile.gettempdir()))
    with pytest.raises(RuntimeError), building(out, "report") as staging:
        (staging / "index.html").write_bytes(b"v2")
        raise RuntimeError("the render failed")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "index.html"]
    assert (out / "index.html").read_bytes() == b"v1"
    assert set(os.listdir(tempfile.gettempdir())) - before == set()
    with pytest.raises(RuntimeError), building(tmp_path / "new", "report"):
        raise RuntimeError("the render failed")
    assert not (tmp_path / "new").exists()                # the folder it made is gone again


def test_a_publish_killed_after_its_journal_is_finished_by_the_next_run(tmp_path, monkeypatch,
                                                                       publish_way):
    if publish_way == "exchange":
        pytest.skip("the journal's way only")
    out = tmp_path / "out"
    publish(out, {"a.png": b"a1", "b.png": b"b1", "c.png": b"c1"})
    real, moved = outputs.move_into, []

    def dies_after_one(*args, **kwargs):
        if moved:
            raise KeyboardInterrupt                      # stands for kill -9 mid-publish
        moved.append(args[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(outputs, "move_into", dies_after_one)
    with pytest.raises(KeyboardInterrupt):
        publish(out, {"a.png": b"a2", "b.png": b"b2", "c.png": b"c2"})
    monkeypatch.setattr(outputs, "move_into", real)
    with OutputFolder(out).locked():                     # what the next run does first
        pass
    assert {n: (out / n).read_bytes() for n in ("a.png", "b.png", "c.png")} == {
        "a.png": b"a2", "b.png": b"b2", "c.png": b"c2"}
    publish(out, {"a.png": b"a3"})                       # and the next run succeeds
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "a.png"]


def test_generate_adds_files_one_at_a_time_and_accepts_its_own_folder_again(tmp_path):
    out = tmp_path / "refs"
    add_file(out, "one.npz", lambda p: p.write_bytes(b"1"), "pytest-generate")
    add_file(out, "two.npz", lambda p: p.write_bytes(b"2"), "pytest-generate")
    OutputFolder(out).check()                            # a second session: its own folder
    add_file(out, "one.npz", lambda p: p.write_bytes(b"1b"), "pytest-generate")
    assert (out / "one.npz").read_bytes() == b"1b" and (out / "two.npz").read_bytes() == b"2"


# -- single files ---------------------------------------------------------------------

MARKED = "notes mentioning that this was written by refshade\n" * 3


@pytest.mark.parametrize("suffix", [".md", ".json", ".xml"])
def test_a_report_file_is_refshade_s_only_by_its_structured_marker(tmp_path, suffix):
    notes = tmp_path / f"notes{suffix}"
    notes.write_text(MARKED)
    with pytest.raises(OutputError, match="refshade did not write it"):
        outputs.check_report_file(notes, "--json")
    with pytest.raises(OutputError):
        outputs.write_text_file(notes, '{"written_by": "refshade"}\n', "--json")
    assert notes.read_text() == MARKED
    ours = tmp_path / f"ours{suffix}"
    ours.write_text('{"written_by": "refshade", "x": 1}\n')
    outputs.check_report_file(ours, "--json")


def test_a_file_created_while_the_output_is_being_written_is_left_alone(tmp_path):
    target = tmp_path / "die.png"

    def render_then_someone_writes(staged):
        staged.write_bytes(b"refshade's image")
        target.write_bytes(b"the user's")                # appears during the render

    with pytest.raises(OutputError, match="did not write it"):
        outputs.publish_files({target: render_then_someone_writes})
    assert target.read_bytes() == b"the user's"
    assert [p.name for p in tmp_path.iterdir()] == ["die.png"]       # no staging left


def test_files_that_go_together_are_all_written_or_none(tmp_path):
    import errno

    targets = [tmp_path / f"die.{n}.npy" for n in range(7)]

    def writer(i):
        def write(staged):
            if i == 5:
                raise OSError(errno.ENOSPC, "No space left on device")
            staged.write_bytes(b"x")
        return write

    with pytest.raises(OSError):
        outputs.publish_files({t: writer(i) for i, t in enumerate(targets)})
    assert list(tmp_path.iterdir()) == []


def test_case_names_become_distinct_folder_names():
    names = outputs.unique_names(["die run", "die-run", "die", "Die", "../x", "\x1b[31mred"])
    assert len({n.lower() for n in names}) == len(names)
    assert all("/" not in n and not n.startswith(".") and n.isprintable() for n in names)
    assert names[2] == "die-" + hashlib.sha256(b"die").hexdigest()[:8]   # "Die" clashes with it


def test_junit_with_hostile_case_names_is_well_formed_and_marked(tmp_path):
    from refshade.tools.batch import Batch, Case, case_line, junit_bytes

    case = Case("die\x1b]0;pwned\x07\x00run", None, tmp_path / "x.png", {}, "case[0]",
                error="cannot read \x1b[2J")
    batch = Batch(tmp_path / "cases.toml", [case])
    data = junit_bytes(batch)
    root = ET.fromstring(data)                          # well-formed XML 1.0
    assert root.find(".//testcase").get("name") == "die\\x1b]0;pwned\\x07\\x00run"
    assert "\x1b" not in case_line(case)
    path = tmp_path / "check.xml"
    path.write_bytes(data)
    assert outputs.report_is_ours(path)
