"""Keeping a page on some origins (``lock_origins``): every navigation of its frames to another origin blocked
before a request leaves the browser, every window it opens elsewhere closed; and handing a page back as it was
(``detach``)."""

from __future__ import annotations

import asyncio
from collections.abc import Iterable
from typing import Any

from playwright.async_api import Error as PlaywrightError

from webagent.browser.origins import OriginLock, request_place
from webagent.browser.steps import Call, Steps
from webagent.browser.tab import Tab

# The page's document requests, paused before they are sent (the DevTools protocol's Fetch domain).
DOCUMENT_REQUESTS = {"patterns": [{"urlPattern": "*", "resourceType": "Document", "requestStage": "Request"}]}
WINDOW_CLOSE_S = 5.0


class Locking(Tab):
    def lock_origins_steps(self, allowed: Iterable[str]) -> Steps[OriginLock]:
        """Until ``unlock_origins()``: block every navigation of this page's top frame and of its frames to an
        origin outside ``allowed`` before the browser sends it, close the windows it opens that go elsewhere, and
        refuse to act while the page is on another origin. What was stopped shows in each snapshot's ``refused``.

        On Chromium the browser pauses the page's document requests only (the DevTools protocol's Fetch domain),
        so its other requests and its HTTP cache are untouched: Playwright's routing would send every request
        through Python and turn the cache off, which changes when a page's images arrive and so what an
        observation sees. Elsewhere, Playwright's routing it is."""
        yield from self.unlock_origins_steps()
        lock = self.lock = OriginLock(allowed)
        self.raw.on("popup", self._on_popup)
        cdp = yield from self._devtools_steps()
        if cdp is None:
            yield self._guarded("lock origins", lambda: self.raw.route(lock.elsewhere, self._route))
            return lock
        if not self._watching:
            self._watching = True
            cdp.on("Page.windowOpen", self._on_window_open)  # each window.open() or target=_blank, as it happens
            cdp.on("Fetch.requestPaused", self._on_request_paused)
        yield self._guarded("lock origins", lambda: cdp.send("Page.enable"))
        tree = yield self._guarded("lock origins", lambda: cdp.send("Page.getFrameTree"))
        self._top_frame_id = tree["frameTree"]["frame"]["id"]
        yield self._guarded("lock origins", lambda: cdp.send("Fetch.enable", DOCUMENT_REQUESTS))
        return lock

    def unlock_origins_steps(self) -> Steps[None]:
        lock = self.lock
        if lock is None:
            return
        self.lock = None
        self.raw.remove_listener("popup", self._on_popup)
        if not self.is_usable:
            return
        if self._closing:  # the caller gets the page back with the windows the lock refused gone
            yield Call(lambda: asyncio.wait(self._closing, timeout=self.timeout_s))
        try:
            if self._cdp is not None:  # (only this session's: Playwright's own is untouched)
                yield Call(lambda: self._cdp.send("Fetch.disable"), self.timeout_s)
                yield Call(lambda: self._cdp.send("Page.disable"), self.timeout_s)
            else:
                yield Call(lambda: self.raw.unroute(lock.elsewhere, self._route), self.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError):
            pass  # the page is going away

    def _on_window_open(self, _event: Any) -> None:
        if self.lock is not None:
            self._windows_opened += 1

    def _on_request_paused(self, event: dict[str, Any]) -> None:
        self._spawn(self._answer_paused_steps(event))

    def _answer_paused_steps(self, event: dict[str, Any]) -> Steps[None]:
        cdp, lock, request_id = self._cdp, self.lock, event["requestId"]
        assert cdp is not None
        place = "page" if event.get("frameId") == self._top_frame_id else "frame"
        try:
            if lock is None or lock.allows_request(event["request"]["url"], True, place):
                yield Call(lambda: cdp.send("Fetch.continueRequest", {"requestId": request_id}))
            else:
                if place == "page":
                    self._count_navigation()
                yield Call(lambda: cdp.send("Fetch.failRequest",
                                            {"requestId": request_id, "errorReason": "BlockedByClient"}))
        except PlaywrightError:
            pass  # the page closed meanwhile

    def _route_steps(self, route: Any) -> Steps[None]:
        request = route.request
        lock = self.lock
        try:
            place = request_place(request)
            if lock is None or lock.allows_request(request.url, request.is_navigation_request(), place):
                yield Call(route.fallback)  # to the user's own routes, if any, or the network
            else:
                if place == "page":
                    self._count_navigation()
                yield Call(lambda: route.abort("blockedbyclient"))
        except PlaywrightError:
            pass  # the page closed meanwhile

    def _on_popup(self, popup: Any) -> None:
        lock = self.lock
        if lock is None:
            return
        self._judged_window()  # it has its first document now: where it is can be judged
        if lock.on_window(popup.url):
            self._close_window(popup)
            return

        def navigated(frame: Any) -> None:  # a window that was blank, or on an allowed origin, until now
            if self.lock is lock and frame.parent_frame is None and lock.on_window(frame.url):
                self._close_window(popup)

        popup.on("framenavigated", navigated)

    def _judged_window(self) -> None:
        self._windows_judged += 1
        self._window_judged.set()

    def _close_window(self, window: Any) -> None:
        self._spawn(self._close_window_steps(window), closing=True)

    @staticmethod
    def _close_window_steps(window: Any) -> Steps[None]:
        try:
            yield Call(window.close, WINDOW_CLOSE_S)
        except (asyncio.TimeoutError, PlaywrightError):
            pass

    def detach_steps(self) -> Steps[None]:
        """Leave the Playwright page as it was before this page object took it: no lock, listeners or DevTools
        session of ours (for a page that stays its owner's after a run)."""
        yield from self.unlock_origins_steps()
        self.raw.remove_listener("crash", self._on_crash)
        self.raw.remove_listener("framenavigated", self._on_navigated)
        if self._cdp is not None:
            try:
                yield Call(self._cdp.detach, self.timeout_s)
            except (asyncio.TimeoutError, PlaywrightError):
                pass
            self._cdp, self._cdp_tried, self._watching = None, False, False

