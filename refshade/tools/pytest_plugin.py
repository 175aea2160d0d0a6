"""The pytest plugin (entry point ``pytest11``): ``@pytest.mark.refshade``, ``refshade_check``.

See :mod:`refshade.tools.testing` for what each option does. Importing this module is
cheap: refshade's renderer loads at the first check, so the plugin costs nothing in a
test session that does not use it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

_SESSION = pytest.StashKey[Any]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("refshade", "refshade: images checked against the lecture's equations")
    group.addoption("--refshade-generate", metavar="DIR", default=None,
                    help="store refshade's render of every checked scene in DIR (a 16-bit PNG "
                         "per scene, shared by its tests) instead of checking")
    group.addoption("--refshade-reference", metavar="DIR", default=None,
                    help="compare against the renders stored in DIR by --refshade-generate "
                         "instead of rendering")
    group.addoption("--refshade-hash-library", metavar="FILE", default=None,
                    help="pass a check whose 8-bit image has the SHA-256 FILE holds for it, "
                         "without rendering; fail it otherwise")
    group.addoption("--refshade-generate-hash-library", metavar="FILE", default=None,
                    help="check as usual and write every image's SHA-256 into FILE")
    group.addoption("--refshade-results", metavar="DIR", default=None,
                    help="keep a folder per check (reference, actual, difference, verdict.json) "
                         "and DIR/index.html, a summary of the session")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "refshade(scene, **options): the test returns an image (array or path) that "
                   "must match refshade's render of scene (a path relative to the test file); "
                   "options as refshade check's: tolerance=2, share=0.999, encoding='linear', "
                   "size=None, ignore_background=False, strict=False, alpha='composite', and the "
                   "render overrides method, specular, flat, supersample")
    options = {name.replace("-", "_"): config.getoption(f"--refshade-{name}") for name in
               ("generate", "reference", "results", "hash-library", "generate-hash-library")}
    if not any(options.values()):
        config.stash[_SESSION] = None               # made at the first check
        return
    config.stash[_SESSION] = _make_session(**{k: Path(v) if v else None for k, v in options.items()})


def _make_session(**options: Any) -> Any:
    from .outputs import OutputError
    from .testing import Session, in_pytest_terms

    try:
        return Session(**options)
    except OutputError as exc:
        raise pytest.UsageError(in_pytest_terms(str(exc))) from None


def _session(config: pytest.Config) -> Any:
    if config.stash.get(_SESSION, None) is None:
        config.stash[_SESSION] = _make_session()
    return config.stash[_SESSION]


@pytest.fixture
def refshade_check(request: pytest.FixtureRequest) -> Any:
    """``refshade_check(scene, image, **options)``: fail the test unless ``image`` (an array
    or an image path) matches refshade's render of ``scene`` (a path or a Scene). Options:
    every option of ``refshade check`` (:data:`refshade.tools.options.OPTION_NAMES`: tolerance,
    share, encoding, size, ignore_background, strict, alpha, and the render overrides method,
    specular, flat, supersample). Returns the verdict (None in generate mode)."""
    session = _session(request.config)

    def check(scene: Any, image: Any, **options: Any) -> Any:
        __tracebackhide__ = True
        return _checked(session, request.node.nodeid, _beside(scene, request.node.path),
                        image, options)

    return check


def _beside(scene: Any, test_file: Path) -> Any:
    """A relative scene path, relative to the test file; one that exists only relative to
    the working directory is found there (as before it was documented)."""
    if not isinstance(scene, (str, Path)) or Path(scene).is_absolute():
        return scene
    here = Path(test_file).parent / scene
    return Path(scene) if not here.exists() and Path(scene).exists() else here


def _checked(session: Any, test: str, scene: Any, image: Any, options: dict[str, Any]) -> Any:
    """The session's check, its failure or bad input as a short pytest failure (no traceback
    through refshade's own frames)."""
    __tracebackhide__ = True
    from .._checks import SceneError
    from .check import CheckError
    from .testing import in_pytest_terms

    try:
        return session.check(test, scene, image, **options)
    except AssertionError as exc:
        message = str(exc)
    except (CheckError, SceneError) as exc:
        message = f"refshade: {in_pytest_terms(str(exc))}"
    pytest.fail(message, pytrace=False)        # outside the handler: no chained traceback


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem: pytest.Function) -> bool | None:
    """A test marked ``refshade`` returns its image; the plugin checks it."""
    marker = pyfuncitem.get_closest_marker("refshade")
    if marker is None:
        return None
    if not marker.args and "scene" not in marker.kwargs:
        raise pytest.UsageError(f"{pyfuncitem.nodeid}: @pytest.mark.refshade needs the scene: "
                                "@pytest.mark.refshade('scenes/die.toml')")
    options = dict(marker.kwargs)
    scene = options.pop("scene", None) or marker.args[0]
    arguments = {name: pyfuncitem.funcargs[name] for name in pyfuncitem._fixtureinfo.argnames}
    image = pyfuncitem.obj(**arguments)
    if image is None:
        pytest.fail("a test marked refshade must return its image (an array or an image path)",
                    pytrace=False)
    _checked(_session(pyfuncitem.config), pyfuncitem.nodeid, _beside(scene, pyfuncitem.path),
             image, options)
    return True


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    session = config.stash.get(_SESSION, None)
    if session is None:
        return
    if session.generated:
        terminalreporter.write_line(f"refshade: stored {len(session.generated)} references in "
                                    f"{session.generate}")
    library = session.write_hash_library()
    if library is not None:
        terminalreporter.write_line(f"refshade: wrote {len(session.hashes)} hashes to {library}")
    try:
        summary = session.write_summary()
    except ImportError:
        terminalreporter.write_line("refshade: no summary page (it needs jinja2, the reports extra)")
        summary = None
    if summary is not None:
        failed = sum(not r.passed for r in session.records)
        terminalreporter.write_line(f"refshade: {len(session.records)} checks, {failed} failed; "
                                    f"summary {summary}")
    elif session.failures_folder is not None:
        terminalreporter.write_line(f"refshade: failing checks' images in {session.failures_folder}")
