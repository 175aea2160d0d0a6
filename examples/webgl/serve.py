"""Serve the WebGL examples and export folders on localhost (ES modules need http, not file:).

    python examples/webgl/serve.py EXPORTS [--port 8000]

``/`` is this folder (the pages, ``node_modules/three`` after ``npm ci``), ``/exports/`` is
EXPORTS (a ``refshade export`` folder, or a ``refshade suite export`` holding many). Then
open ``http://127.0.0.1:8000/gl21.html?export=exports/NAME`` (or ``exports`` for a single
export). Only the loopback interface is bound; nothing outside the two folders is served.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import threading
from pathlib import Path

HERE = Path(__file__).resolve().parent


class _Handler(http.server.SimpleHTTPRequestHandler):
    """This folder at ``/``, ``exports`` at ``/exports/``."""

    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map,
                      ".js": "text/javascript", ".mjs": "text/javascript",
                      ".json": "application/json", ".gltf": "model/gltf+json",
                      ".bin": "application/octet-stream"}

    def __init__(self, *args, exports: Path, **kwargs):
        self.exports = exports
        super().__init__(*args, directory=str(HERE), **kwargs)

    def translate_path(self, path: str) -> str:
        route = path.split("?", 1)[0].split("#", 1)[0]
        if route == "/exports" or route.startswith("/exports/"):
            inner = http.server.SimpleHTTPRequestHandler.translate_path(self, route[len("/exports"):] or "/")
            # SimpleHTTPRequestHandler resolves against `directory` and drops '..': re-root it
            return str(self.exports / Path(inner).relative_to(HERE))
        return super().translate_path(path)

    def log_message(self, format: str, *args) -> None:      # quiet: tests drive many pages
        pass


def start(exports: str | Path, port: int = 0) -> tuple[http.server.ThreadingHTTPServer, str]:
    """Serve in a background thread; returns the server (``shutdown()`` it) and its URL."""
    handler = functools.partial(_Handler, exports=Path(exports).resolve())
    server = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("exports", help="an export folder, or a suite export's folder")
    parser.add_argument("--port", type=int, default=8000)
    given = parser.parse_args()
    if not Path(given.exports).is_dir():
        parser.exit(2, f"serve.py: {given.exports}: not a folder\n")
    server, url = start(given.exports, given.port)
    print(f"serving {HERE} at {url}/ and {given.exports} at {url}/exports/ (Ctrl-C ends)")
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        server.shutdown()


if __name__ == "__main__":
    main()
