"""One browser tab: navigate, observe (our DOM extraction) and act (real mouse and keyboard input).

What the page's scripts can change and what they cannot: an observation is the page's own DOM, read by our
helper in the page's JavaScript world, so a page can make it say anything it could also just render. Its URL
and which document it came from are the browser's: the URL is Playwright's (from the browser's navigation
events), and observing and acting go through a handle on the helper in one document's JavaScript context, which
the browser refuses to use once that document is gone. A page locked to some origins (``lock_origins``) has every
navigation of its frames to another origin blocked before a request leaves the browser, and every window it
opens elsewhere closed.

The logic lives in pieces written once for both of Playwright's APIs (steps.py): tab.py (state, events, errors),
observing.py, acting.py and locking.py. AsyncBrowserPage runs them on Playwright's async API; sync_page.py runs the
same pieces on a user's Playwright sync Page.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from playwright.async_api import BrowserContext, Page, Route
from playwright.async_api import Error as PlaywrightError

from webagent.browser.acting import Acting, locate_mode, send_input
from webagent.browser.locking import Locking
from webagent.browser.observing import (
    EVALUATE_THEN_OBSERVE_JS,
    EXTRACT_JS,
    EXTRACT_JS_PATH,
    HELPER_JS,
    LOCATE_JS,
    OBSERVE_JS,
    Observing,
)
from webagent.browser.origins import OriginLock
from webagent.browser.snapshot import PageSnapshot
from webagent.browser.steps import Steps, async_run_steps
from webagent.browser.tab import DEFAULT_TIMEOUT_S, LOAD_TIMEOUTS, WINDOW_SETTLE_S
from webagent.core import DOMElement, ElementAction, Terminate

T = TypeVar("T")


class AsyncBrowserPage(Observing, Acting, Locking):
    """A page in its own isolated BrowserContext. Every call has a timeout and raises typed errors."""

    raw: Page

    def __init__(self, page: Page, context: BrowserContext, is_browser_connected: Callable[[], bool],
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        super().__init__(page, context, is_browser_connected, timeout_s)

    async def run_steps(self, steps: Steps[T]) -> T:
        """Run steps of this page's logic (its ``*_steps`` methods) on Playwright's async API."""
        return await async_run_steps(steps, self._translate)

    def _spawn(self, steps: Steps[None], closing: bool = False) -> None:
        task = asyncio.ensure_future(async_run_steps(steps, self._translate))
        if closing:
            self._closing.add(task)
            task.add_done_callback(self._closing.discard)

    async def _route(self, route: Route) -> None:
        await async_run_steps(self._route_steps(route), self._translate)

    async def wait_for_navigation(self, since: int, timeout_s: float) -> bool:
        """Whether the top document committed a navigation, or the lock blocked one, after ``navigations`` was
        ``since`` (waiting up to ``timeout_s`` for it)."""
        return await self.run_steps(self.wait_for_navigation_steps(since, timeout_s))

    async def goto(self, url: str, timeout_s: float | None = None, wait_until: str = "load") -> None:
        """Open ``url`` (``timeout_s``: default LOAD_TIMEOUTS of the page's call timeouts)."""
        await self.run_steps(self.goto_steps(url, timeout_s, wait_until))

    async def evaluate(self, js: str, arg: Any = None, timeout_s: float | None = None) -> Any:
        return await self.run_steps(self.evaluate_steps(js, arg, timeout_s))

    async def snapshot(self, timeout_s: float | None = None) -> PageSnapshot:
        """One page call: the visible elements, the URL, the document id and (on MiniWoB) the episode state."""
        return await self.run_steps(self.snapshot_steps(timeout_s))

    async def evaluate_then_snapshot(self, js: str, arg: Any = None, timeout_s: float | None = None
                                     ) -> tuple[Any, PageSnapshot | None]:
        """Evaluate the synchronous function ``js`` on ``arg`` and observe right after, in one page call.

        The function's result must be JSON-serialisable. The snapshot is None while images are loading (the
        caller then observes with ``snapshot()``).
        """
        return await self.run_steps(self.evaluate_then_snapshot_steps(js, arg, timeout_s))

    async def observe(self, timeout_s: float | None = None) -> list[DOMElement]:
        return list((await self.snapshot(timeout_s)).elements)

    async def act(self, action: ElementAction | Terminate, timeout_s: float | None = None) -> None:
        """Perform ``action`` with real input events on the element observed under its ref (see
        ``Acting.act_steps`` for what each action does)."""
        await self.run_steps(self.act_steps(action, timeout_s))

    async def lock_origins(self, allowed: Iterable[str]) -> OriginLock:
        """Keep the page on ``allowed`` until ``unlock_origins()`` (see ``Locking.lock_origins_steps``)."""
        return await self.run_steps(self.lock_origins_steps(allowed))

    async def unlock_origins(self) -> None:
        await self.run_steps(self.unlock_origins_steps())

    async def detach(self) -> None:
        """Leave the Playwright page as it was before this AsyncBrowserPage took it: no lock, listeners or DevTools
        session of ours (for a page that stays its owner's after a run)."""
        await self.run_steps(self.detach_steps())

    async def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if not self._is_browser_connected():
            return
        try:
            await asyncio.wait_for(self._context.close(), 5.0)
        except (asyncio.TimeoutError, PlaywrightError):
            pass  # the browser is going away anyway; AsyncBrowser.close/restart kills what is left


__all__ = [
    "DEFAULT_TIMEOUT_S", "EVALUATE_THEN_OBSERVE_JS", "EXTRACT_JS", "EXTRACT_JS_PATH", "HELPER_JS", "LOAD_TIMEOUTS",
    "LOCATE_JS", "OBSERVE_JS", "WINDOW_SETTLE_S", "AsyncBrowserPage", "locate_mode", "send_input",
]
