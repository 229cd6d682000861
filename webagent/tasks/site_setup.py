"""Preparing a page we cannot modify for an episode: a clean slate, then the items a goal needs, entered through
the page's own UI with real input.

``setup`` in a site spec is data, not code::

    "setup": {
      "wait_for": "#new-todo, .new-todo",
      "item_steps": [
        {"action": "type", "target": "#new-todo, .new-todo", "text": "{title}", "press": "Enter"},
        {"action": "click", "target": ".toggle", "within": "#todo-list li, .todo-list li", "has_text": "{title}",
         "when": "completed"}],
      "check": "todosMatch(setup)"}

Each item the goal brings (see site_goals.py) goes through ``item_steps`` in turn: ``{key}`` in a step is the
item's value, ``when`` names a flag the item must have for the step to run. Selectors are Playwright's CSS, which
pierces open shadow roots. After each item, ``check`` (a JS expression, ``setup`` bound to the items entered so
far) must come true within ``timeout_s``, so an app that renders a frame late is waited for rather than typed
over. An app still starting when the page has loaded (its scripts load more scripts) may ignore what was typed:
when the page still shows only the items before after ``retry_after_s``, the item is entered again. A set-up
that did not take stops the episode before it starts, with its reason.
"""

from __future__ import annotations

import asyncio
import re
from typing import Literal
from urllib.parse import urlsplit

from playwright.async_api import Error as PlaywrightError
from playwright.async_api import TimeoutError as PlaywrightTimeoutError
from playwright.async_api import Locator, Page
from pydantic import BaseModel, ConfigDict, Field, model_validator

from webagent.browser import AsyncBrowserPage, origin_of
from webagent.browser.acting import SETTLE_CAP_MS, SETTLE_JS, SETTLE_SLACK_S
from webagent.core.errors import WebAgentError
from webagent.tasks.site_goals import PLACEHOLDER, Item

# A JS expression or statements, as one string or as a list of lines (JSON has no multi-line strings).
Script = str | list[str]

# Where a clean slate is made for an origin: a path no site serves (the server's 404 page is a document of the
# origin, so its storage can be cleared from there, and the app itself is not loaded twice).
BLANK_PATH = "/__webagent_blank__"
# Everything an origin keeps in the browser that a page's scripts can read back: app state lives here.
CLEAR_ORIGIN_JS = """async () => {
  try { localStorage.clear(); } catch (e) {}
  try { sessionStorage.clear(); } catch (e) {}
  if (self.indexedDB && indexedDB.databases) {
    for (const db of await indexedDB.databases()) {
      await new Promise((done) => { const r = indexedDB.deleteDatabase(db.name); r.onsuccess = r.onerror = r.onblocked = done; });
    }
  }
  if (self.caches) { for (const key of await caches.keys()) await caches.delete(key); }
  if (navigator.serviceWorker) { for (const r of await navigator.serviceWorker.getRegistrations()) await r.unregister(); }
}"""


class SiteSetupError(WebAgentError, RuntimeError):
    """The page did not take the set-up (an input that never appeared, items that did not show up)."""


def script(value: Script | None) -> str | None:
    return "\n".join(value) if isinstance(value, list) else value


class SetupStep(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    action: Literal["type", "click", "dblclick", "check", "uncheck", "hover", "press"]
    target: str = Field(description="CSS selector list; the first visible match is acted on")
    within: str | None = Field(default=None, description="CSS of containers: the target is looked for in the one "
                                                         "holding has_text")
    has_text: str | None = Field(default=None, description="template: the container's text, exactly (trimmed)")
    text: str | None = Field(default=None, description="template typed by `type` (key by key)")
    press: str | None = Field(default=None, description="key pressed after `type`, or by `press` (e.g. Enter)")
    when: str | None = Field(default=None, description="only for items whose flag of this name is set")

    @model_validator(mode="after")
    def _consistent(self) -> SetupStep:
        if self.action == "type" and self.text is None:
            raise ValueError("a type step needs text")
        if self.action == "press" and self.press is None:
            raise ValueError("a press step needs press (the key)")
        if (self.within is None) != (self.has_text is None):
            raise ValueError("within and has_text go together")
        return self


class SiteSetup(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    wait_for: str | None = Field(default=None, description="CSS of an element that shows the app is ready")
    item_steps: list[SetupStep] = Field(default_factory=list, description="run for each item of the goal")
    check: Script | None = Field(default=None, description="JS: the page shows `setup` (the items so far)")
    timeout_s: float = Field(default=5.0, gt=0, description="for each step, and for each check to come true")
    retry_after_s: float = Field(default=1.0, gt=0, description="enter an item again when the page has not "
                                                                "changed this long after it was entered")
    attempts: int = Field(default=3, ge=1, description="times an ignored item is entered, at most")


async def clean_slate(page: AsyncBrowserPage, url: str) -> None:
    """Forget what the origin of ``url`` stored in this browser context (cookies, local and session storage,
    IndexedDB, caches, service workers), so an app that saves its state starts empty. The page ends up on a
    blank document of that origin: the app's last document is gone first, so it cannot write its state back
    while it unloads."""
    origin, host = origin_of(url), urlsplit(url).hostname
    if not origin.startswith(("http://", "https://")) or not host:
        return  # file:// and friends: no origin of their own to clear
    # Only this site's cookies: the context may be a user's own, with their other sites signed in.
    await _guarded(page, "clear cookies", page.raw.context.clear_cookies(domain=host))
    await page.goto(origin + BLANK_PATH)
    await page.evaluate(CLEAR_ORIGIN_JS)


async def run_setup(page: AsyncBrowserPage, setup: SiteSetup, items: list[Item], prelude: str) -> None:
    """Enter ``items`` through the page's UI (see the module docstring); SiteSetupError when it does not take."""
    raw = page.raw
    if setup.wait_for is not None:
        await _step(page, f"wait for {setup.wait_for}", raw.locator(setup.wait_for).first.wait_for(
            state="visible", timeout=setup.timeout_s * 1000), setup.timeout_s)
    check = script(setup.check)
    for done, item in enumerate(items, start=1):
        for attempt in range(1, setup.attempts + 1):
            for step in setup.item_steps:
                if step.when is None or item.get(step.when) is True:
                    await _act(page, raw, step, item, setup.timeout_s)
            if check is None or await _holds(page, check, prelude, items[:done], setup.retry_after_s):
                break
            if attempt == setup.attempts or not await _holds(page, check, prelude, items[:done - 1], 0):
                # The page changed, but not into what was entered: give it the rest of its time, then fail.
                await _wait_for_check(page, check, prelude, items[:done], setup.timeout_s)
                break
    if items:
        await _leave_fields_empty(page, setup)


async def _leave_fields_empty(page: AsyncBrowserPage, setup: SiteSetup) -> None:
    """What the set-up typed is in the app once its check holds; text still in a field it typed into (an app that
    kept it, an entry repeated after a slow first one) is no part of the state the goal needs, and a policy would
    read it as such ("buy milk" already in the new-todo field). Then wait for the page to draw it: the agent's first
    observation shows the page the set-up left, not one in between."""
    for step in setup.item_steps:
        if step.action != "type" or step.within is not None:  # a field in an item's row is the item's own
            continue
        where = _locate(page.raw, step, {})
        try:
            if await asyncio.wait_for(where.input_value(timeout=setup.timeout_s * 1000), setup.timeout_s + 1):
                await asyncio.wait_for(where.fill("", timeout=setup.timeout_s * 1000), setup.timeout_s + 1)
        except (asyncio.TimeoutError, PlaywrightError):
            pass  # the entries are in and checked; a field that cannot be read or emptied is observed as it is
    try:
        await asyncio.wait_for(page.raw.evaluate(SETTLE_JS), SETTLE_CAP_MS / 1000 + SETTLE_SLACK_S)
    except (asyncio.TimeoutError, PlaywrightError):
        pass  # a page that will not say when it has drawn is observed as it is


async def _act(page: AsyncBrowserPage, raw: Page, step: SetupStep, item: Item, timeout_s: float) -> None:
    timeout_ms = timeout_s * 1000
    where = _locate(raw, step, item)
    what = f"set-up {step.action} {step.target}" + (f" in {step.within} with {_fill(step.has_text, item)!r}"
                                                    if step.has_text else "")
    if step.action == "type":
        text = _fill(step.text, item)

        async def type_it() -> None:
            await where.fill("", timeout=timeout_ms)  # whatever an earlier attempt left there
            await where.press_sequentially(text, timeout=timeout_ms)  # key by key: some apps read keyup
            if step.press is not None:
                await where.press(step.press, timeout=timeout_ms)

        await _step(page, what, type_it(), timeout_s * 3)
    elif step.action == "press":
        await _step(page, what, where.press(step.press or "", timeout=timeout_ms), timeout_s)
    elif step.action == "click":
        await _step(page, what, where.click(timeout=timeout_ms), timeout_s)
    elif step.action == "dblclick":
        await _step(page, what, where.dblclick(timeout=timeout_ms), timeout_s)
    elif step.action == "check":
        await _step(page, what, where.check(timeout=timeout_ms), timeout_s)
    elif step.action == "uncheck":
        await _step(page, what, where.uncheck(timeout=timeout_ms), timeout_s)
    else:
        await _step(page, what, where.hover(timeout=timeout_ms), timeout_s)


def _locate(raw: Page, step: SetupStep, item: Item) -> Locator:
    if step.within is None:
        return raw.locator(step.target).filter(visible=True).first
    text = _fill(step.has_text, item)
    exact = re.compile(r"^\s*" + re.escape(text) + r"\s*$")
    # The container whose own label says exactly the text: "buy milk" must not pick the row "buy milk twice".
    row = raw.locator(step.within).filter(has=raw.get_by_text(exact)).first
    return row.locator(step.target).first


def _fill(template: str | None, item: Item) -> str:
    return PLACEHOLDER.sub(lambda m: str(item.get(m.group(1), "")), template or "")


def _check_js(check: str, prelude: str) -> str:
    return f"(setup) => {{ {prelude}\nreturn Boolean({check}); }}"


async def _holds(page: AsyncBrowserPage, check: str, prelude: str, items: list[Item], within_s: float) -> bool:
    """Whether the page shows ``items`` now or comes to within ``within_s``."""
    if within_s <= 0:
        try:
            return bool(await page.evaluate(_check_js(check, prelude), items))
        except WebAgentError as error:
            raise SiteSetupError(f"set-up check on {page.url}: {error}") from error
    try:
        await asyncio.wait_for(page.raw.wait_for_function(_check_js(check, prelude), arg=items,
                                                          timeout=within_s * 1000), within_s + 1)
        return True
    except PlaywrightTimeoutError:
        return False
    except (asyncio.TimeoutError, PlaywrightError) as error:
        raise SiteSetupError(f"set-up check on {page.url}: {str(error).splitlines()[0]}") from error


async def _wait_for_check(page: AsyncBrowserPage, check: str, prelude: str, items: list[Item], timeout_s: float) -> None:
    js = _check_js(check, prelude)
    try:
        await asyncio.wait_for(page.raw.wait_for_function(js, arg=items, timeout=timeout_s * 1000), timeout_s + 1)
    except (asyncio.TimeoutError, PlaywrightError) as error:
        message = str(error).splitlines()[0] if str(error) else "timed out"
        raise SiteSetupError(f"set-up on {page.url}: the page does not show the items entered so far "
                             f"{[dict(i) for i in items]} within {timeout_s:g} s ({message})") from error


async def _step(page: AsyncBrowserPage, what: str, call: object, timeout_s: float) -> None:
    try:
        await asyncio.wait_for(call, timeout_s + 1)  # type: ignore[arg-type]
    except (asyncio.TimeoutError, PlaywrightError) as error:
        message = str(error).splitlines()[0] if str(error) else "timed out"
        raise SiteSetupError(f"{what} on {page.url}: {message}") from error


async def _guarded(page: AsyncBrowserPage, what: str, call: object) -> None:
    try:
        await asyncio.wait_for(call, page.timeout_s)  # type: ignore[arg-type]
    except (asyncio.TimeoutError, PlaywrightError) as error:
        raise SiteSetupError(f"{what} for {page.url}: {str(error).splitlines()[0] if str(error) else 'timed out'}"
                             ) from error
