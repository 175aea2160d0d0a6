"""How far a long computation has got, for whoever is listening (a leaf module).

The pipeline calls :func:`report` with the share done; a tool that shows progress (the
command line's bar) listens with :func:`listening`. Nobody listening costs nothing.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager

Listener = Callable[[float], None]
_LISTENER: contextvars.ContextVar[Listener | None] = contextvars.ContextVar("refshade_progress",
                                                                            default=None)


def report(done: float) -> None:
    """Tell the listener, if any, that ``done`` (0..1) of the work is finished."""
    listener = _LISTENER.get()
    if listener is not None:
        listener(min(max(done, 0.0), 1.0))


@contextlib.contextmanager
def listening(listener: Listener) -> Iterator[None]:
    token = _LISTENER.set(listener)
    try:
        yield
    finally:
        _LISTENER.reset(token)


@contextlib.contextmanager
def part(start: float, stop: float) -> Iterator[None]:
    """Reports inside this block count as the share ``start .. stop`` of the whole."""
    outer = _LISTENER.get()
    if outer is None:
        yield
        return
    with listening(lambda done: outer(start + (stop - start) * done)):
        yield


def shares(count: int) -> Iterator[AbstractContextManager[None]]:
    """``count`` equal consecutive shares of the work: ``with next(s): ...`` for each unit."""
    for i in range(count):
        yield part(i / count, (i + 1) / count)
        report((i + 1) / count)
