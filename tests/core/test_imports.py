"""The architecture as an import graph: no cycle, the core apart from the tools and peers."""

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "refshade"
CORE_THIRD_PARTY = {"numpy", "PIL"}
"""The core needs NumPy and Pillow only; trimesh is imported where a mesh file is read,
pypng (``png``) and OpenEXR where a 16-bit PNG or an EXR is read or written, numba where
the compiled engine runs (``refshade._compiled``)."""
OPTIONAL_IN_CORE = {"trimesh", "png", "OpenEXR", "numba"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def runtime_imports(path: Path) -> set[str]:
    """Absolute names of everything ``path`` imports at run time, function bodies included
    (imports under ``if TYPE_CHECKING:`` are for the type checker only)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    skipped = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
               and ast.unparse(node.test) == "TYPE_CHECKING" for n in ast.walk(node)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                found.add(candidate if candidate in MODULES else base)
    return found


GRAPH = {name: {i for i in runtime_imports(path) if i in MODULES and i != name}
         for name, path in MODULES.items()}


def test_the_package_has_no_import_cycle():
    # Tarjan's strongly connected components: every component must be a single module
    index, low, stack, on_stack, cycles, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert cycles == []


def is_core(name: str) -> bool:
    """``python -m refshade`` (``__main__``) and ``refshade.testing`` are the tools' doors."""
    return not (name.startswith("refshade.tools") or name.startswith("refshade.peers")
                or name in ("refshade.testing", "refshade.__main__"))


DOORS = {"refshade": {"refshade.tools.export", "refshade.tools.check", "refshade.tools.options",
                      "refshade.tools.vertices"}}
"""Deferred imports of the tools from the core, each a door users call: the package's
``refshade.export``, ``refshade.check_image`` and ``refshade.check_vertices`` load the
tools' export and check on their first call. ``import refshade`` itself loads no tool
(tested below)."""


@pytest.mark.parametrize("name", sorted(n for n in MODULES if is_core(n)))
def test_the_core_imports_neither_tools_nor_peers_nor_heavy_libraries(name):
    imports = runtime_imports(MODULES[name]) - DOORS.get(name, set())
    assert not {i for i in imports if i.startswith("refshade.") and not is_core(i)}
    third_party = {i.split(".")[0] for i in imports if not i.startswith("refshade")} \
        - set(sys.stdlib_module_names) - {"__future__"}
    assert third_party <= CORE_THIRD_PARTY | OPTIONAL_IN_CORE, third_party


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith("refshade.peers")))
def test_peers_know_nothing_of_the_tools(name):
    assert not {i for i in runtime_imports(MODULES[name]) if i.startswith("refshade.tools")}


def test_the_graph_sees_relative_and_deferred_imports():
    assert "refshade.scenefile" in GRAPH["refshade.scenes"]           # inside a function
    assert "refshade.shapes.die" in GRAPH["refshade.shapes"]           # from . import
    assert "refshade.scene" not in GRAPH["refshade.shapes.die"]        # TYPE_CHECKING only


def test_importing_refshade_loads_no_tool():
    import subprocess

    code = ("import sys, refshade; loaded = sorted(m for m in sys.modules if m.startswith("
            "('refshade.tools', 'refshade.peers'))); print(loaded); assert not loaded")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr



def test_a_plain_render_from_the_command_line_loads_no_check_and_no_numba(tmp_path):
    """`refshade render` draws the die and writes it: neither the check (17 ms of a cold
    start, the tiles and the words with it) nor numba is imported for it."""
    import subprocess

    code = ("import sys\n"
            "from refshade.tools import cli\n"
            f"status = cli.main(['render', '-q', '-o', {str(tmp_path / 'die.png')!r}])\n"
            "loaded = sorted(m for m in sys.modules if m.startswith(('refshade.tools.check',"
            " 'refshade.verify.tiles', 'refshade.tools.words', 'numba')))\n"
            "print(status, loaded)\n"
            "assert status == 0 and not loaded\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "die.png").stat().st_size > 0

def all_imports(path: Path) -> set[str]:
    """What ``path`` imports at run time and for the type checker (``TYPE_CHECKING``)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
            base = ".".join(anchor + ([node.module] if node.module else []))
            found |= {f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            found |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES
                      else node.module for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return found


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith("refshade.verify")))
def test_the_verdict_knows_nothing_of_the_tools_even_for_types(name):
    """Issue 35: ``refshade.verify`` (the judge, the envelope, the catalogue, the diagnosis)
    lies below the tools and the peers, at run time and for the type checker alike."""
    imports = all_imports(MODULES[name])
    assert not {i for i in imports if i.startswith(("refshade.tools", "refshade.peers"))}


def test_the_package_has_no_import_cycle_even_for_types():
    """Issue 35: no circle also counting the imports made for the type checker only (the
    shapes read a scene's object through a Protocol, refshade._object, not the model)."""
    graph = {name: {i for i in all_imports(MODULES[name]) if i in MODULES and i != name}
             for name in MODULES}
    done: set[str] = set()

    def walk(v, path):
        assert v not in path, " -> ".join([*path, v])
        if v in done:
            return
        for w in sorted(graph[v]):
            walk(w, [*path, v])
        done.add(v)

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        walk(v, [])


def test_every_package_folder_is_a_regular_package():
    """A folder of modules without ``__init__.py`` is left out of the wheel
    (``setuptools.packages.find``): an installed refshade would lack it."""
    folders = {p.parent for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts}
    assert sorted(str(f.relative_to(PACKAGE)) for f in folders
                  if not (f / "__init__.py").exists()) == []
