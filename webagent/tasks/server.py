"""Serving MiniWoB++'s task pages (from the installed ``miniwob`` package) over local HTTP."""

from __future__ import annotations

import functools
import importlib.util
import sys
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from webagent.core.errors import WebAgentError


class MiniWoBNotFoundError(WebAgentError):
    """The miniwob package (which ships the task pages) is not installed, or a task name is unknown."""


@functools.cache
def miniwob_html_dir() -> Path:
    """``site-packages/miniwob/html``, found without importing miniwob (its import registers gymnasium envs)."""
    spec = importlib.util.find_spec("miniwob")
    if spec is None or not spec.submodule_search_locations:
        raise MiniWoBNotFoundError("the `miniwob` package is not installed: pip install miniwob")
    html = Path(list(spec.submodule_search_locations)[0]) / "html"
    if not (html / "miniwob").is_dir():
        raise MiniWoBNotFoundError(f"{html}/miniwob not found: the miniwob package looks incomplete")
    return html


def list_miniwob_tasks() -> list[str]:
    """Every MiniWoB task page (``html/miniwob/*.html``) plus the ``flight.<site>`` wrappers, sorted."""
    html = miniwob_html_dir()
    tasks = [p.stem for p in (html / "miniwob").glob("*.html")]
    tasks += [f"flight.{p.parent.name}" for p in (html / "flight").glob("*/wrapper.html")]
    return sorted(tasks)


def task_path(name: str) -> str:
    """The page of ``name`` relative to the html root."""
    if name.startswith("flight."):
        path = f"flight/{name.removeprefix('flight.')}/wrapper.html"
    else:
        path = f"miniwob/{name}.html"
    if not (miniwob_html_dir() / path).is_file():
        raise MiniWoBNotFoundError(f"unknown MiniWoB task {name!r}: {miniwob_html_dir() / path} does not exist")
    return path


class _QuietServer(ThreadingHTTPServer):
    def handle_error(self, request: object, client_address: object) -> None:
        # A page closed while its files were still arriving: the browser hung up, nothing went wrong here.
        # Anything else is still printed as the standard library does.
        if not isinstance(sys.exc_info()[1], ConnectionError):
            super().handle_error(request, client_address)


class _QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 - stdlib signature
        pass  # one log line per request would swamp training output


class StaticServer:
    """A ThreadingHTTPServer on 127.0.0.1 (random port) serving one folder, in a daemon thread."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        handler = functools.partial(_QuietHandler, directory=str(self.root))
        self._httpd = _QuietServer(("127.0.0.1", 0), handler)
        self._httpd.daemon_threads = True
        self.port = self._httpd.server_address[1]
        self._thread = threading.Thread(target=self._httpd.serve_forever, name=f"http-{self.root.name}", daemon=True)
        self._thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()


class MiniWoBServer(StaticServer):
    """Serves miniwob's html/ directory. Flight tasks need http (their wrapper reads an iframe, which file://
    forbids); one server per process is enough, see ``shared()``.
    """

    _shared: MiniWoBServer | None = None
    _shared_lock = threading.Lock()

    def __init__(self, root: Path | None = None) -> None:
        super().__init__(root or miniwob_html_dir())

    @classmethod
    def shared(cls) -> MiniWoBServer:
        """The process-wide server, started on first use."""
        with cls._shared_lock:
            if cls._shared is None:
                cls._shared = cls()
            return cls._shared

    def url_for(self, task_name: str) -> str:
        return self.base_url + task_path(task_name)
