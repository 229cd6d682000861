"""``Browser`` and ``BrowserPage``: the blocking mirrors of AsyncBrowser and AsyncBrowserPage, with the same methods
and arguments, each call run on a private event-loop thread."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Coroutine, Iterable
from typing import Any, TypeVar

from webagent.browser.browser import AsyncBrowser
from webagent.browser.origins import OriginLock
from webagent.browser.page import AsyncBrowserPage
from webagent.browser.snapshot import PageSnapshot
from webagent.browser.tab import DEFAULT_TIMEOUT_S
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


class BrowserPage:
    """The blocking mirror of AsyncBrowserPage: the same methods with the same arguments."""

    def __init__(self, page: AsyncBrowserPage, runner: LoopThread) -> None:
        self.page = page
        self._run = runner.run

    @property
    def raw(self) -> Any:
        return self.page.raw

    @property
    def url(self) -> str:
        return self.page.url

    def goto(self, url: str, timeout_s: float | None = None, wait_until: str = "load") -> None:
        self._run(self.page.goto(url, timeout_s, wait_until))

    def observe(self, timeout_s: float | None = None) -> list[DOMElement]:
        return self._run(self.page.observe(timeout_s))

    def snapshot(self, timeout_s: float | None = None) -> PageSnapshot:
        return self._run(self.page.snapshot(timeout_s))

    def act(self, action: ElementAction | Terminate, timeout_s: float | None = None) -> None:
        self._run(self.page.act(action, timeout_s))

    def evaluate(self, js: str, arg: Any = None, timeout_s: float | None = None) -> Any:
        return self._run(self.page.evaluate(js, arg, timeout_s))

    def lock_origins(self, allowed: Iterable[str]) -> OriginLock:
        return self._run(self.page.lock_origins(allowed))

    def unlock_origins(self) -> None:
        self._run(self.page.unlock_origins())

    def evaluate_then_snapshot(self, js: str, arg: Any = None, timeout_s: float | None = None
                               ) -> tuple[Any, PageSnapshot | None]:
        return self._run(self.page.evaluate_then_snapshot(js, arg, timeout_s))

    def wait_for_navigation(self, since: int, timeout_s: float) -> bool:
        return self._run(self.page.wait_for_navigation(since, timeout_s))

    def detach(self) -> None:
        self._run(self.page.detach())

    def close(self) -> None:
        self._run(self.page.close())


class Browser:
    """The blocking mirror of AsyncBrowser:
    ``with Browser.launch() as browser: page = browser.new_page(); page.goto(url); page.observe()``."""

    def __init__(self, browser: AsyncBrowser, runner: LoopThread) -> None:
        self.browser = browser
        self._runner = runner

    @classmethod
    def launch(cls, headless: bool = True, executable_path: str | None = None, timeout_s: float = 30.0) -> Browser:
        runner = shared_loop()
        return cls(runner.run(AsyncBrowser.launch(headless, executable_path, timeout_s)), runner)

    def new_page(self, viewport: dict[str, int] | None = None, timeout_s: float = DEFAULT_TIMEOUT_S) -> BrowserPage:
        return BrowserPage(self._runner.run(self.browser.new_page(viewport, timeout_s)), self._runner)

    def is_connected(self) -> bool:
        return self.browser.is_connected()

    def restart(self, if_generation: int | None = None) -> None:
        self._runner.run(self.browser.restart(if_generation))

    def close(self) -> None:
        self._runner.run(self.browser.close())

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
