"""Peers: established renderers that draw the same scenes, to measure refshade against.

Each peer is one module with a :class:`~refshade.peers.base.Peer` named ``PEER``; this
registry maps ``refshade compare --with NAME`` to it. Modules are imported only when
their peer is asked for, and their heavy libraries only when they draw.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .base import Peer

PEERS: dict[str, str] = {
    "opengl": "refshade.peers.opengl",
    "pyrender": "refshade.peers.pyrender",
    "mitsuba": "refshade.peers.mitsuba",
    "povray": "refshade.peers.povray",
}


def get_peer(name: str) -> Peer:
    """The peer registered as ``name`` (KeyError for an unknown name)."""
    peer: Peer = importlib.import_module(PEERS[name]).PEER
    return peer


__all__ = ["PEERS", "get_peer"]
