"""The ``refshade check`` verdict inside your own test suite (see :mod:`refshade.tools.testing`)."""

from .tools.testing import assert_matches_reference

__all__ = ["assert_matches_reference"]
