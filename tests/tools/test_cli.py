"""The command line with users' files: nothing lost, nothing half-written, one line per mistake."""

import hashlib
import io
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import refshade
from refshade.tools import cli

from helpers import SMALL, needs, one_error_line, run, small_scene

ROOT = Path(__file__).resolve().parents[2]

@pytest.fixture
def scene(tmp_path):
    return small_scene(tmp_path)


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# -- output folders ------------------------------------------------------------------------

def users_folder(tmp_path) -> Path:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("my notes\n")
    (folder / "scene.toml").write_text(SMALL)
    return folder


@pytest.mark.parametrize("command", [["figures"], ["sweep", "--quick", "--repeats", "1"]])
def test_a_folder_with_the_users_files_is_refused_and_left_alone(tmp_path, capsys, command):
    folder = users_folder(tmp_path)
    before = snapshot(folder)
    rc, _, err = run(capsys, *command, "-o", folder)
    assert rc == 2 and "--force" in one_error_line(err) and str(folder) in err
    assert snapshot(folder) == before


@needs("matplotlib")
def test_force_writes_beside_the_users_files_and_deletes_none(tmp_path, capsys):
    folder = users_folder(tmp_path)
    before = snapshot(folder)
    rc, _, err = run(capsys, "figures", "-o", folder, "--force", "-q")
    assert rc == 0, err
    after = snapshot(folder)
    assert {k: after[k] for k in before} == before                 # byte-identical
    assert "lecture-die.png" in after and "mach-bands.csv" in after


@needs("matplotlib")
def test_force_never_replaces_a_users_file_of_the_same_name(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "mach-bands.csv").write_text("the user's own table\n")
    rc, _, err = run(capsys, "figures", "-o", folder, "--force", "-q")
    assert rc == 2 and "mach-bands.csv" in one_error_line(err)
    assert (folder / "mach-bands.csv").read_text() == "the user's own table\n"
    assert sorted(p.name for p in folder.iterdir()) == ["mach-bands.csv"]


@needs("matplotlib")
def test_a_folder_refshade_made_is_written_again(tmp_path, capsys):
    folder = tmp_path / "out"
    assert run(capsys, "figures", "-o", folder, "-q")[0] == 0
    first = snapshot(folder)
    assert run(capsys, "figures", "-o", folder, "-q")[0] == 0
    assert set(snapshot(folder)) == set(first)


@pytest.mark.peers
def test_report_into_a_users_folder_leaves_every_file_byte_identical(tmp_path, capsys, scene):
    pytest.importorskip("jinja2")
    folder = users_folder(tmp_path)
    before = snapshot(folder)
    rc, _, err = run(capsys, "report", scene, "-o", folder)
    assert rc == 2 and "--force" in one_error_line(err)
    assert snapshot(folder) == before
    rc, _, err = run(capsys, "report", scene, "-o", folder, "--force", "-q")
    assert rc == 0, err
    after = snapshot(folder)
    assert {k: after[k] for k in before} == before and "index.html" in after
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "small.toml"]   # nothing beside


@pytest.mark.peers
def test_report_into_the_working_directory_is_one_line(tmp_path, capsys, scene, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(capsys, "report", scene, "-o", ".")
    assert rc == 2 and "--force" in one_error_line(err)


@pytest.mark.peers
def test_a_killed_report_leaves_the_folder_as_it_was(tmp_path, scene):
    pytest.importorskip("jinja2")
    folder = tmp_path / "report"
    subprocess.run([sys.executable, "-m", "refshade", "report", str(scene), "-o", str(folder), "-q"],
                   check=True, capture_output=True)
    before = snapshot(folder)
    many = [str(ROOT / "scenes" / "die.toml")] * 6
    child = subprocess.Popen([sys.executable, "-m", "refshade", "report", *many, "-o", str(folder),
                              "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(4.0)                       # well inside rendering the dies
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert snapshot(folder) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report", "small.toml"]


def test_help_shows_where_output_goes(capsys):
    for command in ("report", "sweep", "figures"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        out = capsys.readouterr().out
        assert "default:" in out and "working directory" in out


# -- output files --------------------------------------------------------------------------

def test_render_into_a_missing_folder_names_the_users_path(tmp_path, capsys, scene):
    target = tmp_path / "missing" / "dir" / "x.png"
    rc, _, err = run(capsys, "render", scene, "-o", target)
    line = one_error_line(err)
    assert rc == 2 and str(target) in line and ".tmp" not in line


def test_render_onto_a_folder_is_refused(tmp_path, capsys, scene):
    folder = tmp_path / "folder"
    folder.mkdir()
    rc, _, err = run(capsys, "render", scene, "-o", f"{folder}/")
    line = one_error_line(err)
    assert rc == 2 and "folder" in line and ".tmp" not in line
    assert list(folder.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == [
        "folder", "small.toml"]


@pytest.mark.parametrize("name", ["x.jpg", "x.tiff", "x", "x.PNG.txt"])
def test_render_refuses_formats_it_does_not_write(tmp_path, capsys, scene, name):
    rc, _, err = run(capsys, "render", scene, "-o", tmp_path / name)
    assert rc == 2 and name in one_error_line(err) and ".png" in err
    assert not (tmp_path / name).exists()


def test_render_never_replaces_a_png_refshade_did_not_write(tmp_path, capsys, scene):
    from PIL import Image

    photo = tmp_path / "photo.png"
    Image.new("RGB", (4, 4), (10, 200, 30)).save(photo)
    before = photo.read_bytes()
    rc, _, err = run(capsys, "render", scene, "-o", photo)
    assert rc == 2 and "photo.png" in one_error_line(err)
    assert photo.read_bytes() == before


def test_render_replaces_its_own_png(tmp_path, capsys, scene):
    out = tmp_path / "small.png"
    assert run(capsys, "render", scene, "-o", out, "-q")[0] == 0
    assert run(capsys, "render", scene, "-o", out, "--method", "gouraud", "-q")[0] == 0
    assert refshade.load_image(out).shape == (24, 32, 3)


def test_render_without_output_writes_beside_the_working_directory_once(tmp_path, capsys, scene,
                                                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "small.png").write_text("not refshade's")
    rc, _, err = run(capsys, "render", scene)
    assert rc == 2 and "small.png" in one_error_line(err)
    assert (tmp_path / "small.png").read_text() == "not refshade's"


def test_a_missing_extra_is_one_line(capsys, tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def without_matplotlib(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", without_matplotlib)
    rc, _, err = run(capsys, "figures", "-o", tmp_path / "figs")
    assert rc == 2 and "matplotlib" in one_error_line(err)
    assert not (tmp_path / "figs").exists()


def test_check_with_a_diff_into_a_missing_folder_fails_before_the_verdict(tmp_path, capsys, scene):
    image = tmp_path / "theirs.png"
    refshade.save_image(refshade.render(refshade.load_scene(scene)), image)
    rc, out, err = run(capsys, "check", scene, image, "--diff", tmp_path / "missing" / "d.png")
    assert rc == 2 and "PASS" not in out and "missing" in one_error_line(err)


# -- arguments and the environment ---------------------------------------------------------

@pytest.mark.parametrize("args,flag,reason", [
    (["--supersample", "17"], "--supersample", "must be in [1, 16], got 17"),
    (["--supersample", "0"], "--supersample", "must be in [1, 16], got 0"),
    (["--size", "20000x20000"], "--size", "must be in [1, 16384], got 20000"),
    (["--size", "0x10"], "--size", "must be in [1, 16384], got 0"),
])
def test_flags_follow_the_scene_files_rules_and_are_named(capsys, scene, args, flag, reason,
                                                          tmp_path):
    rc, _, err = run(capsys, "render", scene, "-o", tmp_path / "x.png", *args)
    assert rc == 2 and one_error_line(err) == f"refshade: error: {flag}: {reason}"


def test_sweep_repeats_must_be_positive(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        cli.main(["sweep", "--repeats", "0", "-o", str(tmp_path / "s")])
    assert info.value.code == 2 and "--repeats" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["abc", "0", "-1", "nan", "inf", "1e400"])
def test_a_bad_memory_limit_is_named(capsys, scene, tmp_path, monkeypatch, value):
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", value)
    rc, _, err = run(capsys, "render", scene, "-o", tmp_path / "x.png")
    assert rc == 2 and "REFSHADE_MEMORY_LIMIT_GB" in one_error_line(err)


def test_a_small_memory_limit_shows_real_numbers(capsys, scene, tmp_path, monkeypatch):
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.0001")
    rc, _, err = run(capsys, "render", scene, "-o", tmp_path / "x.png", "--size", "800x600")
    line = one_error_line(err)
    assert rc == 2 and "0.0 GiB" not in line and "MiB" in line


@pytest.mark.parametrize("command", ["check", "compare", "report"])
def test_outside_paths_can_be_allowed_wherever_a_scene_is_read(capsys, tmp_path, command):
    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    assert "--allow-outside-paths" in capsys.readouterr().out


def test_version_and_quiet(capsys, scene, tmp_path):
    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0 and refshade.__version__ in capsys.readouterr().out
    rc, out, err = run(capsys, "render", scene, "-o", tmp_path / "x.png", "-q")
    assert rc == 0 and out == "" and err == ""


def test_long_renders_show_progress_only_on_a_terminal(scene, tmp_path):
    result = subprocess.run([sys.executable, "-m", "refshade", "render", str(scene), "-o",
                             str(tmp_path / "x.png")], capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == ""          # not a terminal: no bar
    from refshade.tools.progress import Progress

    pytest.importorskip("tqdm")
    shown = io.StringIO()
    with Progress("render", enabled=True, delay=0.0, file=shown):
        refshade.render(refshade.load_scene(scene), method="exact")     # reports through the core
    assert "render" in shown.getvalue() and "100%" in shown.getvalue()
    quiet = io.StringIO()
    with Progress("render", enabled=False, file=quiet):
        refshade.render(refshade.load_scene(scene))
    assert quiet.getvalue() == ""


def test_a_scene_without_lights_gets_one_note(tmp_path, capsys):
    from helpers import run

    (tmp_path / "dark.toml").write_text('format = 1\n[image]\nwidth = 16\nheight = 12\n'
                                        '[[objects]]\nshape = "sphere"\n')
    rc, _, err = run(capsys, "render", tmp_path / "dark.toml", "-o", tmp_path / "dark.png")
    assert rc == 0 and err.count("no lights: only emission and global ambient") == 1


def test_the_memory_limit_says_where_the_samples_come_from(tmp_path, capsys, monkeypatch):
    from helpers import run, small_scene

    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.01")
    rc, _, err = run(capsys, "render", small_scene(tmp_path), "--size", "800x600",
                     "--supersample", "4", "-o", tmp_path / "x.png")
    assert rc == 2 and "the size from --size, the samples from --supersample" in err
    assert err.strip().count("\n") == 0


# -- habits of the command line ------------------------------------------------------------

def test_check_json_to_standard_output_is_only_the_json(scene, tmp_path, capsys):
    import json

    wrong = tmp_path / "wrong.png"
    refshade.save_image(refshade.render(scene) * 0.5, wrong)
    rc, out, err = run(capsys, "check", scene, wrong, "--json", "-", "--diff", tmp_path / "d.png")
    assert rc == 1
    verdict = json.loads(out)                     # nothing but the JSON: "Extra data" otherwise
    assert verdict["passed"] is False
    assert f"wrote {tmp_path / 'd.png'}" in err


def test_a_manifest_with_json_to_standard_output_is_only_the_json(scene, tmp_path, capsys):
    import json

    refshade.save_image(refshade.render(scene), tmp_path / "right.png")
    manifest = tmp_path / "cases.toml"
    manifest.write_text(f'[[case]]\nscene = "{scene.name}"\nimage = "right.png"\n')
    rc, out, err = run(capsys, "check", "--manifest", manifest, "--json", "-",
                       "--junit", tmp_path / "out.xml")
    assert rc == 0
    assert json.loads(out)["cases"][0]["status"] == "PASS"
    assert "wrote" in err and "out.xml" in err


@pytest.mark.parametrize("flag, meant", [("--shading", "--method"), ("--out", "--output"),
                                         ("--supersampl", "--supersample")])
def test_a_misnamed_or_abbreviated_flag_names_the_right_one(flag, meant, tmp_path, capsys,
                                                             monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        cli.main(["render", flag, "2" if "super" in flag else "x.png"])
    assert exit_.value.code == 2
    line = one_error_line(capsys.readouterr().err)
    assert f"unrecognized arguments: {flag}" in line and f"did you mean {meant}?" in line
    assert list(tmp_path.iterdir()) == []         # --out is not taken for --output


def test_options_after_the_positionals_in_every_command(scene, tmp_path, capsys):
    rc, _, err = run(capsys, "suite", "export", tmp_path / "suite", scene, "--method", "gouraud")
    assert rc == 0, err
    assert 'method = "gouraud"' in (tmp_path / "suite" / "cases.toml").read_text()
    rc, _, err = run(capsys, "render", scene, "-o", tmp_path / "r.png", "--method", "flat")
    assert rc == 0, err
    rc, _, err = run(capsys, "check", scene, tmp_path / "r.png", "--method", "flat", "-q")
    assert rc == 0, err


def test_the_check_command_has_a_flag_for_every_option_of_a_check():
    # one list of options (refshade.tools.options) for the flags, manifests, the plugin and
    # the API: a new option without its flag fails here
    from refshade.tools.options import OPTION_NAMES, flag

    check = next(a for a in cli.build_parser()._subparsers._group_actions[0].choices.items()
                 if a[0] == "check")[1]
    flags = set(check._option_string_actions)
    assert {flag(name) for name in OPTION_NAMES} <= flags
