"""A user's Playwright sync Page, observed, acted on and locked by the same page logic as AsyncBrowserPage.

Its calls must stay on the user's thread (the sync API runs its event loop there, between the user's calls), so
it cannot be handed to AsyncBrowserPage on an event loop of ours the way webagent's own BrowserPage is: the
pieces of the page (observing.py, acting.py, locking.py) run here with steps.run_steps, each Playwright call made
where it is. What differs is only what the sync API cannot do: bound a call from outside (Playwright's own
timeouts apply; ``evaluate`` has none) and send several input events before the first is answered (they go one
after the other, in the same order).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, TypeVar

from playwright.sync_api import Page, Route

from webagent.browser.acting import Acting
from webagent.browser.locking import Locking
from webagent.browser.observing import Observing
from webagent.browser.origins import OriginLock
from webagent.browser.snapshot import PageSnapshot
from webagent.browser.steps import Steps, run_steps
from webagent.browser.tab import DEFAULT_TIMEOUT_S
from webagent.core import ElementAction, Terminate

T = TypeVar("T")


class UserSyncPage(Observing, Acting, Locking):
    """A user's Playwright sync Page for one run; ``detach()`` hands it back as it was."""

    raw: Page

    def __init__(self, page: Page, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        def connected() -> bool:
            browser = page.context.browser
            return browser is None or browser.is_connected()

        super().__init__(page, page.context, connected, timeout_s)

    def run_steps(self, steps: Steps[T]) -> T:
        """Run steps of this page's logic (its ``*_steps`` methods) on Playwright's sync API."""
        return run_steps(steps, self._translate, self.raw.wait_for_timeout)

    def _spawn(self, steps: Steps[None], closing: bool = False) -> None:
        self.run_steps(steps)  # event handlers of the sync API may make calls: a window is closed right here

    def _route(self, route: Route) -> None:
        self.run_steps(self._route_steps(route))

    def goto(self, url: str, timeout_s: float | None = None, wait_until: str = "load") -> None:
        self.run_steps(self.goto_steps(url, timeout_s, wait_until))

    def evaluate(self, js: str, arg: Any = None) -> Any:
        return self.run_steps(self.evaluate_steps(js, arg))

    def snapshot(self) -> PageSnapshot:
        return self.run_steps(self.snapshot_steps())

    def act(self, action: ElementAction | Terminate) -> None:
        self.run_steps(self.act_steps(action))

    def lock_origins(self, allowed: Iterable[str]) -> OriginLock:
        return self.run_steps(self.lock_origins_steps(allowed))

    def unlock_origins(self) -> None:
        self.run_steps(self.unlock_origins_steps())

    def detach(self) -> None:
        self.run_steps(self.detach_steps())
