"""Fuzzing the scene loader and the CLI: bad input ends in SceneError / one line, nothing else.

Random and mutated scene files go through ``load_scene`` and through ``refshade render``
(in-process, so that a thousand cases run in seconds). The only outcomes allowed are a
render (exit 0, a valid PNG) or a one-line ``refshade: error: ...`` with exit 2 and no
output file at all: never a traceback, never a partial or zero-byte PNG.
The budget is 1000 cases with a fixed seed; set REFSHADE_FUZZ_EXAMPLES for more and
REFSHADE_FUZZ_SEED for other cases.
"""

import json
import math
import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, seed, settings
from hypothesis import strategies as st

import refshade
from refshade.tools import cli

EXAMPLES = int(os.environ.get("REFSHADE_FUZZ_EXAMPLES", "1000"))
SEED = int(os.environ.get("REFSHADE_FUZZ_SEED", "20261214"))
BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")

BASE = {
    "format": 1,
    "image": {"width": 40, "height": 30, "background": [0.1, 0.1, 0.1]},
    "camera": {"eye": [3.0, 2.0, 4.0], "fovy": 40.0, "near": 0.5, "far": 50.0},
    "shading": {"method": "gouraud", "specular": "blinn", "supersample": 1},
    "light_model": {"ambient": [0.2, 0.2, 0.2, 1.0], "two_side": False},
    "lights": [{"position": [1.0, 2.0, 3.0, 1.0], "spot_cutoff": 45.0, "spot_exponent": 2.0},
               {"position": [0.0, 0.0, 1.0, 0.0], "diffuse": [0.3, 0.3, 0.3]}],
    "objects": [
        {"shape": "die", "subdivisions": 2, "bevel": 0.2, "material": {"shininess": 20.0}},
        {"shape": "mesh", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "faces": [[0, 1, 2]],
         "colors": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "color_material": {"mode": "diffuse"}},
        {"shape": "sphere", "segments": 8, "rings": 4, "translate": [0, -2, 0],
         "rotate": [[30.0, 0, 1, 0]], "material": {"color": [1, 0.5, 0], "ka": 0.1, "kd": 0.7}},
    ],
}


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_key(k: str) -> str:
    return k if BARE_KEY.match(k) else json.dumps(k)


def to_toml(data: dict) -> str:
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in data.items())


scalars = st.one_of(
    st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-308, 129.0, 181.0, 90.0, 0.0]),
    st.text(max_size=12), st.sampled_from(["phong", "exact", "teapot", "die", "mesh", ""]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)


def paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, prefix + (i,))


@st.composite
def mutated_scene(draw):
    data = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 3))):
        all_paths = [p for p in paths(data) if p]
        where = draw(st.sampled_from(all_paths))
        parent = data
        for step in where[:-1]:
            parent = parent[step]
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        if action == "delete":
            del parent[where[-1]]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(values)
        else:
            parent[where[-1]] = draw(values)
    return to_toml(data).encode()


extreme_numbers = st.one_of(
    st.floats(-1e30, 1e30), st.sampled_from([0.0, -0.0, 1e-30, -1e-30, 1e30, -1e30, 1e-300, 5e-324]),
    st.floats(-10, 10))


@st.composite
def extreme_values(draw):
    """Valid structure, every number replaced by an extreme but finite one (most still load)."""
    data = json.loads(json.dumps(BASE))
    numeric = [p for p in paths(data) if p and isinstance(_at(data, p), float)]
    for where in draw(st.lists(st.sampled_from(numeric), min_size=1, max_size=6)):
        parent = _at(data, where[:-1])
        parent[where[-1]] = draw(extreme_numbers)
    return to_toml(data).encode()


def _at(data, path):
    for step in path:
        data = data[step]
    return data


@st.composite
def mangled_text(draw):
    text = bytearray(to_toml(BASE).encode())
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text) - 1))
        kind = draw(st.sampled_from(["delete", "insert", "bytes"]))
        if kind == "delete":
            del text[i:i + draw(st.integers(1, 20))]
        elif kind == "insert":
            text[i:i] = draw(st.sampled_from([b"[", b"]", b"[[", b"\"", b"=", b"\n", b"{", b",",
                                               b"nan", b"1e999", b"\n[objects]\n"]))
        else:
            text[i:i] = draw(st.binary(min_size=1, max_size=4))
    return bytes(text)


deep = st.integers(50, 3000).map(lambda n: b"a = " + b"[" * n + b"]" * n + b"\n") | \
    st.integers(50, 3000).map(lambda n: b"x = " + b"{a = " * n + b"1" + b"}" * n + b"\n")

scene_files = st.one_of(mutated_scene(), extreme_values(), mangled_text(), deep, st.binary(max_size=200),
                        st.text(max_size=200).map(str.encode))


@pytest.fixture
def small_memory(monkeypatch):
    # big tessellations are refused by the memory check instead of taking minutes
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.05")


@seed(SEED)
@settings(max_examples=EXAMPLES, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(content=scene_files)
def test_bad_scene_files_end_in_one_line_and_no_output(content, tmp_path, capsys, small_memory):
    path = tmp_path / "fuzz.toml"
    path.write_bytes(content)
    out = tmp_path / "out.png"
    out.unlink(missing_ok=True)
    try:
        refshade.load_scene(path)
        loaded = True
    except refshade.SceneError as exc:
        assert str(path) in str(exc)
        loaded = False
    capsys.readouterr()
    rc = cli.main(["render", str(path), "-o", str(out), "--size", "24x16", "--supersample", "1"])
    captured = capsys.readouterr()
    event("rendered" if rc == 0 else "refused")
    if rc == 0:
        image = refshade.load_image(out)
        assert image.shape == (16, 24, 3) and np.all(np.isfinite(image))
    else:
        assert rc == 2
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("refshade: error: "), captured.err
        assert not out.exists()
        assert loaded is False or "REFSHADE_MEMORY_LIMIT_GB" in lines[0] or "objects[" in lines[0]
    assert [p.name for p in tmp_path.iterdir() if p.name != "fuzz.toml"] in ([], ["out.png"])
