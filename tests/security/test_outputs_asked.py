"""Outputs written whole or not at all, under names that cannot collide, and only where asked
(issue 36, items 11 to 14)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.tools.export import export_suite

from helpers import one_error_line, run, small_scene

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def test_a_suite_with_a_refused_scene_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENES / "check" / "die.toml").read_text() + "\n[objects.oops]\n")
    rc, _, err = run(capsys, "suite", "export", tmp_path / "suite", SCENES / "check" / "die.toml", bad)
    assert rc == 2 and "bad.toml" in one_error_line(err)
    assert not (tmp_path / "suite").exists()


def test_a_suite_whose_case_fails_midway_publishes_no_case(tmp_path, monkeypatch):
    """Item 11: the second case's export fails after the first was written: neither is in
    the folder, nor ``cases.toml``."""
    from refshade.tools import export as module

    real, calls = module._write_export, []

    def failing_second(scene, tmp, source, overrides):
        calls.append(source)
        if len(calls) == 2:
            raise OSError("disk full")
        real(scene, tmp, source, overrides)

    monkeypatch.setattr(module, "_write_export", failing_second)
    with pytest.raises(OSError):
        export_suite(tmp_path / "suite", [SCENES / "check" / "die.toml", SCENES / "check" / "backlit.toml"])
    assert len(calls) == 2
    assert _files(tmp_path / "suite") == []


def test_a_users_file_named_renders_is_refused_before_anything_is_written(tmp_path, capsys):
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "renders").write_text("mine")
    rc, _, err = run(capsys, "suite", "export", suite, SCENES / "check" / "die.toml", "--force")
    assert rc == 2 and "renders" in one_error_line(err)
    assert _files(suite) == ["renders"] and (suite / "renders").read_text() == "mine"


def test_scenes_of_one_name_from_two_folders_get_two_cases(tmp_path, capsys):
    """Item 13: ``x/check/die.toml`` and ``y/check/die.toml`` (a traceback before)."""
    paths = []
    for top in ("x", "y"):
        (tmp_path / top / "check").mkdir(parents=True)
        path = tmp_path / top / "check" / "die.toml"
        path.write_text((SCENES / "check" / "die.toml").read_text())
        paths.append(path)
    rc, out, err = run(capsys, "suite", "export", tmp_path / "suite", *paths)
    assert rc == 0, err
    cases = sorted(p.name for p in (tmp_path / "suite").iterdir()
                   if p.is_dir() and p.name != "renders")
    assert len(cases) == 2 and all(c.startswith("check-die-") for c in cases)
    # the same file twice is the user's mistake: one line
    rc, _, err = run(capsys, "suite", "export", tmp_path / "again", paths[0], paths[0])
    assert rc == 2 and "given twice" in one_error_line(err)


def test_a_case_named_index_html_does_not_take_the_summarys_name(tmp_path, capsys):
    """Item 12: the case's folder gets another name; the summary is written."""
    pytest.importorskip("jinja2")
    scene = small_scene(tmp_path)
    refshade.save_image(refshade.render(scene), tmp_path / "right.png")
    (tmp_path / "cases.toml").write_text(
        '[[case]]\nname = "index.html"\nscene = "small.toml"\nimage = "right.png"\n'
        '[[case]]\nname = "INDEX.HTML"\nscene = "small.toml"\nimage = "right.png"\n')
    rc, out, err = run(capsys, "check", "--manifest", tmp_path / "cases.toml", "--results", tmp_path / "res")
    assert rc == 0, out + err
    index = tmp_path / "res" / "index.html"
    assert index.is_file() and "2 checks" in index.read_text()
    folders = [p.name for p in (tmp_path / "res").iterdir() if p.is_dir()]
    assert len(folders) == 2 and all(f.lower() != "index.html" for f in folders)


def test_a_failing_check_writes_nothing_unasked_and_says_how(tmp_path, capsys):
    """Item 14: no ``IMAGE.refshade-diff.png`` beside the user's image, with or without -q;
    the text names --diff."""
    scene = small_scene(tmp_path)
    image = tmp_path / "images" / "mine.png"
    image.parent.mkdir()
    refshade.save_image(np.clip(refshade.render(scene) * 1.2, 0, 1), image)
    for quiet in ((), ("-q",)):
        rc, out, err = run(capsys, "check", scene, image, *quiet)
        assert rc == 1
        assert _files(image.parent) == ["mine.png"]
        if not quiet:
            assert "--diff OUT.png" in out + err
    rc, out, _ = run(capsys, "check", scene, image, "--diff", tmp_path / "sheet.png")
    assert rc == 1 and (tmp_path / "sheet.png").is_file()
