"""Property and fuzz tests of issue 23: random histories of an output folder (user files,
edits, planted manifests and symlinks, refshade's writes and kills) never change a file that
is not refshade's; mutated mesh files only ever end in exit 0, 1 or 2 within the memory cap."""

from __future__ import annotations

import hashlib
import json
import os
import random
import resource
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from refshade.tools.outputs import MANIFEST, OutputError, OutputFolder, building

NAMES = ["index.html", "a.png", "b.png", "notes.txt"]
steps = st.lists(st.one_of(
    st.tuples(st.just("user"), st.sampled_from(NAMES), st.binary(max_size=8)),
    st.tuples(st.just("edit"), st.sampled_from(NAMES), st.binary(max_size=8)),
    st.tuples(st.just("link"), st.sampled_from(NAMES), st.just(b"")),
    st.tuples(st.just("plant"), st.sampled_from(["../outside.txt", "index.html", "/abs"]), st.just(b"")),
    st.tuples(st.just("write"), st.sets(st.sampled_from(NAMES[:3]), min_size=1), st.binary(max_size=8)),
    st.tuples(st.just("force"), st.sets(st.sampled_from(NAMES[:3]), min_size=1), st.binary(max_size=8)),
), max_size=12)


def snapshot(folder):
    return {p.name: (os.readlink(p) if p.is_symlink() else p.read_bytes())
            for p in folder.iterdir() if not p.name.startswith(".")}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(history=steps)
def test_no_history_changes_a_file_refshade_did_not_write(tmp_path_factory, history):
    root = tmp_path_factory.mktemp("p")
    out, outside = root / "out", root / "outside.txt"
    outside.write_bytes(b"precious")
    out.mkdir()
    theirs: dict[str, bytes | str] = {}            # what the user owns, and must stay as it is
    for kind, what, data in history:
        if kind in ("user", "edit") and (kind == "edit" or not os.path.lexists(out / what)):
            if os.path.lexists(out / what):
                os.unlink(out / what)
            (out / what).write_bytes(data)
            theirs[what] = data
        elif kind == "link" and not os.path.lexists(out / what):
            (out / what).symlink_to(outside)
            theirs[what] = str(outside)
        elif kind == "plant":
            name = str(root / "outside.txt") if what == "/abs" else what
            target = out / MANIFEST
            if not os.path.lexists(target) or not target.is_symlink():
                target.write_text(json.dumps({"written_by": "refshade", "files": {name: {
                    "sha256": hashlib.sha256(b"precious").hexdigest(), "tool": "report"}}}))
        elif kind in ("write", "force"):
            try:
                with building(out, "report", force=kind == "force") as staging:
                    for name in what:
                        (staging / name).write_bytes(b"refshade " + data)
            except OutputError:
                continue
            for name in what:
                assert name not in theirs or (out / name).read_bytes() == b"refshade " + data
                theirs.pop(name, None) if (out / name).read_bytes() == b"refshade " + data else None
        now = snapshot(out)
        for name, content in theirs.items():
            assert now.get(name) == content, (name, history)
        assert outside.read_bytes() == b"precious"


PUBLISHER = textwrap.dedent("""
    import sys, pathlib
    from refshade.tools.outputs import building
    out, version = pathlib.Path(sys.argv[1]), sys.argv[2]
    with building(out, "report") as staging:
        for i in range(40):
            (staging / f"f{i:02d}.png").write_bytes(version.encode() * 2000)
    print("done", flush=True)
""")


def versions_of(out):
    found = {p.read_bytes()[:3] for p in out.iterdir() if p.name.endswith(".png")}
    return found, len([p for p in out.iterdir() if p.name.endswith(".png")])


def test_a_publish_killed_at_random_moments_leaves_the_folder_old_or_new(tmp_path):
    out = tmp_path / "out"
    publish = [sys.executable, "-c", PUBLISHER, str(out)]
    subprocess.run([*publish, "v00"], check=True, timeout=60)
    rng = random.Random(23)
    outcomes = set()
    for attempt in range(12):
        version = f"v{attempt + 1:02d}"
        child = subprocess.Popen([*publish, version], stdout=subprocess.PIPE)
        time.sleep(rng.uniform(0.05, 0.6))                    # a kill -9 at a random moment
        child.send_signal(signal.SIGKILL)
        child.wait()
        before = f"v{attempt:02d}"
        with OutputFolder(out).locked():                      # the next run's recovery
            pass
        found, count = versions_of(out)
        assert count == 40 and (found in ({before.encode()}, {version.encode()})), (attempt, found)
        outcomes.add(found == {version.encode()})
        if found != {version.encode()}:                       # keep the history linear
            subprocess.run([*publish, version], check=True, timeout=60)
    assert sorted(os.listdir(out)) == [MANIFEST] + [f"f{i:02d}.png" for i in range(40)]


FUZZ_CHILD = textwrap.dedent("""
    import resource, sys, warnings
    resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[2]), int(sys.argv[2])))
    warnings.simplefilter("ignore")
    from refshade.tools import cli
    sys.exit(cli.main(["render", sys.argv[1], "-o", sys.argv[3], "-q", "--size", "24x16"]))
""")
LIMIT_GB = 0.25
CAP = 2 << 30                      # address space: the limit's bound plus Python, NumPy, numba


def mutate(rng: random.Random, data: bytes) -> bytes:
    data = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        choice = rng.random()
        at = rng.randrange(len(data) + 1)
        if choice < 0.3 and data:
            data[min(at, len(data) - 1)] = rng.randrange(256)
        elif choice < 0.5:
            data[at:at] = rng.choice([b"9" * 25, b"-", b"1e308", b"nan", b"\r", b" f ", b"\x00",
                                      b"../", b'"', b"[", b"}", b"99999999999", b"-1", b"\xff\xfe"])
        elif choice < 0.7:
            del data[at:at + rng.randint(1, 20)]
        else:
            start = rng.randrange(len(data) + 1)
            data[at:at] = data[start:start + rng.randint(1, 40)] * rng.randint(1, 30)
    return bytes(data)


def seed_files(folder):
    from meshfiles import gltf_materials_of_mtl, gltf_primitives, two_material_model, write_gltf, write_obj

    write_obj(two_material_model(), folder, "model")
    write_gltf(folder / "model.gltf", gltf_primitives(two_material_model()), gltf_materials_of_mtl())
    (folder / "model.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    return {suffix: (folder / f"model{suffix}").read_bytes() for suffix in (".obj", ".mtl", ".gltf", ".ply")}


@pytest.mark.parametrize("suffix", [".obj", ".mtl", ".gltf", ".ply"])
def test_mutated_mesh_files_end_in_a_status_never_a_traceback(tmp_path, suffix):
    seeds = seed_files(tmp_path)
    rng = random.Random(f"issue-23-{suffix}")
    env = dict(os.environ, REFSHADE_MEMORY_LIMIT_GB=str(LIMIT_GB))
    statuses = {}
    for trial in range(15):
        folder = tmp_path / f"t{trial}"
        folder.mkdir()
        for name, data in seeds.items():
            (folder / f"model{name}").write_bytes(mutate(rng, data) if name == suffix else data)
        mesh = "model.obj" if suffix == ".mtl" else f"model{suffix}"
        (folder / "s.toml").write_text(f'[[lights]]\n[[objects]]\nshape = "mesh"\npath = "{mesh}"\n')
        done = subprocess.run([sys.executable, "-c", FUZZ_CHILD, str(folder / "s.toml"), str(CAP),
                               str(folder / "o.png")], capture_output=True, text=True, timeout=120,
                              env=env)
        assert done.returncode in (0, 1, 2), (trial, done.stderr[-2000:])
        assert "Traceback" not in done.stderr, (trial, done.stderr[-2000:])
        statuses[done.returncode] = statuses.get(done.returncode, 0) + 1
        peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        assert peak_kb * 1024 < CAP
    assert 2 in statuses or 0 in statuses
