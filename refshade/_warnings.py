"""Warnings about things in a user's file that refshade reads but does not use.

A model file often carries more than the lecture's lighting model can use (texture maps,
transparency, physically based parameters). Each kind of unused thing is reported once
per file as a :class:`RefshadeWarning` naming the file and the first line or key where it
appears; the command line prints each as one line on stderr. This module imports nothing
from the rest of refshade (a leaf).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any


def printable(text: str, limit: int | None = None) -> str:
    """``text`` safe to print on a terminal or put in XML: every character that is not
    printable (newlines, terminal escapes, NUL) as its Python escape (``\\x1b``), and at
    most ``limit`` characters (``...`` marks a cut)."""
    if limit is not None and len(text) > limit:
        text = text[:limit] + "..."
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def excerpt(word: str) -> str:
    """A word quoted from a user's file in a warning: short and escaped (a file that is not
    what its name says, /etc/passwd as an MTL, is never echoed)."""
    return printable(word, 16)


class RefshadeWarning(UserWarning):
    """Something in an input file is read but not used (the render is still made)."""


@dataclass
class Unused:
    """Collects unused things while a file is read, then warns once per kind.

    ``note(kind, where)`` records that ``kind`` (a short description such as ``"map_Kd
    (a texture map)"``) appears at ``where`` (``"12"`` for a line, a key path for JSON);
    :meth:`warn` emits one warning per kind, naming the first place and how many more.
    """

    file: str
    places: dict[str, str] = field(default_factory=dict)      # kind -> its first place
    counts: dict[str, int] = field(default_factory=dict)      # kind -> how many places
    examples: dict[str, str] = field(default_factory=dict)
    advice: set[str] = field(default_factory=set)

    def note(self, kind: str, where: str, example: str | None = None, *,
             used: bool = False) -> None:
        """``example``: the word from the file, quoted once per kind as a short escaped
        excerpt (a file of anything but the format gives one warning, not one a line);
        ``used``: the thing is drawn, and the warning says what it does (no "not used").
        Only the first place and a count are kept: a file of millions of unused lines
        costs two entries, not a string a line."""
        self.places.setdefault(kind, where)
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if used:
            self.advice.add(kind)
        if example is not None and kind not in self.examples:
            self.examples[kind] = excerpt(example)

    def note_places(self, kind: str, places: Any) -> None:
        """``note(kind, where)`` for every place (after one ``note`` of the kind, which
        gave its advice and example); many at once, without a call each."""
        if len(places):
            self.places.setdefault(kind, str(places[0]))
            self.counts[kind] = self.counts.get(kind, 0) + len(places)

    def warn(self) -> None:
        for kind, first in self.places.items():
            count = self.counts[kind]
            more = f" (and {count - 1} more)" if count > 1 else ""
            said = "" if kind in self.advice else ": not used"
            if kind in self.examples:
                kind = f"{kind} (the first: '{self.examples[kind]}')"
            if first.isdigit():
                where = f"{self.file}:{first}"
            elif kind.split(" ", 1)[0] == first:          # the key names itself once
                where = self.file
            else:
                where = f"{self.file}: {first}"
            warnings.warn(f"{where}: {printable(kind, 200)}{said}{more}", RefshadeWarning,
                          stacklevel=3)
