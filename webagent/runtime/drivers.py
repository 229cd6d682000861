"""Answer the episode loop's page requests: asynchronously on a webagent BrowserPage (which a Playwright async
Page is wrapped into) or synchronously on a user's Playwright sync Page. Both reuse the browser layer's DOM
extraction (extract_dom.js) and real mouse/keyboard input, so every page path observes and acts alike."""

from __future__ import annotations

import asyncio
from collections.abc import Generator
from pathlib import Path
from typing import Any, TypeVar

from playwright.async_api import Error as PlaywrightError
from playwright.async_api import Page as AsyncPage
from playwright.sync_api import Page as SyncPage

from webagent.browser import BrowserError, BrowserPage, NavigationError, PageSnapshot
from webagent.browser.page import INSTALL_AND_OBSERVE_JSON_JS, LOCATE_JS, OBSERVE_JSON_JS, check_located, snapshot_from_json
from webagent.core.actions import Type
from webagent.core.errors import InvalidActionError
from webagent.runtime.episode import Act, ActFailed, Evaluate, Observe, Request, Screenshot, TaskOutcome
from webagent.tasks.base import SnapshotOutcome, Task

T = TypeVar("T")
DEFAULT_TIMEOUT_S = 10.0
# A click may start a navigation: observing then hits the dying document. Wait for the new one to load and
# observe again, this many times at most.
OBSERVE_ATTEMPTS = 3


def wrap_async_page(page: AsyncPage, timeout_s: float = DEFAULT_TIMEOUT_S) -> BrowserPage:
    """A user's Playwright async Page as a BrowserPage (our extractor is installed on first observation)."""

    def connected() -> bool:
        browser = page.context.browser
        return browser is None or browser.is_connected()

    return BrowserPage(page, page.context, connected, timeout_s=timeout_s)


class AsyncDriver:
    def __init__(self, page: BrowserPage, task: Task | None = None) -> None:
        self.page, self.task = page, task

    async def handle(self, request: Request) -> Any:
        if isinstance(request, Observe):
            return await self._observe()
        if isinstance(request, Act):
            try:
                await self.page.act(request.action)
            except (BrowserError, InvalidActionError) as error:
                return ActFailed(error)
            return None
        if isinstance(request, Evaluate):
            return await self.page.evaluate(request.js, request.arg)
        if isinstance(request, Screenshot):
            request.path.parent.mkdir(parents=True, exist_ok=True)
            await self._timed(self.page.raw.screenshot(path=str(request.path)))
            return None
        if isinstance(request, TaskOutcome):
            if self.task is None:
                return None
            if isinstance(self.task, SnapshotOutcome):
                outcome = self.task.outcome_from_snapshot(request.snapshot)
            else:
                outcome = await self.task.outcome()
            return None if outcome is None else (outcome.reward > 0, outcome.reason or f"task reward {outcome.reward:+g}")
        raise TypeError(f"unknown page request {request!r}")

    async def _observe(self) -> PageSnapshot:
        for attempt in range(OBSERVE_ATTEMPTS):
            try:
                return await self.page.snapshot()
            except NavigationError:
                if attempt == OBSERVE_ATTEMPTS - 1:
                    raise
                await self._timed(self.page.raw.wait_for_load_state("load", timeout=self.page.timeout_s * 1000))
        raise AssertionError("unreachable")

    async def _timed(self, call: Any) -> Any:
        try:
            return await asyncio.wait_for(call, self.page.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError) as error:
            raise BrowserError(f"{self.page.url}: {str(error).splitlines()[0] if str(error) else 'timed out'}") from error

    async def goto(self, url: str) -> None:
        await self.page.goto(url)

    async def start_trace(self) -> None:
        await self._timed(self.page.raw.context.tracing.start(screenshots=True, snapshots=True))

    async def stop_trace(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        await self._timed(self.page.raw.context.tracing.stop(path=str(path)))


class SyncPlaywrightDriver:
    """A user's Playwright sync Page (its calls must stay on the user's thread, so no event loop here).
    Playwright's own timeouts apply; ``page.evaluate`` has none of its own."""

    def __init__(self, page: SyncPage, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.page, self.timeout_ms = page, timeout_s * 1000
        self._doc: str | None = None

    def _call(self, what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except PlaywrightError as error:  # the sync API raises the same Error class
            raise BrowserError(f"{what} on {self.page.url}: {str(error).splitlines()[0]}") from error

    def handle(self, request: Request) -> Any:
        if isinstance(request, Observe):
            return self._observe()
        if isinstance(request, Act):
            try:
                self._act(request)
            except (BrowserError, InvalidActionError) as error:
                return ActFailed(error)
            return None
        if isinstance(request, Evaluate):
            return self._call("evaluate", self.page.evaluate, request.js, request.arg)
        if isinstance(request, Screenshot):
            request.path.parent.mkdir(parents=True, exist_ok=True)
            self._call("screenshot", self.page.screenshot, path=str(request.path), timeout=self.timeout_ms)
            return None
        if isinstance(request, TaskOutcome):
            return None  # tasks are async; a sync page run uses the success expression or MiniWoB's reward
        raise TypeError(f"unknown page request {request!r}")

    def _observe(self) -> PageSnapshot:
        for attempt in range(OBSERVE_ATTEMPTS):
            try:
                text = self.page.evaluate(OBSERVE_JSON_JS) or self.page.evaluate(INSTALL_AND_OBSERVE_JSON_JS)
                break
            except PlaywrightError as error:  # most likely a navigation under way: wait for the new document
                if attempt == OBSERVE_ATTEMPTS - 1:
                    raise BrowserError(f"observe {self.page.url}: {str(error).splitlines()[0]}") from error
                self._call("observe", self.page.wait_for_load_state, "load", timeout=self.timeout_ms)
        snapshot = snapshot_from_json(text)
        self._doc = snapshot.doc_id
        return snapshot

    def _act(self, request: Act) -> None:
        action, what = request.action, f"{request.action} on {self.page.url}"
        typing = isinstance(action, Type)
        target = self._call(what, self.page.evaluate, LOCATE_JS, [action.ref, self._doc, typing])
        target = check_located(what, action.ref, target, self.page.url)
        if isinstance(action, Type):  # locate() focused the element and selected its content
            self._call(what, self.page.keyboard.type, action.text)
        else:
            self._call(what, self.page.mouse.click, target["x"], target["y"])

    def goto(self, url: str) -> None:
        self._call("goto", self.page.goto, url, timeout=self.timeout_ms)

    def start_trace(self) -> None:
        self._call("trace", self.page.context.tracing.start, screenshots=True, snapshots=True)

    def stop_trace(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._call("trace", self.page.context.tracing.stop, path=str(path))


def drive_sync(loop: Generator[Request, Any, T], driver: SyncPlaywrightDriver) -> T:
    try:
        request = next(loop)
        while True:
            request = loop.send(driver.handle(request))
    except StopIteration as stop:
        return stop.value


async def drive_async(loop: Generator[Request, Any, T], driver: AsyncDriver) -> T:
    try:
        request = next(loop)
        while True:
            request = loop.send(await driver.handle(request))
    except StopIteration as stop:
        return stop.value


