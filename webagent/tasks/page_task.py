"""A task on any web page: load a URL, pursue a given goal, succeed when a predicate holds."""

from __future__ import annotations

import inspect
import time
from collections.abc import Awaitable, Callable

from webagent.browser import AsyncBrowserPage
from webagent.core import Goal
from webagent.tasks.base import Split, TaskOutcome

SuccessCheck = str | Callable[[AsyncBrowserPage], bool | Awaitable[bool]]


class PageTask:
    """``success`` is a JS expression evaluated in the page (``document.title === 'Done'``) or a callable.

    Every reset reloads ``url`` (real sites keep state); there are no seeds, so ``seed`` and ``split`` are
    ignored. The episode ends with +1 when the check first holds, with -1 ("timed out") after ``max_time_s``.
    """

    def __init__(self, url: str, page: AsyncBrowserPage, goal: Goal | None = None, success: SuccessCheck | None = None,
                 max_time_s: float = 60.0, name: str | None = None) -> None:
        self.name = name or url
        self.url = url
        self.page = page
        self.goal = goal
        self.success = success
        self.max_time_s = max_time_s
        self._started = 0.0

    async def reset(self, seed: int | None = None, split: Split = "train") -> Goal:
        await self.page.goto(self.url)
        self._started = time.monotonic()
        if self.goal is not None:
            return self.goal
        title = await self.page.evaluate("() => document.title")
        return Goal(utterance=title or self.url)

    async def _succeeded(self) -> bool:
        if self.success is None:
            return False
        if isinstance(self.success, str):
            return bool(await self.page.evaluate(f"() => Boolean({self.success})"))
        result = self.success(self.page)
        return bool(await result) if inspect.isawaitable(result) else bool(result)

    async def outcome(self) -> TaskOutcome | None:
        if await self._succeeded():
            return TaskOutcome(reward=1.0, done=True, reason="success check passed")
        if time.monotonic() - self._started > self.max_time_s:
            return TaskOutcome(reward=-1.0, done=True, reason="timed out")
        return None

    async def close(self) -> None:
        await self.page.close()
