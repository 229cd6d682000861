"""Acting on a page: real mouse and keyboard input on the element an observation found under a ref, in the
document that observation came from."""

from __future__ import annotations

from typing import Any

from webagent.browser.errors import BrowserTimeoutError, NavigationError, StaleRefError
from webagent.browser.keys import key_events
from webagent.browser.observing import LOCATE_JS
from webagent.browser.snapshot import check_located
from webagent.browser.steps import Call, Steps, WaitFor
from webagent.browser.tab import WINDOW_SETTLE_S, Tab
from webagent.core import Click, DoubleClick, ElementAction, Hover, InvalidActionError, Press, Terminate, Type

# Typing time grows with the text: a Type gets this much per character on top of the per-call timeout.
TYPE_S_PER_CHAR = 0.05
# After an action, wait until the page has drawn what it did: the next animation frame, then a task after it.
# Frameworks that batch their DOM updates (a microtask, setTimeout 0, requestAnimationFrame) have rendered by then,
# so the next observation shows the result rather than the page between the event and its render. A page whose
# frames do not come (a hidden one) waits at most SETTLE_CAP_MS. A MiniWoB++ page renders in its event handlers
# and reports its own episode state, so it is not waited for: a frame per action would only slow its episodes.
SETTLE_CAP_MS = 100
SETTLE_SLACK_S = 0.5  # on top of the cap, for the call itself on a busy machine
# A target covered by something else is looked at again this often, up to this long, before the action fails:
# what covers it is often on its way out (a date picker or menu fading after its choice, a modal's close
# transition; jQuery's default animation takes 400 ms), and a person waits for that. A target that is covered for
# good costs the wait once.
COVERED_POLL_MS = 100
COVERED_WAIT_MS = 1000
SETTLE_JS = f"""() => new Promise(done => {{
    if (typeof window.WOB_EPISODE_ID !== 'undefined' && window.core) return done();
    const cap = setTimeout(done, {SETTLE_CAP_MS});
    requestAnimationFrame(() => setTimeout(() => {{ clearTimeout(cap); done(); }}, 0));
}})"""


def locate_mode(action: ElementAction) -> str:
    """How ``locate()`` of extract_dom.js readies the element for ``action``: 'click' (a hit-tested point for the
    mouse), 'type' (focused, content selected) or 'focus' (focused without a click, for a key press)."""
    if isinstance(action, Type):
        return "type"
    return "focus" if isinstance(action, Press) else "click"


def send_input(raw: Any, action: ElementAction, target: dict[str, Any]) -> Any:
    """Send the real input of ``action`` to the Playwright Page ``raw`` once ``locate()`` readied the element as
    ``target``. Async and sync Pages have the same methods: this returns an async Page's awaitable, and a sync
    Page's call has happened when it returns. (A Type is typed by ``Acting._type_steps`` where it can be.)"""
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


class Acting(Tab):
    def act_steps(self, action: ElementAction | Terminate, timeout_s: float | None = None) -> Steps[None]:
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
        helper, doc_id = self._observed, self._doc_id
        if doc_id is None or helper is None:
            raise StaleRefError(f"{action}: observe the page before acting on it")
        what = f"{action} on {self.url}"
        self._check_origin(what)
        target = yield from self._locate_steps(what, action, helper, doc_id, timeout_s)
        self._check_origin(what)  # the helper's document is still the page's: no navigation committed meanwhile
        opened = self._windows_opened
        if isinstance(action, Type):  # locate() already focused the element and selected its content
            limit = (self.timeout_s if timeout_s is None else timeout_s) + TYPE_S_PER_CHAR * len(action.text)
            yield self._guarded(what, self._type_steps(action.text), limit)
        else:
            yield self._guarded(what, lambda: send_input(self.raw, action, target), timeout_s)
        if self._windows_opened != opened:
            yield from self._settle_windows_steps(opened)
        yield from self._settle_render_steps(what)

    def _locate_steps(self, what: str, action: ElementAction, helper: Any, doc_id: int, timeout_s: float | None
                      ) -> Steps[dict[str, Any]]:
        """Ready the element for ``action`` (LOCATE_JS) and return where to send the input; while something else
        covers it, look again every COVERED_POLL_MS for up to COVERED_WAIT_MS (then ElementCoveredError)."""
        waited = 0
        while True:
            try:
                target = yield self._guarded(
                    what, lambda: helper.evaluate(LOCATE_JS, [action.ref, doc_id, locate_mode(action)]), timeout_s)
            except NavigationError as error:
                raise NavigationError(f"{what}: the page navigated away (now {self.url}) since it was observed"
                                      ) from error
            covered = isinstance(target, dict) and target.get("status") == "covered" and target.get("by") is not None
            if not covered or waited >= COVERED_WAIT_MS:
                return check_located(what, action.ref, target, self.url)
            yield self._guarded(what, lambda: self.raw.wait_for_timeout(COVERED_POLL_MS), timeout_s)
            waited += COVERED_POLL_MS

    def _settle_render_steps(self, what: str) -> Steps[None]:
        """Wait for the page to render the action (SETTLE_JS), as far as it will say. The action has happened: a
        navigation it started, or a page that holds every call back while one is pending, is no error of the
        action, and the next observation finds out where the page is."""
        try:
            yield self._guarded(f"{what} (waiting for the page to render it)", lambda: self.raw.evaluate(SETTLE_JS),
                                SETTLE_CAP_MS / 1000 + SETTLE_SLACK_S)
        except (NavigationError, BrowserTimeoutError):
            pass

    def _type_steps(self, text: str) -> Steps[None]:
        cdp = yield from self._devtools_steps()
        if cdp is None:
            yield Call(lambda: self.raw.keyboard.type(text))
            return
        yield Call(lambda: [cdp.send(method, params) for method, params in key_events(text)], together=True)

    def _settle_windows_steps(self, opened_before: int) -> Steps[None]:
        """After an action that opened windows: wait until each has shown up with its first document (its first
        navigation routed, refused or allowed, then committed), so the next observation already says what was
        refused and a refused window is being closed. A window that never loads anything threatens nothing:
        stop waiting after a while."""
        def settled() -> bool:
            return self.lock is None or self._windows_judged - opened_before >= self._windows_opened - opened_before

        yield WaitFor(f"wait for the windows {self.url} opened", settled, self._window_judged,
                      min(self.timeout_s, WINDOW_SETTLE_S))
