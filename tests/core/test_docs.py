"""The project's own documentation is read by the tests: its examples load, its defaults
are the code's."""

import re
import tomllib
from pathlib import Path

import pytest

import refshade
from refshade.shapes import SHAPES

DOCS = Path(__file__).resolve().parents[2] / "docs"
FORMAT = (DOCS / "scene-format.md").read_text()


def toml_blocks(text: str) -> list[tuple[str, str]]:
    """(the heading above it, the block) for every fenced TOML block."""
    blocks, heading = [], ""
    for part in re.split(r"(^#+ [^\n]*$|```toml\n.*?```)", text, flags=re.M | re.S):
        if part.startswith("#"):
            heading = part.lstrip("# ").strip()
        elif part.startswith("```toml"):
            blocks.append((heading, part[len("```toml\n"):-3]))
    return blocks


BLOCKS = toml_blocks(FORMAT)


def load(block: str, tmp_path: Path) -> refshade.Scene:
    path = tmp_path / "example.toml"
    path.write_text(block)
    return refshade.load_scene(path)


@pytest.mark.parametrize("heading,block", BLOCKS, ids=[h for h, _ in BLOCKS])
def test_every_example_in_the_docs_loads_and_renders(heading, block, tmp_path):
    scene = load(block, tmp_path)
    image = refshade.render(scene, width=32, height=24, method="gouraud")
    assert image.shape == (24, 32, 3)


def test_the_documented_defaults_are_the_codes(tmp_path):
    [block] = [b for h, b in BLOCKS if h == "Every key with its default"]
    documented = load(block, tmp_path)
    default = refshade.scene_from_dict({"lights": [{}], "objects": [{}]})
    for part in ("image", "camera", "shading", "light_model", "lights", "name"):
        assert getattr(documented, part) == getattr(default, part), part
    assert documented.objects == default.objects            # dataclass fields
    assert documented.objects[0].params == default.objects[0].params


@pytest.mark.parametrize("name", sorted(n for n in SHAPES if n != "mesh"))
def test_each_shapes_documented_keys_are_its_defaults(name, tmp_path):
    [block] = [b for h, b in BLOCKS if h.startswith(f"`{name}`")]
    data = tomllib.loads(block)["objects"][0]
    documented = {k: v for k, v in data.items() if k != "shape"}
    assert set(documented) | {"face_materials"} >= set(SHAPES[name].defaults)
    assert load(block, tmp_path).objects[0].params == SHAPES[name].defaults


def test_every_shape_is_documented():
    assert {h.split("`")[1] for h, _ in BLOCKS if h.startswith("`")} >= set(SHAPES)


def test_the_api_pages_dataclass_example_runs_and_refuses_as_it_says():
    api = (DOCS / "api.md").read_text()
    [block] = [b for b in re.findall(r"```python\n(.*?)```", api, re.S) if "Scene(" in b]
    *lines, refused = block.strip().splitlines()
    namespace: dict = {}
    exec("\n".join(lines), namespace)
    assert refshade.render(namespace["scene"]).shape == (240, 320, 3)
    statement, message = refused.split("# SceneError: ")
    with pytest.raises(refshade.SceneError) as info:
        exec(statement, namespace)
    assert str(info.value) == message.strip()


def test_the_manifest_example_in_testing_md_is_read_as_documented(tmp_path):
    from refshade.tools.batch import read_manifest

    [(_, block)] = toml_blocks((DOCS / "testing.md").read_text())
    (tmp_path / "scenes").mkdir()
    (tmp_path / "out").mkdir()
    (tmp_path / "scenes" / "die.toml").write_text('[[objects]]\nshape = "cube"\n')
    for name in ("die.png", "die-gouraud.exr"):
        (tmp_path / "out" / name).write_bytes(b"")
    (tmp_path / "cases.toml").write_text(block)
    batch = read_manifest(tmp_path / "cases.toml", {"tolerance": 5, "share": 0.9})
    first, second = batch.cases
    assert first.name == "die" and first.options["encoding"] == "srgb"
    assert first.options["tolerance"] == 2 and first.options["share"] == 0.9   # file, then flags
    assert second.name == "die-gouraud" and second.options["tolerance"] == 3
    assert second.options["size"] == "image" and second.options["ignore_background"] is True
    assert second.options["strict"] is True and "strict" not in first.options


ROOT = DOCS.parent
DOCUMENTS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_readme_is_read_in_five_minutes():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    # its first lines give the two commands: render the die, run the tests
    assert "render" in lines[3] and "pytest" in lines[4]


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_every_link_resolves(document):
    text = document.read_text()
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"^[a-z]+://", target) or target.startswith(("#", "mailto:")):
            continue
        path = (document.parent / target.split("#", 1)[0]).resolve()
        assert path.exists(), f"{document.name}: link to {target} ({path}) does not resolve"
