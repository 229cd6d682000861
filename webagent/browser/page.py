"""One browser tab: navigate, observe (our DOM extraction) and act (real mouse and keyboard input)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any, TypeVar

from playwright.async_api import BrowserContext, CDPSession, Page
from playwright.async_api import Error as PlaywrightError
from playwright.async_api import TimeoutError as PlaywrightTimeoutError
from pydantic import BaseModel, ConfigDict

from webagent.browser.errors import (
    BrowserCrashedError,
    BrowserError,
    BrowserTimeoutError,
    DetachedElementError,
    NavigationError,
    PageCrashedError,
    StaleRefError,
)
from webagent.browser.keys import key_events
from webagent.core import Click, DOMElement, InvalidActionError, Terminate, Type

EXTRACT_JS_PATH = Path(__file__).with_name("extract_dom.js")
EXTRACT_JS = EXTRACT_JS_PATH.read_text(encoding="utf-8")

# Fast path: the init script already installed window.__webagent, so only a short call crosses the wire; a
# document that missed it (e.g. opened before the init script was added) gets the whole source once. The
# observation comes back as one JSON string (observeJSON in extract_dom.js): Playwright's value-by-value
# conversion of the same object costs several ms.
OBSERVE_JSON_JS = "() => window.__webagent ? window.__webagent.observeJSON() : null"
INSTALL_AND_OBSERVE_JSON_JS = f"() => ({EXTRACT_JS}\n).observeJSON()"
# Run a caller's (synchronous) function and observe right after it, in the same page call: one round trip
# instead of two. Not while an image is still loading (its box changes when it arrives, which a separate,
# later observation would usually see): then no observation, and the caller observes in a call of its own.
EVALUATE_THEN_OBSERVE_JS = """(arg) => {{
  const result = ({js})(arg);
  const settled = Array.prototype.every.call(document.images, (img) => img.complete);
  const observation = settled && window.__webagent ? window.__webagent.observe() : null;
  return JSON.stringify({{result, observation}});
}}"""
LOCATE_JS = "([ref, doc, typing]) => window.__webagent ? window.__webagent.locate(ref, doc, typing) : null"

DEFAULT_TIMEOUT_S = 10.0

T = TypeVar("T")


class MiniWoBStatus(BaseModel):
    """MiniWoB's episode globals, read in the same page call as the DOM (no extra round trip)."""

    model_config = ConfigDict(frozen=True)
    done: bool
    raw_reward: float
    reason: str
    episode: int
    ready: bool


class PageSnapshot(BaseModel):
    """Everything one observation call returns."""

    model_config = ConfigDict(frozen=True)
    elements: tuple[DOMElement, ...]
    url: str
    doc_id: str
    miniwob: MiniWoBStatus | None = None


def row_to_element(row: list[Any]) -> DOMElement:
    # The rows come from our own extract_dom.js with a fixed layout, so skip pydantic validation (it would cost
    # ~1 ms per observation on a few hundred elements).
    (ref, parent, tag, text, value, checked, id_, classes, left, top, width, height, fg, bg, focused, tampered,
     is_leaf, depth) = row
    return DOMElement.model_construct(
        ref=ref, parent=parent, tag=tag, text=text, value=value, checked=checked, id=id_,
        classes=tuple(classes.split()), left=left, top=top, width=width, height=height,
        fg_color=tuple(fg), bg_color=tuple(bg), focused=focused, tampered=tampered, is_leaf=is_leaf, depth=depth,
    )


def snapshot_from_json(text: str) -> PageSnapshot:
    """The PageSnapshot of one ``observeJSON()`` result of extract_dom.js."""
    return snapshot_from_data(json.loads(text))


def snapshot_from_data(data: dict[str, Any]) -> PageSnapshot:
    """The PageSnapshot of one ``observe()`` result of extract_dom.js (shared by every page driver)."""
    status = data["miniwob"]
    return PageSnapshot(
        elements=tuple(row_to_element(r) for r in data["rows"]), url=data["url"], doc_id=data["doc"],
        miniwob=MiniWoBStatus.model_construct(**status) if status is not None else None,
    )


def check_located(what: str, ref: int, target: dict[str, Any] | None, url: str) -> dict[str, Any]:
    """Raise the typed error for a failed ``locate()`` of extract_dom.js; return the target when it is ok."""
    if target is None:  # a new document without our helper: it cannot be the one we observed
        raise NavigationError(f"{what}: the page navigated away (now {url}) since it was observed")
    status = target["status"]
    if status == "navigated":
        raise NavigationError(f"{what}: the page navigated away (now {target['url']}) since it was observed")
    if status == "detached":
        raise DetachedElementError(f"{what}: element ref {ref} was removed from the page")
    if status == "stale":
        raise StaleRefError(f"{what}: ref {ref} is stale ({target['why']})")
    if status == "not_typeable":
        raise InvalidActionError(f"{what}: <{target['tag']}> (ref {ref}) does not accept typed text")
    return target


class BrowserPage:
    """A page in its own isolated BrowserContext. Every call has a timeout and raises typed errors."""

    def __init__(self, page: Page, context: BrowserContext, is_browser_connected: Callable[[], bool],
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.raw = page
        self._context = context
        self._is_browser_connected = is_browser_connected
        self.timeout_s = timeout_s
        self.crashed = False
        self.closed = False
        self._doc_id: str | None = None  # the document of the last observation; acts must target it
        self._cdp: CDPSession | None = None  # for typing; None off Chromium (and until the first Type)
        self._cdp_tried = False
        page.on("crash", self._on_crash)

    def _on_crash(self, _page: Page) -> None:
        self.crashed = True

    @property
    def url(self) -> str:
        return self.raw.url

    @property
    def is_usable(self) -> bool:
        return not (self.crashed or self.closed) and self._is_browser_connected()

    async def _guard(self, what: str, call: Awaitable[T], timeout_s: float | None = None) -> T:
        """Await a Playwright call with a timeout, translating its failures into our typed errors."""
        limit = self.timeout_s if timeout_s is None else timeout_s
        try:
            return await asyncio.wait_for(call, limit)
        except (asyncio.TimeoutError, PlaywrightTimeoutError) as exc:
            if not self._is_browser_connected():
                raise BrowserCrashedError(f"{what}: the browser is gone") from exc
            raise BrowserTimeoutError(f"{what}: no answer within {limit:.1f}s") from exc
        except PlaywrightError as exc:
            raise self._classify(what, exc) from exc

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

    async def goto(self, url: str, timeout_s: float = 30.0, wait_until: str = "load") -> None:
        await self._guard(f"goto {url}", self.raw.goto(url, wait_until=wait_until, timeout=timeout_s * 1000),
                          timeout_s + 1)
        self._doc_id = None

    async def evaluate(self, js: str, arg: Any = None, timeout_s: float | None = None) -> Any:
        return await self._guard("evaluate", self.raw.evaluate(js, arg), timeout_s)

    async def snapshot(self, timeout_s: float | None = None) -> PageSnapshot:
        """One page call: the visible elements, the URL, the document id and (on MiniWoB) the episode state."""
        what = f"observe {self.raw.url}"
        text = await self._guard(what, self.raw.evaluate(OBSERVE_JSON_JS), timeout_s)
        if text is None:
            text = await self._guard(what, self.raw.evaluate(INSTALL_AND_OBSERVE_JSON_JS), timeout_s)
        snapshot = snapshot_from_json(text)
        self._doc_id = snapshot.doc_id
        return snapshot

    async def evaluate_then_snapshot(self, js: str, arg: Any = None, timeout_s: float | None = None
                                     ) -> tuple[Any, PageSnapshot | None]:
        """Evaluate the synchronous function ``js`` on ``arg`` and observe right after, in one page call.

        The function's result must be JSON-serialisable. The snapshot is None on a document without our helper
        or while images are loading (the caller then observes with ``snapshot()``).
        """
        text = await self._guard("evaluate", self.raw.evaluate(EVALUATE_THEN_OBSERVE_JS.format(js=js), arg), timeout_s)
        data = json.loads(text)
        if data["observation"] is None:
            return data["result"], None
        snapshot = snapshot_from_data(data["observation"])
        self._doc_id = snapshot.doc_id
        return data["result"], snapshot

    async def observe(self, timeout_s: float | None = None) -> list[DOMElement]:
        return list((await self.snapshot(timeout_s)).elements)

    async def act(self, action: Click | Type | Terminate, timeout_s: float | None = None) -> None:
        """Perform ``action`` with real input events on the element observed under its ref.

        Click: scroll the element into view, then a mouse click at its centre. Type: scroll into view, focus and
        select-all in the page, then key-by-key typing (some widgets only react to real key events), all keys
        sent at once on Chromium (``keys.py``).
        """
        if isinstance(action, Terminate):
            return
        if action.ref < 0:
            raise InvalidActionError(f"{action}: negative refs are text pseudo-elements, not targets")
        if self._doc_id is None:
            raise StaleRefError(f"{action}: observe the page before acting on it")
        what = f"{action} on {self.raw.url}"
        typing = isinstance(action, Type)
        target = await self._guard(what, self.raw.evaluate(LOCATE_JS, [action.ref, self._doc_id, typing]),
                                   timeout_s)
        check_located(what, action.ref, target, self.raw.url)
        if not typing:
            await self._guard(what, self.raw.mouse.click(target["x"], target["y"]), timeout_s)
        else:  # locate() already focused the element and selected its content
            # Typing time grows with the text; allow for it on top of the per-call timeout.
            limit = (self.timeout_s if timeout_s is None else timeout_s) + 0.05 * len(action.text)
            await self._guard(what, self._type(action.text), limit)

    async def _type(self, text: str) -> None:
        if not self._cdp_tried:
            self._cdp_tried = True
            try:
                self._cdp = await self._context.new_cdp_session(self.raw)
            except PlaywrightError:  # Firefox or WebKit: no DevTools protocol
                self._cdp = None
        if self._cdp is None:
            await self.raw.keyboard.type(text)
            return
        await asyncio.gather(*(self._cdp.send(method, params) for method, params in key_events(text)))

    async def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if not self._is_browser_connected():
            return
        try:
            await asyncio.wait_for(self._context.close(), 5.0)
        except (asyncio.TimeoutError, PlaywrightError):
            pass  # the browser is going away anyway; Browser.close/restart kills what is left
