"""Local HTTP servers for the hostile-page tests: tests/hostile/pages/ on 127.0.0.1, one port per origin.

Each server records the path of every request it gets, so a test can prove that a page on another origin was
never loaded or touched. ``/hang`` never answers (until the server closes, at most ``HANG_S``): a page that
never loads. ``/redirect?to=URL`` answers with an HTTP redirect to URL."""

from __future__ import annotations

import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote

PAGES = Path(__file__).parent / "pages"
HANG_S = 30.0  # a hung request still ends, so a broken test cannot hold the server thread forever


class RecordingServer:
    """``server.url("start.html")``; ``server.requests`` lists the paths asked for, in order."""

    def __init__(self, root: Path = PAGES) -> None:
        self.requests: list[str] = []
        self._closing = threading.Event()
        server = self

        class Handler(SimpleHTTPRequestHandler):
            def __init__(self, *args, **kwargs) -> None:
                super().__init__(*args, directory=str(root), **kwargs)

            def do_GET(self) -> None:  # noqa: N802 - the stdlib's name
                server.requests.append(self.path)
                if self.path.startswith("/hang"):
                    server._closing.wait(HANG_S)
                    return  # no response at all: the connection just closes
                if self.path.startswith("/redirect?to="):  # an HTTP redirect, wherever ?to= says
                    self.send_response(302)
                    self.send_header("Location", unquote(self.path.removeprefix("/redirect?to=")))
                    self.end_headers()
                    return
                if self.path.startswith("/touched"):  # the pages' beacon: "a person touched me"
                    self.send_response(204)
                    self.end_headers()
                    return
                super().do_GET()

            def log_message(self, format: str, *args: object) -> None:  # noqa: A002 - the stdlib's name
                pass

        class Server(ThreadingHTTPServer):
            def handle_error(self, request, client_address) -> None:  # noqa: ANN001 - the stdlib's signature
                pass  # a page closed while its response was on the way: nothing to report

        self._httpd = Server(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self.port = self._httpd.server_address[1]
        self.origin = f"http://127.0.0.1:{self.port}"
        self._thread = threading.Thread(target=self._httpd.serve_forever, name=f"hostile-{self.port}", daemon=True)
        self._thread.start()

    def url(self, path: str) -> str:
        return f"{self.origin}/{path}"

    def touched(self) -> list[str]:
        return [path for path in self.requests if path.startswith("/touched")]

    def wait_for(self, path: str, timeout_s: float = 2.0) -> bool:
        """Whether a request for ``path`` arrives within ``timeout_s`` (a beacon is sent asynchronously)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(p.startswith(path) for p in self.requests):
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self._closing.set()
        self._httpd.shutdown()
        self._httpd.server_close()
