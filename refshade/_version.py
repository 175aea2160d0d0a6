"""The version, written here once (pyproject.toml reads it for the package's metadata).

A literal rather than ``importlib.metadata.version``: every render writes it into its PNG,
and looking it up in the installed metadata costs 36 ms of a cold render's imports.
"""

__version__ = "0.2.0"
