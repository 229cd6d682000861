"""Answer the episode loop's page requests: asynchronously on a webagent AsyncBrowserPage (which a Playwright async
Page is wrapped into) or synchronously on a user's Playwright sync Page (a UserSyncPage).

Both pages run one implementation of observing, acting and locking (webagent/browser/steps.py), and the drivers
share theirs the same way: each request is answered by steps written once below (``DriverBase``), which the
async driver awaits and the sync driver runs on the user's thread. So every page path observes and acts alike:
the same input events, the same checks, the same errors."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Generator
from pathlib import Path
from typing import Any, TypeVar

from playwright.async_api import Error as PlaywrightError
from playwright.async_api import Page as AsyncPage
from playwright.sync_api import Page as SyncPage

from webagent.browser import BrowserError, AsyncBrowserPage, NavigationError, PageSnapshot
from webagent.browser.steps import Call, Steps
from webagent.browser.sync_page import UserSyncPage
from webagent.browser.tab import DEFAULT_TIMEOUT_S
from webagent.core.errors import InvalidActionError
from webagent.runtime.episode import Act, ActFailed, AskOutcome, Evaluate, LockOrigins, Observe, Request, Screenshot
from webagent.tasks.base import SnapshotOutcome, Task

T = TypeVar("T")
# A click may start a navigation: observing then hits the dying document. Wait for the new one to load and
# observe again, this many times at most.
OBSERVE_ATTEMPTS = 3
# An observation of a page that says it is navigating away waits this long for the navigation to commit (or the
# origin lock to block it) before it is taken again: one that never ends (a 204, a download) then stays put.
NAVIGATION_SETTLE_S = 2.0
# What a driver drives: both run the same page logic, one on each of Playwright's APIs.
DrivenPage = AsyncBrowserPage | UserSyncPage


class UserPage(AsyncBrowserPage):
    """A user's Playwright async Page, as a AsyncBrowserPage for one run: the driver detaches it afterwards."""


def wrap_async_page(page: AsyncPage, timeout_s: float = DEFAULT_TIMEOUT_S) -> AsyncBrowserPage:
    """A user's Playwright async Page as a AsyncBrowserPage (our extractor is installed on first observation)."""

    def connected() -> bool:
        browser = page.context.browser
        return browser is None or browser.is_connected()

    return UserPage(page, page.context, connected, timeout_s=timeout_s)


class DriverBase:
    """How each page request is answered, as steps of the page's logic; a subclass runs them on its API."""

    def __init__(self, tab: DrivenPage, task: Task | None = None) -> None:
        self.tab, self.task = tab, task
        self._waited: tuple[str, str] | None = None  # (document, URL) of the last navigation waited for

    def handle_steps(self, request: Request) -> Steps[Any]:
        tab = self.tab
        if isinstance(request, Observe):
            return (yield from self._observe_steps())
        if isinstance(request, Act):
            try:
                yield from tab.act_steps(request.action)
            except (BrowserError, InvalidActionError) as error:
                return ActFailed(error)
            return None
        if isinstance(request, Evaluate):
            return (yield from tab.evaluate_steps(request.js, request.arg))
        if isinstance(request, Screenshot):
            request.path.parent.mkdir(parents=True, exist_ok=True)
            yield from self._timed_steps(lambda: tab.raw.screenshot(path=str(request.path),
                                                                    timeout=tab.timeout_s * 1000))
            return None
        if isinstance(request, AskOutcome):
            if self.task is None:  # (always on a sync page: tasks are async, a sync run has none)
                return None
            if isinstance(self.task, SnapshotOutcome):
                outcome = self.task.outcome_from_snapshot(request.snapshot)
            else:
                outcome = yield Call(self.task.outcome)
            return None if outcome is None else (outcome.reward > 0, outcome.reason or f"task reward {outcome.reward:+g}")
        if isinstance(request, LockOrigins):
            yield from tab.lock_origins_steps(request.allowed)
            return None
        raise TypeError(f"unknown page request {request!r}")

    def _observe_steps(self) -> Steps[PageSnapshot]:
        """An observation of the page as it is after the last action: where that action started a navigation
        (a link, a script), of the document it led to, or with what the origin lock refused."""
        tab = self.tab
        since = tab.navigations
        snapshot = yield from self._observe_once_steps()
        if snapshot.leaving is not None and (snapshot.doc_id, snapshot.leaving) != self._waited:
            self._waited = (snapshot.doc_id, snapshot.leaving)
            if (yield from tab.wait_for_navigation_steps(since, min(NAVIGATION_SETTLE_S, tab.timeout_s))):
                if not tab.lock_refused():
                    try:
                        yield from self._wait_for_load_steps()
                    except BrowserError:
                        pass  # a document that never finishes loading can still be observed as it is
                snapshot = yield from self._observe_once_steps()
        return snapshot

    def _observe_once_steps(self) -> Steps[PageSnapshot]:
        for attempt in range(OBSERVE_ATTEMPTS):
            try:
                return (yield from self.tab.snapshot_steps())
            except NavigationError:
                if attempt == OBSERVE_ATTEMPTS - 1:
                    raise
                yield from self._wait_for_load_steps()
        raise AssertionError("unreachable")

    def _wait_for_load_steps(self) -> Steps[None]:
        tab = self.tab
        yield from self._timed_steps(lambda: tab.raw.wait_for_load_state("load", timeout=tab.timeout_s * 1000))

    def _timed_steps(self, start: Callable[[], Any]) -> Steps[Any]:
        """A Playwright call of the driver's own (not the page logic's), any failure of it a BrowserError."""
        try:
            return (yield Call(start, self.tab.timeout_s))
        except (asyncio.TimeoutError, PlaywrightError) as error:
            raise BrowserError(f"{self.tab.url}: {str(error).splitlines()[0] if str(error) else 'timed out'}"
                               ) from error

    def goto_steps(self, url: str) -> Steps[None]:
        try:
            yield from self.tab.goto_steps(url)
        except NavigationError:
            # The page's own script navigated again before it loaded (a redirect by script): the run starts
            # wherever that went, and the episode judges the browser's URL against the origin of ``url``.
            yield from self._wait_for_load_steps()

    def start_trace_steps(self) -> Steps[None]:
        yield from self._timed_steps(lambda: self.tab.raw.context.tracing.start(screenshots=True, snapshots=True))

    def stop_trace_steps(self, path: Path) -> Steps[None]:
        path.parent.mkdir(parents=True, exist_ok=True)
        yield from self._timed_steps(lambda: self.tab.raw.context.tracing.stop(path=str(path)))


class AsyncDriver(DriverBase):
    def __init__(self, page: AsyncBrowserPage, task: Task | None = None) -> None:
        super().__init__(page, task)
        self.page = page

    async def handle(self, request: Request) -> Any:
        return await self.page.run_steps(self.handle_steps(request))

    async def goto(self, url: str) -> None:
        await self.page.run_steps(self.goto_steps(url))

    async def close(self) -> None:
        """End what the run set up on the page (its origin lock); the page itself stays the caller's."""
        if isinstance(self.page, UserPage):
            await self.page.detach()
        else:
            await self.page.unlock_origins()

    async def start_trace(self) -> None:
        await self.page.run_steps(self.start_trace_steps())

    async def stop_trace(self, path: Path) -> None:
        await self.page.run_steps(self.stop_trace_steps(path))


class Driver(DriverBase):
    """A user's Playwright sync Page (``page``), driven on the user's thread through a UserSyncPage (``user_page``,
    the driver's ``tab``): Playwright's own timeouts apply, and ``evaluate`` has none of its own."""

    def __init__(self, page: SyncPage, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.user_page = UserSyncPage(page, timeout_s)
        super().__init__(self.user_page)
        self.page = page

    def handle(self, request: Request) -> Any:
        return self.user_page.run_steps(self.handle_steps(request))

    def goto(self, url: str) -> None:
        self.user_page.run_steps(self.goto_steps(url))

    def close(self) -> None:
        """End what the run set up on the page (its origin lock, listeners, DevTools session)."""
        self.user_page.detach()

    def start_trace(self) -> None:
        self.user_page.run_steps(self.start_trace_steps())

    def stop_trace(self, path: Path) -> None:
        self.user_page.run_steps(self.stop_trace_steps(path))


def drive(loop: Generator[Request, Any, T], driver: Driver) -> T:
    try:
        request = next(loop)
        while True:
            request = loop.send(driver.handle(request))
    except StopIteration as stop:
        return stop.value
    finally:
        driver.close()


async def async_drive(loop: Generator[Request, Any, T], driver: AsyncDriver) -> T:
    try:
        request = next(loop)
        while True:
            request = loop.send(await driver.handle(request))
    except StopIteration as stop:
        return stop.value
    finally:
        await driver.close()
