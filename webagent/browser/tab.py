"""What one tab's logic keeps between calls, the Playwright events that change it, and how failures become typed
errors: the part every other piece of the page (observing.py, acting.py, locking.py) builds on, whichever of
Playwright's APIs it runs on (steps.py).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from playwright.async_api import Error as PlaywrightError
from playwright.async_api import TimeoutError as PlaywrightTimeoutError

from webagent.browser.errors import (
    BrowserCrashedError,
    BrowserError,
    BrowserTimeoutError,
    NavigationError,
    OriginLockedError,
    PageCrashedError,
)
from webagent.browser.origins import OriginLock
from webagent.browser.steps import Call, Guarded, Steps, WaitFor

DEFAULT_TIMEOUT_S = 10.0
# Loading a document takes longer than one page call: a load gets this many of the page's call timeouts.
LOAD_TIMEOUTS = 3
WINDOW_SETTLE_S = 2.0  # see Acting._settle_windows_steps


class Tab:
    """One Playwright page (async or sync: ``raw``) as the page logic sees it. Every call has a timeout (on the
    sync API, where Playwright's own applies) and raises typed errors."""

    def __init__(self, page: Any, context: Any, is_browser_connected: Callable[[], bool],
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.raw = page
        self._context = context
        self._is_browser_connected = is_browser_connected
        self.timeout_s = timeout_s
        self.crashed = False
        self.closed = False
        self._helper: Any = None  # the helper in the current document, as a handle (None: take it on next use)
        self._observed: Any = None  # the helper in the document of the last observation
        self._doc_id: str | None = None  # the helper's id of that document
        self._cdp: Any = None  # a DevTools session, for typing and the lock; None off Chromium (and until needed)
        self._cdp_tried = False
        self._windows_opened = 0  # by the page while locked (the DevTools protocol says so, before the click returns)
        self._windows_judged = 0  # ... that have shown up since (Playwright's popup event)
        self._window_judged = asyncio.Event()
        self._watching = False  # the DevTools events the lock needs are subscribed to
        self._top_frame_id: str | None = None
        self.navigations = 0  # commits of the top document, and navigations of it the lock blocked
        self._navigated = asyncio.Event()
        self.lock: OriginLock | None = None
        self._closing: set[asyncio.Task[None]] = set()  # windows the lock is closing (async API only, see _spawn)
        page.on("crash", self._on_crash)
        page.on("framenavigated", self._on_navigated)

    # --- what each API does its own way ----------------------------------------------------------------------

    def _spawn(self, steps: Steps[None], closing: bool = False) -> None:
        """Run ``steps`` from an event handler: on the async API as a task of their own (one that closes a window
        is kept in ``_closing``, for unlocking to wait for), on the sync API there and then."""
        raise NotImplementedError

    def _route(self, route: Any) -> Any:
        """The handler Playwright's routing calls for each request while locked (see Locking._route_steps)."""
        raise NotImplementedError

    # --- events ------------------------------------------------------------------------------------------------

    def _on_crash(self, _page: Any) -> None:
        self.crashed = True

    def _on_navigated(self, frame: Any) -> None:
        if frame.parent_frame is None:  # the top document changed (or its URL did): take its helper anew
            self._helper = None
            self._count_navigation()

    def _count_navigation(self) -> None:
        self.navigations += 1
        self._navigated.set()

    def wait_for_navigation_steps(self, since: int, timeout_s: float) -> Steps[bool]:
        """Whether the top document committed a navigation, or the lock blocked one, after ``navigations`` was
        ``since`` (waiting up to ``timeout_s`` for it)."""
        return (yield WaitFor(f"wait for a navigation of {self.url}", lambda: self.navigations != since,
                              self._navigated, timeout_s))

    # --- where the page is ---------------------------------------------------------------------------------------

    def lock_refused(self) -> bool:
        """Whether the origin lock has refused anything so far."""
        return self.lock is not None and bool(self.lock.refused)

    @property
    def url(self) -> str:
        """The browser's URL of the page (where a lock blocked a navigation: the URL it was stopped from loading)."""
        return self.raw.url if self.lock is None else self.lock.page_url(self.raw.url)

    @property
    def is_usable(self) -> bool:
        return not (self.crashed or self.closed) and self._is_browser_connected()

    def _check_origin(self, what: str) -> None:
        if self.lock is not None and not self.lock.allows(self.url):
            raise OriginLockedError(f"{what}: the page is on {self.url}, outside {sorted(self.lock.allowed)}; "
                                    "refusing to act on it")

    # --- failures --------------------------------------------------------------------------------------------------

    def _guarded(self, what: str, body: Any, timeout_s: float | None = None) -> Guarded:
        """A guarded step of ``body`` (see steps.Guarded), within the page's call timeout unless told otherwise."""
        return Guarded(what, body, self.timeout_s if timeout_s is None else timeout_s)

    def _translate(self, what: str, limit: float, exc: BaseException) -> BrowserError:
        """The typed error of a Playwright call ``what`` that failed with ``exc`` or had no answer in ``limit``."""
        if isinstance(exc, asyncio.TimeoutError | PlaywrightTimeoutError):
            if not self._is_browser_connected():
                return BrowserCrashedError(f"{what}: the browser is gone")
            return BrowserTimeoutError(f"{what}: no answer within {limit:.1f}s")
        assert isinstance(exc, PlaywrightError)
        return self._classify(what, exc)

    def _classify(self, what: str, exc: PlaywrightError) -> BrowserError:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if not self._is_browser_connected():
            return BrowserCrashedError(f"{what}: the browser process died or disconnected ({message})")
        if self.crashed or "crash" in message.lower():
            self.crashed = True
            return PageCrashedError(f"{what}: the page crashed ({message})")
        if "closed" in message.lower():
            return PageCrashedError(f"{what}: the page was closed ({message})")
        if "context was destroyed" in message or "navigat" in message.lower() or "detached" in message:
            return NavigationError(f"{what}: the page navigated away during the call ({message})")
        return BrowserError(f"{what}: {message}")

    # --- the DevTools protocol -------------------------------------------------------------------------------------

    def _devtools_steps(self) -> Steps[Any]:
        """This page's own DevTools session (taken on first use), or None where there is none."""
        if not self._cdp_tried:
            self._cdp_tried = True
            try:
                self._cdp = yield Call(lambda: self._context.new_cdp_session(self.raw))
            except PlaywrightError:  # Firefox or WebKit: no DevTools protocol
                self._cdp = None
        return self._cdp
