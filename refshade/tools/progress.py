"""A progress bar on standard error for anything that runs longer than about two seconds.

The bar is tqdm's (the ``reports`` extra); it shows only on a terminal, only after
:data:`DELAY` seconds, never with ``-q``, and not at all when tqdm is missing. It listens
to the core's progress reports (:mod:`refshade._progress`), so a render or a comparison
moves it without knowing it is there.
"""

from __future__ import annotations

import sys
from types import TracebackType
from typing import IO, Any

from .._progress import listening

DELAY = 2.0
STEPS = 1000


class Progress:
    """``with Progress("render"):`` shows how far the work inside has got.

    Parameters
    ----------
    label : what is being done
    enabled : show it at all (default: when standard error is a terminal)
    delay : seconds before the bar appears
    file : where to draw it (default: standard error)
    """

    def __init__(self, label: str, *, enabled: bool | None = None, delay: float = DELAY,
                 file: IO[str] | None = None):
        self.file = file or sys.stderr
        self.enabled = self.file.isatty() if enabled is None else enabled
        self.label, self.delay = label, delay
        self.bar: Any = None
        self._listening: Any = None

    def __enter__(self) -> Progress:
        if self.enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                self.enabled = False
            else:
                self.bar = tqdm(total=STEPS, desc=self.label, file=self.file, delay=self.delay,
                                leave=False, bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                                        "{elapsed}<{remaining}")
        self._listening = listening(self.update)
        self._listening.__enter__()
        return self

    def update(self, done: float) -> None:
        """Move the bar to ``done`` (0..1) of the work."""
        if self.bar is not None:
            step = int(round(done * STEPS))
            if step > self.bar.n:
                self.bar.update(step - self.bar.n)

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self._listening.__exit__(kind, error, trace)
        if self.bar is not None:
            if self.bar.format_dict["elapsed"] >= self.delay:
                self.bar.refresh()            # the last state, not the last throttled one
            self.bar.close()
