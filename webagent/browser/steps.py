"""The page's logic written once for both of Playwright's APIs: generators of steps, and a runner for each API.

Playwright's async and sync Pages have the same methods: an async call returns an awaitable, a sync call has
happened when it returns. So the logic of observing, acting and locking a page is written as a generator that
yields each Playwright call it makes (as a function that starts it) and gets its result back. ``async_run_steps``
awaits each call (AsyncBrowserPage); ``run_steps`` lets each call run where it is (a user's Playwright sync Page, whose
calls must stay on the user's thread). Both paths then send the page the same input events, make the same
checks and raise the same errors, because they run the same code.

Waiting for something Playwright's events bring (a navigation, a window) is a step of its own: the async runner
sleeps on an asyncio.Event the event handlers set; the sync one has no loop to sleep on and lets Playwright
deliver events in short waits until it is there.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable, Generator
from dataclasses import dataclass
from inspect import isgenerator
from typing import Any, TypeVar

from playwright.async_api import Error as PlaywrightError

from webagent.browser.errors import BrowserError

T = TypeVar("T")
# How long the sync runner lets Playwright deliver events between two looks at a WaitFor's condition.
SYNC_POLL_MS = 10


@dataclass(frozen=True)
class Call:
    """Start one Playwright call; its result, or its Playwright error as it is, goes back into the generator.

    ``timeout_s``: how long the async runner waits for it (the sync runner cannot bound a call from outside; a
    call given a Playwright ``timeout`` argument is bounded by that on both). ``together``: ``start`` makes
    several calls and returns them as a list, which the async runner awaits at once (the calls are all sent
    before the first answer) and the sync runner has already made one after the other, in the same order.
    """

    start: Callable[[], Any]
    timeout_s: float | None = None
    together: bool = False


@dataclass(frozen=True)
class Guarded:
    """``body`` (a Call's start function, or steps) within ``timeout_s``, its failures as typed BrowserErrors
    (what ``translate`` makes of them, naming ``what``)."""

    what: str
    body: Callable[[], Any] | Generator[Any, Any, Any]
    timeout_s: float


@dataclass(frozen=True)
class WaitFor:
    """Wait up to ``timeout_s`` until ``done()``, which Playwright's event handlers make true (setting ``event``
    as they do); ``done()`` goes back into the generator."""

    what: str
    done: Callable[[], bool]
    event: asyncio.Event
    timeout_s: float


Step = Call | Guarded | WaitFor
Steps = Generator[Step, Any, T]
# (what, timeout, error) -> the typed error to raise: a Playwright error or a timeout of the call ``what``
Translate = Callable[[str, float, BaseException], BrowserError]


async def _drive(steps: Steps[T], run_step: Callable[[Step], Awaitable[Any]]) -> T:
    """Run each step ``steps`` yields with ``run_step`` and send its answer back, or raise its error into the
    generator where it yielded, as an inline call would; return what ``steps`` returns."""
    answer: Any = None
    failure: BaseException | None = None
    while True:
        try:
            step = steps.send(answer) if failure is None else steps.throw(failure)
        except StopIteration as stop:
            return stop.value
        try:
            answer, failure = await run_step(step), None
        except BaseException as error:
            answer, failure = None, error


async def async_run_steps(steps: Steps[T], translate: Translate) -> T:
    """Run ``steps`` on an async Playwright Page: await each call it yields."""
    return await _drive(steps, lambda step: _async_step(step, translate))


async def _async_step(step: Step, translate: Translate) -> Any:
    if isinstance(step, Call):
        started = step.start()
        call = asyncio.gather(*started) if step.together else started
        return await (call if step.timeout_s is None else asyncio.wait_for(call, step.timeout_s))
    if isinstance(step, Guarded):
        body = async_run_steps(step.body, translate) if isgenerator(step.body) else step.body()
        try:
            return await asyncio.wait_for(body, step.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError) as error:
            raise translate(step.what, step.timeout_s, error) from error
    loop = asyncio.get_running_loop()
    deadline = loop.time() + step.timeout_s
    while not step.done():
        step.event.clear()
        left = deadline - loop.time()
        if left <= 0:
            return False
        try:
            await asyncio.wait_for(step.event.wait(), left)
        except asyncio.TimeoutError:
            return False
    return True


def run_steps(steps: Steps[T], translate: Translate, pump: Callable[[float], Any]) -> T:
    """Run ``steps`` on a sync Playwright Page: each call has happened when it returns. ``pump(ms)``: a sync
    call that lets Playwright deliver the page's events for ``ms`` (``page.wait_for_timeout``)."""

    async def run_step(step: Step) -> Any:
        return _sync_step(step, translate, pump)

    # run_step never suspends, so one send() runs the whole drive to its end here, on the caller's thread and
    # needing no event loop: a sync Page's calls must stay where the user makes them.
    drive = _drive(steps, run_step)
    try:
        drive.send(None)
    except StopIteration as done:
        return done.value
    drive.close()
    raise RuntimeError("a step of the sync runner suspended")  # cannot happen: _sync_step awaits nothing


def _sync_step(step: Step, translate: Translate, pump: Callable[[float], Any]) -> Any:
    if isinstance(step, Call):
        return step.start()
    if isinstance(step, Guarded):
        try:
            return run_steps(step.body, translate, pump) if isgenerator(step.body) else step.body()
        except PlaywrightError as error:  # the sync API raises the same Error classes (TimeoutError included)
            raise translate(step.what, step.timeout_s, error) from error
    deadline = time.monotonic() + step.timeout_s
    while not step.done() and time.monotonic() < deadline:
        try:
            pump(SYNC_POLL_MS)
        except PlaywrightError as error:
            raise translate(step.what, step.timeout_s, error) from error
    return step.done()
