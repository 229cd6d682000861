"""Answer the episode loop's page requests: asynchronously on a webagent BrowserPage (which a Playwright async
Page is wrapped into) or synchronously on a user's Playwright sync Page. Both reuse the browser layer's DOM
extraction (extract_dom.js) and real mouse/keyboard input, so every page path observes and acts alike."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Generator
from pathlib import Path
from typing import Any, TypeVar

from playwright.async_api import Error as PlaywrightError
from playwright.async_api import Page as AsyncPage
from playwright.sync_api import Page as SyncPage

from webagent.browser import BrowserError, BrowserPage, NavigationError, OriginLockedError, PageSnapshot, StaleRefError
from webagent.browser.origins import OriginLock, request_place
from webagent.browser.page import (
    DEFAULT_TIMEOUT_S,
    HELPER_JS,
    LOAD_TIMEOUTS,
    LOCATE_JS,
    OBSERVE_JS,
    WINDOW_SETTLE_S,
    locate_mode,
    send_input,
)
from webagent.browser.snapshot import check_located, snapshot_from_json
from webagent.core.errors import InvalidActionError
from webagent.runtime.episode import Act, ActFailed, Evaluate, LockOrigins, Observe, Request, Screenshot, TaskOutcome
from webagent.tasks.base import SnapshotOutcome, Task

T = TypeVar("T")
# A click may start a navigation: observing then hits the dying document. Wait for the new one to load and
# observe again, this many times at most.
OBSERVE_ATTEMPTS = 3
# An observation of a page that says it is navigating away waits this long for the navigation to commit (or the
# origin lock to block it) before it is taken again: one that never ends (a 204, a download) then stays put.
NAVIGATION_SETTLE_S = 2.0


class UserPage(BrowserPage):
    """A user's Playwright async Page, as a BrowserPage for one run: the driver detaches it afterwards."""


def wrap_async_page(page: AsyncPage, timeout_s: float = DEFAULT_TIMEOUT_S) -> BrowserPage:
    """A user's Playwright async Page as a BrowserPage (our extractor is installed on first observation)."""

    def connected() -> bool:
        browser = page.context.browser
        return browser is None or browser.is_connected()

    return UserPage(page, page.context, connected, timeout_s=timeout_s)


class AsyncDriver:
    def __init__(self, page: BrowserPage, task: Task | None = None) -> None:
        self.page, self.task = page, task
        self._waited: tuple[str, str] | None = None  # (document, URL) of the last navigation waited for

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
        if isinstance(request, LockOrigins):
            await self.page.lock_origins(request.allowed)
            return None
        raise TypeError(f"unknown page request {request!r}")

    async def _observe(self) -> PageSnapshot:
        """An observation of the page as it is after the last action: where that action started a navigation
        (a link, a script), of the document it led to, or with what the origin lock refused."""
        since = self.page.navigations
        snapshot = await self._observe_once()
        if snapshot.leaving is not None and (snapshot.doc_id, snapshot.leaving) != self._waited:
            self._waited = (snapshot.doc_id, snapshot.leaving)
            if await self.page.wait_for_navigation(since, min(NAVIGATION_SETTLE_S, self.page.timeout_s)):
                if not self.page.lock_refused():
                    try:
                        await self._wait_for_load()
                    except BrowserError:
                        pass  # a document that never finishes loading can still be observed as it is
                snapshot = await self._observe_once()
        return snapshot

    async def _observe_once(self) -> PageSnapshot:
        for attempt in range(OBSERVE_ATTEMPTS):
            try:
                return await self.page.snapshot()
            except NavigationError:
                if attempt == OBSERVE_ATTEMPTS - 1:
                    raise
                await self._wait_for_load()
        raise AssertionError("unreachable")

    async def _wait_for_load(self) -> None:
        await self._timed(self.page.raw.wait_for_load_state("load", timeout=self.page.timeout_s * 1000))

    async def _timed(self, call: Any) -> Any:
        try:
            return await asyncio.wait_for(call, self.page.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError) as error:
            raise BrowserError(f"{self.page.url}: {str(error).splitlines()[0] if str(error) else 'timed out'}") from error

    async def goto(self, url: str) -> None:
        try:
            await self.page.goto(url)
        except NavigationError:
            # The page's own script navigated again before it loaded (a redirect by script): the run starts
            # wherever that went, and the episode judges the browser's URL against the origin of ``url``.
            await self._wait_for_load()

    async def close(self) -> None:
        """End what the run set up on the page (its origin lock); the page itself stays the caller's."""
        if isinstance(self.page, UserPage):
            await self.page.detach()
        else:
            await self.page.unlock_origins()

    async def start_trace(self) -> None:
        await self._timed(self.page.raw.context.tracing.start(screenshots=True, snapshots=True))

    async def stop_trace(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        await self._timed(self.page.raw.context.tracing.stop(path=str(path)))


def _navigated(error: PlaywrightError) -> bool:
    message = str(error)
    return "context was destroyed" in message or "navigat" in message.lower()


class SyncPlaywrightDriver:
    """A user's Playwright sync Page (its calls must stay on the user's thread, so no event loop here).
    Playwright's own timeouts apply; ``page.evaluate`` has none of its own. Observes and acts like BrowserPage:
    through a handle on the helper of the observed document, at the browser's URL, under the same origin lock."""

    def __init__(self, page: SyncPage, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.page, self.timeout_ms = page, timeout_s * 1000
        self._helper: Any = None  # sync JSHandle of the current document's helper (None: take it on next use)
        self._observed: Any = None  # ... of the document of the last observation
        self._doc: str | None = None
        self.lock: OriginLock | None = None
        self.navigations = 0  # as BrowserPage.navigations
        self._waited: tuple[str, str] | None = None
        self._windows_opened = self._windows_judged = 0  # as BrowserPage's
        self._cdp: Any = None  # a DevTools session (False: not Chromium)
        self._top_frame_id: str | None = None
        page.on("framenavigated", self._on_navigated)

    def _on_navigated(self, frame: Any) -> None:
        if frame.parent_frame is None:
            self._helper = None
            self.navigations += 1

    @property
    def url(self) -> str:
        return self.page.url if self.lock is None else self.lock.page_url(self.page.url)

    def _call(self, what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except PlaywrightError as error:  # the sync API raises the same Error class
            raise BrowserError(f"{what} on {self.url}: {str(error).splitlines()[0]}") from error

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
        if isinstance(request, LockOrigins):
            self._lock(request.allowed)
            return None
        raise TypeError(f"unknown page request {request!r}")

    def _call_helper(self, js: str, arg: Any = None) -> tuple[Any, Any]:
        """Like BrowserPage._call_helper: a handle from before the document changed is taken anew, once."""
        for attempt in range(2):
            fresh = self._helper is None
            if fresh:
                self._helper = self.page.evaluate_handle(HELPER_JS)
            helper = self._helper
            try:
                return helper, helper.evaluate(js, arg)
            except PlaywrightError as error:
                if self._helper is helper:
                    self._helper = None
                if fresh or attempt or not _navigated(error):
                    raise
        raise AssertionError("unreachable")

    def _observe(self) -> PageSnapshot:
        """As AsyncDriver._observe: after a navigation the last action started, of where it led."""
        since = self.navigations
        snapshot = self._observe_once()
        if snapshot.leaving is not None and (snapshot.doc_id, snapshot.leaving) != self._waited:
            self._waited = (snapshot.doc_id, snapshot.leaving)
            deadline = time.monotonic() + min(NAVIGATION_SETTLE_S, self.timeout_ms / 1000)
            while self.navigations == since and time.monotonic() < deadline:
                self._call("observe", self.page.wait_for_timeout, 10)  # lets Playwright deliver its events
            if self.navigations != since:
                if self.lock is None or not self.lock.refused:
                    try:
                        self.page.wait_for_load_state("load", timeout=self.timeout_ms)
                    except PlaywrightError:
                        pass  # a document that never finishes loading can still be observed as it is
                snapshot = self._observe_once()
        return snapshot

    def _observe_once(self) -> PageSnapshot:
        for attempt in range(OBSERVE_ATTEMPTS):
            try:
                helper, text = self._call_helper(OBSERVE_JS)
                break
            except PlaywrightError as error:  # most likely a navigation under way: wait for the new document
                if attempt == OBSERVE_ATTEMPTS - 1:
                    raise BrowserError(f"observe {self.url}: {str(error).splitlines()[0]}") from error
                self._call("observe", self.page.wait_for_load_state, "load", timeout=self.timeout_ms)
        snapshot = snapshot_from_json(text, self.url, tuple(self.lock.refused) if self.lock is not None else ())
        self._observed, self._doc = helper, snapshot.doc_id
        return snapshot

    def _check_origin(self, what: str) -> None:
        if self.lock is not None and not self.lock.allows(self.url):
            raise OriginLockedError(f"{what}: the page is on {self.url}, outside {sorted(self.lock.allowed)}; "
                                    "refusing to act on it")

    def _act(self, request: Act) -> None:
        action, what = request.action, f"{request.action} on {self.url}"
        if self._observed is None or self._doc is None:
            raise StaleRefError(f"{what}: observe the page before acting on it")
        self._check_origin(what)
        try:
            target = self._observed.evaluate(LOCATE_JS, [action.ref, self._doc, locate_mode(action)])
        except PlaywrightError as error:
            if _navigated(error):
                raise NavigationError(f"{what}: the page navigated away (now {self.url}) since it was observed"
                                      ) from error
            raise BrowserError(f"{what}: {str(error).splitlines()[0]}") from error
        target = check_located(what, action.ref, target, self.url)
        self._check_origin(what)
        opened = self._windows_opened
        self._call(what, send_input, self.page, action, target)  # as BrowserPage.act (Type: key by key)
        # as BrowserPage._settle_windows: the windows it opened show up (and a refused one is closed) first
        deadline = time.monotonic() + min(WINDOW_SETTLE_S, self.timeout_ms / 1000)
        while (self.lock is not None and self._windows_judged - opened < self._windows_opened - opened
               and time.monotonic() < deadline):
            self._call(what, self.page.wait_for_timeout, 10)

    # --- the origin lock (the same rules as BrowserPage.lock_origins, on this page only) -------------------------

    def _lock(self, allowed: frozenset[str]) -> None:
        self._unlock()
        self.lock = OriginLock(allowed)
        self.page.on("popup", self._on_popup)
        if self._cdp is None:
            try:
                self._cdp = self.page.context.new_cdp_session(self.page)
            except PlaywrightError:
                self._cdp = False  # not Chromium
            else:
                self._cdp.on("Page.windowOpen", self._on_window_open)
                self._cdp.on("Fetch.requestPaused", self._on_request_paused)
        if self._cdp:
            self._call("lock origins", self._cdp.send, "Page.enable")
        else:
            self._call("lock origins", self.page.route, self.lock.elsewhere, self._route)
            return
        # Document requests only, as BrowserPage.lock_origins does (the page's other requests and cache untouched)
        tree = self._call("lock origins", self._cdp.send, "Page.getFrameTree")
        self._top_frame_id = tree["frameTree"]["frame"]["id"]
        self._call("lock origins", self._cdp.send, "Fetch.enable", {"patterns": [
            {"urlPattern": "*", "resourceType": "Document", "requestStage": "Request"}]})

    def _on_request_paused(self, event: dict[str, Any]) -> None:
        lock, request_id = self.lock, event["requestId"]
        place = "page" if event.get("frameId") == self._top_frame_id else "frame"
        try:
            if lock is None or lock.allows_request(event["request"]["url"], True, place):
                self._cdp.send("Fetch.continueRequest", {"requestId": request_id})
            else:
                if place == "page":
                    self.navigations += 1
                self._cdp.send("Fetch.failRequest", {"requestId": request_id, "errorReason": "BlockedByClient"})
        except PlaywrightError:
            pass  # the page closed meanwhile

    def _unlock(self) -> None:
        lock = self.lock
        if lock is None:
            return
        self.lock = None
        self.page.remove_listener("popup", self._on_popup)
        try:
            if self._cdp:
                self._cdp.send("Fetch.disable")
            else:
                self.page.unroute(lock.elsewhere, self._route)
        except PlaywrightError:
            pass  # the page is going away

    def _route(self, route: Any) -> None:
        lock = self.lock
        try:
            request = route.request
            place = request_place(request)
            if lock is None or lock.allows_request(request.url, request.is_navigation_request(), place):
                route.fallback()
            else:
                if place == "page":
                    self.navigations += 1
                route.abort("blockedbyclient")
        except PlaywrightError:
            pass  # the page closed meanwhile

    def _on_window_open(self, _event: Any) -> None:
        if self.lock is not None:
            self._windows_opened += 1

    def _on_popup(self, popup: Any) -> None:
        lock = self.lock
        if lock is None:
            return
        self._windows_judged += 1
        if lock.on_window(popup.url):
            _close_quietly(popup)
            return

        def navigated(frame: Any) -> None:
            if self.lock is lock and frame.parent_frame is None and lock.on_window(frame.url):
                _close_quietly(popup)

        popup.on("framenavigated", navigated)

    def goto(self, url: str) -> None:
        try:
            self.page.goto(url, timeout=self.timeout_ms * LOAD_TIMEOUTS)
        except PlaywrightError as error:
            if not _navigated(error):
                raise BrowserError(f"goto on {self.url}: {str(error).splitlines()[0]}") from error
            # redirected by the page's own script before it loaded: see AsyncDriver.goto
            self._call("goto", self.page.wait_for_load_state, "load", timeout=self.timeout_ms)

    def close(self) -> None:
        self._unlock()
        self.page.remove_listener("framenavigated", self._on_navigated)
        if self._cdp:
            try:
                self._cdp.detach()
            except PlaywrightError:
                pass

    def start_trace(self) -> None:
        self._call("trace", self.page.context.tracing.start, screenshots=True, snapshots=True)

    def stop_trace(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._call("trace", self.page.context.tracing.stop, path=str(path))


def _close_quietly(page: Any) -> None:
    try:
        page.close()
    except PlaywrightError:
        pass


def drive_sync(loop: Generator[Request, Any, T], driver: SyncPlaywrightDriver) -> T:
    try:
        request = next(loop)
        while True:
            request = loop.send(driver.handle(request))
    except StopIteration as stop:
        return stop.value
    finally:
        driver.close()


async def drive_async(loop: Generator[Request, Any, T], driver: AsyncDriver) -> T:
    try:
        request = next(loop)
        while True:
            request = loop.send(await driver.handle(request))
    except StopIteration as stop:
        return stop.value
    finally:
        await driver.close()


