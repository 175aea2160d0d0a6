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
    places: dict[str, list[str]] = field(default_factory=dict)

    def note(self, kind: str, where: str) -> None:
        self.places.setdefault(kind, []).append(where)

    def warn(self) -> None:
        for kind, places in self.places.items():
            more = f" (and {len(places) - 1} more)" if len(places) > 1 else ""
            where = f"{self.file}:{places[0]}" if places[0].isdigit() else f"{self.file}: {places[0]}"
            warnings.warn(f"{where}: {kind}: not used{more}", RefshadeWarning, stacklevel=3)
