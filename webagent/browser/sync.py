"""Blocking facade over the async browser: the same methods, run on a private event-loop thread."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Coroutine
from typing import Any, TypeVar

from webagent.browser.browser import Browser
from webagent.browser.page import BrowserPage
from webagent.browser.snapshot import PageSnapshot
from webagent.core import DOMElement, ElementAction, Terminate

T = TypeVar("T")


class LoopThread:
    """An asyncio loop on a daemon thread; ``run(coro)`` blocks until the coroutine finishes there."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name="webagent-loop", daemon=True)
        self._thread.start()

    def run(self, coro: Coroutine[Any, Any, T]) -> T:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result()

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout=5)


_shared: LoopThread | None = None
_shared_lock = threading.Lock()


def shared_loop() -> LoopThread:
    """The process-wide runner every sync facade uses (Playwright objects stay on the loop that made them)."""
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = LoopThread()
        return _shared


class SyncBrowserPage:
    def __init__(self, page: BrowserPage, runner: LoopThread) -> None:
        self.page = page
        self._run = runner.run

    @property
    def raw(self) -> Any:
        return self.page.raw

    def goto(self, url: str, timeout_s: float = 30.0) -> None:
        self._run(self.page.goto(url, timeout_s=timeout_s))

    def observe(self) -> list[DOMElement]:
        return self._run(self.page.observe())

    def snapshot(self) -> PageSnapshot:
        return self._run(self.page.snapshot())

    def act(self, action: ElementAction | Terminate) -> None:
        self._run(self.page.act(action))

    def evaluate(self, js: str, arg: Any = None) -> Any:
        return self._run(self.page.evaluate(js, arg))

    def close(self) -> None:
        self._run(self.page.close())


class SyncBrowser:
    """``with SyncBrowser.launch() as browser: page = browser.new_page(); page.goto(url); page.observe()``."""

    def __init__(self, browser: Browser, runner: LoopThread) -> None:
        self.browser = browser
        self._runner = runner

    @classmethod
    def launch(cls, headless: bool = True, executable_path: str | None = None, timeout_s: float = 30.0) -> SyncBrowser:
        runner = shared_loop()
        return cls(runner.run(Browser.launch(headless, executable_path, timeout_s)), runner)

    def new_page(self, viewport: dict[str, int] | None = None) -> SyncBrowserPage:
        return SyncBrowserPage(self._runner.run(self.browser.new_page(viewport)), self._runner)

    def is_connected(self) -> bool:
        return self.browser.is_connected()

    def restart(self) -> None:
        self._runner.run(self.browser.restart())

    def close(self) -> None:
        self._runner.run(self.browser.close())

    def __enter__(self) -> SyncBrowser:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
