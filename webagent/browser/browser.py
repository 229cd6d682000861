"""A Chromium instance driven by Playwright's async API, with isolated pages and crash restart."""

from __future__ import annotations

import asyncio
import uuid
from typing import Any

from playwright.async_api import Browser as PlaywrightBrowser
from playwright.async_api import Error as PlaywrightError
from playwright.async_api import Playwright, async_playwright

from webagent.browser.errors import BrowserCrashedError, BrowserError, BrowserTimeoutError
from webagent.browser.install import LAUNCH_ARGS, find_browser
from webagent.browser.page import DEFAULT_TIMEOUT_S, EXTRACT_JS, AsyncBrowserPage
from webagent.browser.processes import MARKER_SWITCH, find_main_pid, group_pids, kill_group

# MiniWoB pages are 160x210 plus the instruction; a small viewport keeps rendering cheap.
DEFAULT_VIEWPORT = {"width": 500, "height": 400}


class AsyncBrowser:
    """``browser = await AsyncBrowser.launch()``; ``page = await browser.new_page()``; ``await browser.close()``."""

    def __init__(self, playwright: Playwright, headless: bool, executable_path: str, timeout_s: float) -> None:
        self._playwright = playwright
        self._headless = headless
        self.executable_path = executable_path
        self.timeout_s = timeout_s
        self._browser: PlaywrightBrowser | None = None
        self.pid: int | None = None  # the main Chromium process; its pid is also the process group id
        self.generation = 0  # bumped on every (re)launch so concurrent users restart only once
        self._restart_lock = asyncio.Lock()

    @classmethod
    async def launch(cls, headless: bool = True, executable_path: str | None = None,
                     timeout_s: float = 30.0) -> AsyncBrowser:
        install = find_browser(executable_path)
        playwright = await async_playwright().start()
        browser = cls(playwright, headless, install.executable_path, timeout_s)
        try:
            await browser._launch()
        except BaseException:
            await playwright.stop()
            raise
        return browser

    async def _launch(self) -> None:
        marker = uuid.uuid4().hex
        try:
            self._browser = await asyncio.wait_for(
                self._playwright.chromium.launch(
                    executable_path=self.executable_path, headless=self._headless,
                    args=[*LAUNCH_ARGS, MARKER_SWITCH + marker], timeout=self.timeout_s * 1000),
                self.timeout_s + 5)
        except asyncio.TimeoutError as exc:
            raise BrowserTimeoutError(f"launching {self.executable_path}: no answer in {self.timeout_s}s") from exc
        except PlaywrightError as exc:
            raise BrowserError(f"launching {self.executable_path} failed: {str(exc).splitlines()[0]}") from exc
        self.pid = find_main_pid(marker)
        self.generation += 1

    def is_connected(self) -> bool:
        return self._browser is not None and self._browser.is_connected()

    @property
    def version(self) -> str:
        return self._browser.version if self._browser is not None else ""

    def process_ids(self) -> list[int]:
        """Every live OS process of this Chromium instance (empty once it is fully gone)."""
        return group_pids(self.pid) if self.pid is not None else []

    async def new_page(self, viewport: dict[str, int] | None = None,
                       timeout_s: float = DEFAULT_TIMEOUT_S) -> AsyncBrowserPage:
        """A page in its own BrowserContext (no shared cookies/storage), with our extractor pre-installed."""
        if not self.is_connected():
            raise BrowserCrashedError("new_page: the browser is not running (call restart())")
        assert self._browser is not None
        try:
            context = await asyncio.wait_for(
                self._browser.new_context(viewport=viewport or DEFAULT_VIEWPORT), timeout_s)
            await asyncio.wait_for(context.add_init_script(script=EXTRACT_JS), timeout_s)
            page = await asyncio.wait_for(context.new_page(), timeout_s)
        except asyncio.TimeoutError as exc:
            raise BrowserTimeoutError(f"new_page: no answer within {timeout_s}s") from exc
        except PlaywrightError as exc:
            if not self.is_connected():
                raise BrowserCrashedError(f"new_page: the browser died ({exc})") from exc
            raise BrowserError(f"new_page: {str(exc).splitlines()[0]}") from exc
        return AsyncBrowserPage(page, context, self.is_connected, timeout_s=timeout_s)

    async def _shutdown(self) -> None:
        if self._browser is not None and self._browser.is_connected():
            try:
                await asyncio.wait_for(self._browser.close(), 10.0)
            except (asyncio.TimeoutError, PlaywrightError):
                pass
        self._browser = None
        if self.pid is not None:
            kill_group(self.pid)  # whatever survived a crash or a hung close

    async def restart(self, if_generation: int | None = None) -> None:
        """Kill this Chromium (all its processes) and launch a fresh one. Old pages become unusable.

        ``if_generation``: restart only if no one else has restarted since that generation was seen, so
        several pages that saw the same crash cause one restart.
        """
        async with self._restart_lock:
            if if_generation is not None and if_generation != self.generation and self.is_connected():
                return
            await self._shutdown()
            await self._launch()

    async def close(self) -> None:
        await self._shutdown()
        try:
            await asyncio.wait_for(self._playwright.stop(), 10.0)
        except (asyncio.TimeoutError, PlaywrightError):
            pass

    async def __aenter__(self) -> AsyncBrowser:
        return self

    async def __aexit__(self, *exc: Any) -> None:
        await self.close()
