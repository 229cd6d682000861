"""One browser tab: navigate, observe (our DOM extraction) and act (real mouse and keyboard input).

What the page's scripts can change and what they cannot: an observation is the page's own DOM, read by our
helper in the page's JavaScript world, so a page can make it say anything it could also just render. Its URL
and which document it came from are the browser's: the URL is Playwright's (from the browser's navigation
events), and observing and acting go through a handle on the helper in one document's JavaScript context, which
the browser refuses to use once that document is gone. A page locked to some origins (``lock_origins``) has every
navigation of its frames to another origin blocked before a request leaves the browser, and every window it
opens elsewhere closed.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Awaitable, Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from playwright.async_api import BrowserContext, CDPSession, Frame, JSHandle, Page, Request, Route
from playwright.async_api import Error as PlaywrightError
from playwright.async_api import TimeoutError as PlaywrightTimeoutError

from webagent.browser.errors import (
    BrowserCrashedError,
    BrowserError,
    BrowserTimeoutError,
    NavigationError,
    ObservationError,
    OriginLockedError,
    PageCrashedError,
    StaleRefError,
)
from webagent.browser.keys import key_events
from webagent.browser.origins import OriginLock, request_place
from webagent.browser.snapshot import PageSnapshot, check_located, snapshot_from_data, snapshot_from_json
from webagent.core import (
    Click,
    DOMElement,
    DoubleClick,
    ElementAction,
    Hover,
    InvalidActionError,
    Press,
    Terminate,
    Type,
)

EXTRACT_JS_PATH = Path(__file__).with_name("extract_dom.js")
EXTRACT_JS = EXTRACT_JS_PATH.read_text(encoding="utf-8")

# The helper of the current document, as a handle (installed first where the init script did not run, e.g. a
# document opened before it was added). Taken once per document; every observation and action then goes through
# it, so only a short call crosses the wire. The observation comes back as one JSON string (observeJSON in
# extract_dom.js): Playwright's value-by-value conversion of the same object costs several ms.
HELPER_JS = f"() => ({EXTRACT_JS}\n)"
OBSERVE_JS = "(api) => api.observeJSON()"
LOCATE_JS = "(api, [ref, doc, mode]) => api.locate(ref, doc, mode)"
# Run a caller's (synchronous) function and observe right after it, in the same page call: one round trip
# instead of two. Not while an image is still loading (its box changes when it arrives, which a separate,
# later observation would usually see): then no observation, and the caller observes in a call of its own.
EVALUATE_THEN_OBSERVE_JS = """(api, arg) => {{
  const result = ({js})(arg);
  const settled = Array.prototype.every.call(document.images, (img) => img.complete);
  const observation = settled ? api.observe() : null;
  return JSON.stringify({{result, observation}});
}}"""

DEFAULT_TIMEOUT_S = 10.0
# Loading a document takes longer than one page call: a load gets this many of the page's call timeouts.
LOAD_TIMEOUTS = 3
WINDOW_SETTLE_S = 2.0  # see BrowserPage._settle_windows

T = TypeVar("T")


def locate_mode(action: ElementAction) -> str:
    """How ``locate()`` of extract_dom.js readies the element for ``action``: 'click' (a hit-tested point for the
    mouse), 'type' (focused, content selected) or 'focus' (focused without a click, for a key press)."""
    if isinstance(action, Type):
        return "type"
    return "focus" if isinstance(action, Press) else "click"


def send_input(raw: Any, action: ElementAction, target: dict[str, Any]) -> Any:
    """Send the real input of ``action`` to the Playwright Page ``raw`` once ``locate()`` readied the element as
    ``target``. Async and sync Pages have the same methods: this returns an async Page's awaitable, and a sync
    Page's call has happened when it returns."""
    x, y = target["x"], target["y"]
    if isinstance(action, Click):
        return raw.mouse.click(x, y)
    if isinstance(action, DoubleClick):  # two clicks, then dblclick
        return raw.mouse.dblclick(x, y)
    if isinstance(action, Hover):  # and the mouse stays there: :hover rules and mouseenter listeners apply
        return raw.mouse.move(x, y)
    if isinstance(action, Press):  # keydown (with its keyCode), keypress where the key types a character, keyup
        return raw.keyboard.press(action.key)
    if isinstance(action, Type):
        return raw.keyboard.type(action.text)
    raise TypeError(f"not an element action: {action!r}")


# --- the page --------------------------------------------------------------------------------------------------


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
        self._helper: JSHandle | None = None  # the helper in the current document (None: take it on next use)
        self._observed: JSHandle | None = None  # the helper in the document of the last observation
        self._doc_id: str | None = None  # the helper's id of that document
        self._cdp: CDPSession | None = None  # for typing and the lock; None off Chromium (and until first needed)
        self._cdp_tried = False
        self._windows_opened = 0  # by the page while locked (the DevTools protocol says so, before the click returns)
        self._windows_judged = 0  # ... that have shown up since (Playwright's popup event)
        self._window_judged = asyncio.Event()
        self._watching = False  # the DevTools events the lock needs are subscribed to
        self._top_frame_id: str | None = None
        self.navigations = 0  # commits of the top document, and navigations of it the lock blocked
        self._navigated = asyncio.Event()
        self.lock: OriginLock | None = None
        self._closing: set[asyncio.Task[None]] = set()  # windows the lock is closing
        page.on("crash", self._on_crash)
        page.on("framenavigated", self._on_navigated)

    def _on_crash(self, _page: Page) -> None:
        self.crashed = True

    def _on_navigated(self, frame: Frame) -> None:
        if frame.parent_frame is None:  # the top document changed (or its URL did): take its helper anew
            self._helper = None
            self._count_navigation()

    def _count_navigation(self) -> None:
        self.navigations += 1
        self._navigated.set()

    def lock_refused(self) -> bool:
        """Whether the origin lock has refused anything so far."""
        return self.lock is not None and bool(self.lock.refused)

    async def wait_for_navigation(self, since: int, timeout_s: float) -> bool:
        """Whether the top document committed a navigation, or the lock blocked one, after ``navigations`` was
        ``since`` (waiting up to ``timeout_s`` for it)."""
        deadline = asyncio.get_running_loop().time() + timeout_s
        while self.navigations == since:
            self._navigated.clear()
            left = deadline - asyncio.get_running_loop().time()
            if left <= 0:
                return False
            try:
                await asyncio.wait_for(self._navigated.wait(), left)
            except asyncio.TimeoutError:
                return False
        return True

    @property
    def url(self) -> str:
        """The browser's URL of the page (where a lock blocked a navigation: the URL it was stopped from loading)."""
        return self.raw.url if self.lock is None else self.lock.page_url(self.raw.url)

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

    async def goto(self, url: str, timeout_s: float | None = None, wait_until: str = "load") -> None:
        """Open ``url`` (``timeout_s``: default LOAD_TIMEOUTS of the page's call timeouts)."""
        limit = self.timeout_s * LOAD_TIMEOUTS if timeout_s is None else timeout_s
        self._helper = self._observed = self._doc_id = None
        await self._guard(f"goto {url}", self.raw.goto(url, wait_until=wait_until, timeout=limit * 1000), limit + 1)

    async def evaluate(self, js: str, arg: Any = None, timeout_s: float | None = None) -> Any:
        return await self._guard("evaluate", self.raw.evaluate(js, arg), timeout_s)

    async def _call_helper(self, what: str, js: str, arg: Any, timeout_s: float | None) -> tuple[JSHandle, Any]:
        """Call ``js`` on the current document's helper; the handle it ran on and the result. A handle taken
        before the document changed fails without running anything: take the new document's and call again."""
        for attempt in range(2):
            fresh = self._helper is None
            if fresh:
                self._helper = await self._guard(what, self.raw.evaluate_handle(HELPER_JS), timeout_s)
            helper = self._helper
            try:
                return helper, await self._guard(what, helper.evaluate(js, arg), timeout_s)
            except NavigationError:
                if self._helper is helper:
                    self._helper = None
                if fresh or attempt:
                    raise
        raise AssertionError("unreachable")

    def _snapshot(self, helper: JSHandle, text: Any) -> PageSnapshot:
        snapshot = snapshot_from_json(text, self.url, tuple(self.lock.refused) if self.lock is not None else ())
        self._observed, self._doc_id = helper, snapshot.doc_id
        return snapshot

    async def snapshot(self, timeout_s: float | None = None) -> PageSnapshot:
        """One page call: the visible elements, the URL, the document id and (on MiniWoB) the episode state."""
        helper, text = await self._call_helper(f"observe {self.url}", OBSERVE_JS, None, timeout_s)
        return self._snapshot(helper, text)

    async def evaluate_then_snapshot(self, js: str, arg: Any = None, timeout_s: float | None = None
                                     ) -> tuple[Any, PageSnapshot | None]:
        """Evaluate the synchronous function ``js`` on ``arg`` and observe right after, in one page call.

        The function's result must be JSON-serialisable. The snapshot is None while images are loading (the
        caller then observes with ``snapshot()``).
        """
        helper, text = await self._call_helper("evaluate", EVALUATE_THEN_OBSERVE_JS.format(js=js), arg, timeout_s)
        try:
            data = json.loads(text)
            result, observation = data["result"], data["observation"]
        except (TypeError, ValueError, KeyError) as error:
            raise ObservationError(f"evaluate on {self.url}: the page's answer is malformed ({error})") from None
        if observation is None:
            return result, None
        snapshot = snapshot_from_data(observation, self.url, tuple(self.lock.refused) if self.lock else ())
        self._observed, self._doc_id = helper, snapshot.doc_id
        return result, snapshot

    async def observe(self, timeout_s: float | None = None) -> list[DOMElement]:
        return list((await self.snapshot(timeout_s)).elements)

    def _check_origin(self, what: str) -> None:
        if self.lock is not None and not self.lock.allows(self.url):
            raise OriginLockedError(f"{what}: the page is on {self.url}, outside {sorted(self.lock.allowed)}; "
                                    "refusing to act on it")

    async def act(self, action: ElementAction | Terminate, timeout_s: float | None = None) -> None:
        """Perform ``action`` with real input events on the element observed under its ref, in the document that
        observation came from (NavigationError once that document is gone). The element may be inside an open
        shadow root or a same-origin frame.

        Click, DoubleClick and Hover: scroll the element into view if needed, then a mouse click, double click or
        move at its centre, or, where something else covers the centre, at the point nearest it that hit-tests to
        the element (ElementCoveredError when none does); after a Hover the mouse stays there. Type: scroll into
        view, focus and select-all in the page, then key-by-key typing (some widgets only react to real key
        events), all keys sent at once on Chromium (``keys.py``). Press: scroll into view, focus in the page
        without a click (where the element takes no focus, its nearest ancestor that does, else the body), then
        that one key, pressed and released.
        """
        if isinstance(action, Terminate):
            return
        if action.ref < 0:
            raise InvalidActionError(f"{action}: negative refs are text pseudo-elements, not targets")
        helper = self._observed
        if self._doc_id is None or helper is None:
            raise StaleRefError(f"{action}: observe the page before acting on it")
        what = f"{action} on {self.url}"
        self._check_origin(what)
        try:
            target = await self._guard(
                what, helper.evaluate(LOCATE_JS, [action.ref, self._doc_id, locate_mode(action)]), timeout_s)
        except NavigationError as error:
            raise NavigationError(f"{what}: the page navigated away (now {self.url}) since it was observed"
                                  ) from error
        check_located(what, action.ref, target, self.url)
        self._check_origin(what)  # the helper's document is still the page's: no navigation committed meanwhile
        opened = self._windows_opened
        if isinstance(action, Type):  # locate() already focused the element and selected its content
            # Typing time grows with the text; allow for it on top of the per-call timeout.
            limit = (self.timeout_s if timeout_s is None else timeout_s) + 0.05 * len(action.text)
            await self._guard(what, self._type(action.text), limit)
        else:
            await self._guard(what, send_input(self.raw, action, target), timeout_s)
        if self._windows_opened != opened:
            await self._settle_windows(opened)

    async def _devtools(self) -> CDPSession | None:
        if not self._cdp_tried:
            self._cdp_tried = True
            try:
                self._cdp = await self._context.new_cdp_session(self.raw)
            except PlaywrightError:  # Firefox or WebKit: no DevTools protocol
                self._cdp = None
        return self._cdp

    async def _type(self, text: str) -> None:
        cdp = await self._devtools()
        if cdp is None:
            await self.raw.keyboard.type(text)
            return
        await asyncio.gather(*(cdp.send(method, params) for method, params in key_events(text)))

    async def _settle_windows(self, opened_before: int) -> None:
        """After an action that opened windows: wait until each has shown up with its first document (its first
        navigation routed, refused or allowed, then committed), so the next observation already says what was
        refused and a refused window is being closed. A window that never loads anything threatens nothing:
        stop waiting after a while."""
        deadline = asyncio.get_running_loop().time() + min(self.timeout_s, WINDOW_SETTLE_S)
        while self.lock is not None and self._windows_judged - opened_before < self._windows_opened - opened_before:
            self._window_judged.clear()
            left = deadline - asyncio.get_running_loop().time()
            if left <= 0:
                return
            try:
                await asyncio.wait_for(self._window_judged.wait(), left)
            except asyncio.TimeoutError:
                return

    def _judged_window(self) -> None:
        self._windows_judged += 1
        self._window_judged.set()

    # --- the origin lock -----------------------------------------------------------------------------------------

    async def lock_origins(self, allowed: Iterable[str]) -> OriginLock:
        """Until ``unlock_origins()``: block every navigation of this page's top frame and of its frames to an
        origin outside ``allowed`` before the browser sends it, close the windows it opens that go elsewhere, and
        refuse to act while the page is on another origin. What was stopped shows in each snapshot's ``refused``.

        On Chromium the browser pauses the page's document requests only (the DevTools protocol's Fetch domain),
        so its other requests and its HTTP cache are untouched: Playwright's routing would send every request
        through Python and turn the cache off, which changes when a page's images arrive and so what an
        observation sees. Elsewhere, Playwright's routing it is."""
        await self.unlock_origins()
        lock = self.lock = OriginLock(allowed)
        self.raw.on("popup", self._on_popup)
        cdp = await self._devtools()
        if cdp is None:
            await self._guard("lock origins", self.raw.route(lock.elsewhere, self._route))
            return lock
        if not self._watching:
            self._watching = True
            cdp.on("Page.windowOpen", self._on_window_open)  # each window.open() or target=_blank, as it happens
            cdp.on("Fetch.requestPaused", self._on_request_paused)
        await self._guard("lock origins", cdp.send("Page.enable"))
        tree = await self._guard("lock origins", cdp.send("Page.getFrameTree"))
        self._top_frame_id = tree["frameTree"]["frame"]["id"]
        await self._guard("lock origins", cdp.send("Fetch.enable", {"patterns": [
            {"urlPattern": "*", "resourceType": "Document", "requestStage": "Request"}]}))
        return lock

    async def unlock_origins(self) -> None:
        lock = self.lock
        if lock is None:
            return
        self.lock = None
        self.raw.remove_listener("popup", self._on_popup)
        if not self.is_usable:
            return
        if self._closing:  # the caller gets the page back with the windows the lock refused gone
            await asyncio.wait(self._closing, timeout=self.timeout_s)
        try:
            if self._cdp is not None:  # (only this session's: Playwright's own is untouched)
                await asyncio.wait_for(self._cdp.send("Fetch.disable"), self.timeout_s)
                await asyncio.wait_for(self._cdp.send("Page.disable"), self.timeout_s)
            else:
                await asyncio.wait_for(self.raw.unroute(lock.elsewhere, self._route), self.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError):
            pass  # the page is going away

    def _on_window_open(self, _event: Any) -> None:
        if self.lock is not None:
            self._windows_opened += 1

    def _on_request_paused(self, event: dict[str, Any]) -> None:
        asyncio.ensure_future(self._answer_paused(event))

    async def _answer_paused(self, event: dict[str, Any]) -> None:
        assert self._cdp is not None
        lock, request_id = self.lock, event["requestId"]
        place = "page" if event.get("frameId") == self._top_frame_id else "frame"
        try:
            if lock is None or lock.allows_request(event["request"]["url"], True, place):
                await self._cdp.send("Fetch.continueRequest", {"requestId": request_id})
            else:
                if place == "page":
                    self._count_navigation()
                await self._cdp.send("Fetch.failRequest", {"requestId": request_id, "errorReason": "BlockedByClient"})
        except PlaywrightError:
            pass  # the page closed meanwhile

    async def _route(self, route: Route) -> None:
        request: Request = route.request
        lock = self.lock
        try:
            place = request_place(request)
            if lock is None or lock.allows_request(request.url, request.is_navigation_request(), place):
                await route.fallback()  # to the user's own routes, if any, or the network
            else:
                if place == "page":
                    self._count_navigation()
                await route.abort("blockedbyclient")
        except PlaywrightError:
            pass  # the page closed meanwhile

    def _on_popup(self, popup: Page) -> None:
        lock = self.lock
        if lock is None:
            return
        self._judged_window()  # it has its first document now: where it is can be judged
        if lock.on_window(popup.url):
            self._close_window(popup)
            return

        def navigated(frame: Frame) -> None:  # a window that was blank, or on an allowed origin, until now
            if self.lock is lock and frame.parent_frame is None and lock.on_window(frame.url):
                self._close_window(popup)

        popup.on("framenavigated", navigated)

    def _close_window(self, window: Page) -> None:
        async def close() -> None:
            try:
                await asyncio.wait_for(window.close(), 5.0)
            except (asyncio.TimeoutError, PlaywrightError):
                pass

        task = asyncio.ensure_future(close())
        self._closing.add(task)
        task.add_done_callback(self._closing.discard)

    async def detach(self) -> None:
        """Leave the Playwright page as it was before this BrowserPage took it: no lock, listeners or DevTools
        session of ours (for a page that stays its owner's after a run)."""
        await self.unlock_origins()
        self.raw.remove_listener("crash", self._on_crash)
        self.raw.remove_listener("framenavigated", self._on_navigated)
        if self._cdp is not None:
            try:
                await asyncio.wait_for(self._cdp.detach(), self.timeout_s)
            except (asyncio.TimeoutError, PlaywrightError):
                pass
            self._cdp, self._cdp_tried, self._watching = None, False, False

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
