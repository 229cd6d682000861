"""Observing a page: open a URL, evaluate a script, and take the snapshot our DOM extraction (extract_dom.js) makes
of the current document, through a handle on its helper there."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from webagent.browser.errors import NavigationError, ObservationError
from webagent.browser.snapshot import PageSnapshot, snapshot_from_data, snapshot_from_json
from webagent.browser.steps import Steps
from webagent.browser.tab import LOAD_TIMEOUTS, Tab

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


class Observing(Tab):
    def goto_steps(self, url: str, timeout_s: float | None = None, wait_until: str = "load") -> Steps[None]:
        """Open ``url`` (``timeout_s``: default LOAD_TIMEOUTS of the page's call timeouts)."""
        limit = self.timeout_s * LOAD_TIMEOUTS if timeout_s is None else timeout_s
        self._helper = self._observed = self._doc_id = None
        yield self._guarded(f"goto {url}", lambda: self.raw.goto(url, wait_until=wait_until, timeout=limit * 1000),
                            limit + 1)

    def evaluate_steps(self, js: str, arg: Any = None, timeout_s: float | None = None) -> Steps[Any]:
        return (yield self._guarded("evaluate", lambda: self.raw.evaluate(js, arg), timeout_s))

    def _call_helper_steps(self, what: str, js: str, arg: Any, timeout_s: float | None) -> Steps[tuple[Any, Any]]:
        """Call ``js`` on the current document's helper; the handle it ran on and the result. A handle taken
        before the document changed fails without running anything: take the new document's and call again."""
        for attempt in range(2):
            fresh = self._helper is None
            if fresh:
                self._helper = yield self._guarded(what, lambda: self.raw.evaluate_handle(HELPER_JS), timeout_s)
            helper = self._helper
            try:
                return helper, (yield self._guarded(what, lambda: helper.evaluate(js, arg), timeout_s))
            except NavigationError:
                if self._helper is helper:
                    self._helper = None
                if fresh or attempt:
                    raise
        raise AssertionError("unreachable")

    def _refused(self) -> tuple[str, ...]:
        return tuple(self.lock.refused) if self.lock is not None else ()

    def snapshot_steps(self, timeout_s: float | None = None) -> Steps[PageSnapshot]:
        """One page call: the visible elements, the URL, the document id and (on MiniWoB) the episode state."""
        helper, text = yield from self._call_helper_steps(f"observe {self.url}", OBSERVE_JS, None, timeout_s)
        snapshot = snapshot_from_json(text, self.url, self._refused())
        self._observed, self._doc_id = helper, snapshot.doc_id
        return snapshot

    def evaluate_then_snapshot_steps(self, js: str, arg: Any = None, timeout_s: float | None = None
                                     ) -> Steps[tuple[Any, PageSnapshot | None]]:
        """Evaluate the synchronous function ``js`` on ``arg`` and observe right after, in one page call.

        The function's result must be JSON-serialisable. The snapshot is None while images are loading (the
        caller then observes with ``snapshot()``).
        """
        helper, text = yield from self._call_helper_steps(
            "evaluate", EVALUATE_THEN_OBSERVE_JS.format(js=js), arg, timeout_s)
        try:
            data = json.loads(text)
            result, observation = data["result"], data["observation"]
        except (TypeError, ValueError, KeyError) as error:
            raise ObservationError(f"evaluate on {self.url}: the page's answer is malformed ({error})") from None
        if observation is None:
            return result, None
        snapshot = snapshot_from_data(observation, self.url, self._refused())
        self._observed, self._doc_id = helper, snapshot.doc_id
        return result, snapshot
