"""A MiniWoB++ task on one of our pages, reset with the official env's protocol."""

from __future__ import annotations

from webagent.browser import AsyncBrowserPage, BrowserTimeoutError, PageSnapshot
from webagent.core import Goal
from webagent.core.errors import WebAgentError
from webagent.tasks.base import Split, TaskOutcome
from webagent.tasks.fields import extract_fields
from webagent.tasks.server import MiniWoBServer

# Tasks whose genProblem() does not fully rebuild the page, so state (widgets, scroll position, pages of
# results) can leak from one episode into the next: these reload the page per episode (~80-110 ms more).
# Every other task reuses the loaded page, which is what makes thousands of episodes cheap.
STATE_LEAKING_PREFIXES = ("choose-date", "scroll-text", "search-engine", "use-autocomplete", "flight.")

# One page call: end any running episode, seed, set the split, start, and report readiness + instruction.
_RESET_JS = """([seed, split]) => {
  core.endEpisode(0);
  // An observation taken after the previous episode ended marked body/containers with refs under the *next*
  // episode id while the ref counter ran on; startEpisodeReal resets the counter to 1, so those stale marks
  // would collide with the new episode's refs (duplicate refs, parent cycles). Start every episode unmarked.
  document.querySelectorAll('[data-wob_ref]').forEach((el) => { delete el.dataset.wob_ref; delete el.dataset.wob_eps; });
  // Nor may focus or click marks leak from whatever the page did before: an episode's first observation must
  // depend only on its seed, or runs (and resumed runs) are not repeatable.
  document.querySelectorAll('[data-webagent_tampered]').forEach((el) => el.removeAttribute('data-webagent_tampered'));
  document.querySelectorAll('[data-tampered]').forEach((el) => { delete el.dataset.tampered; });
  if (document.activeElement && document.activeElement !== document.body) document.activeElement.blur();
  if (seed === null) Math.seedrandom(); else Math.seedrandom(seed);
  core.setDataMode(split);
  core.startEpisodeReal();
  return {ready: WOB_TASK_READY !== false, utterance: core.getUtterance(), max_time_ms: core.EPISODE_MAX_TIME};
}"""
_UTTERANCE_JS = "() => core.getUtterance()"
# Some tasks show images only from CSS (e.g. `content: url(send.png)` on the email buttons): until such an
# image has loaded its element has zero size and is invisible to observe(). Load every image the stylesheets
# name once per page load, so widgets created later in an episode render at full size at once.
_PRELOAD_CSS_IMAGES_JS = """async () => {
  const urls = new Set();
  for (const sheet of document.styleSheets) {
    let rules; try { rules = sheet.cssRules; } catch (e) { continue; }
    for (const rule of rules) for (const m of (rule.cssText || '').matchAll(/url\\(["']?([^"')]+)["']?\\)/g))
      if (!m[1].startsWith('data:')) urls.add(new URL(m[1], sheet.href || location.href).href);
  }
  await Promise.all([...urls].map((u) => new Promise((done) => {
    const img = new Image(); img.onload = img.onerror = done; img.src = u; })));
  return urls.size;
}"""
_STATUS_JS = "() => [WOB_DONE_GLOBAL, WOB_RAW_REWARD_GLOBAL, WOB_REWARD_REASON]"


class MiniWoBTaskError(WebAgentError):
    """A MiniWoB page did not behave like a task page (no core.js, never became ready...)."""


def _goal(task_name: str, response: str | dict) -> Goal:
    # Natural-language email tasks return {utterance, fields} in train mode only; others return the text.
    if isinstance(response, dict):
        return Goal(utterance=response["utterance"], fields={str(k): str(v) for k, v in response["fields"].items()})
    return Goal(utterance=response, fields=extract_fields(task_name, response))


def _outcome(done: bool, raw_reward: float, reason: str | None) -> TaskOutcome | None:
    if not done:
        return None
    return TaskOutcome(reward=float(raw_reward), done=True, reason=reason or "")


class MiniWoBTask:
    """``miniwob:<name>``: success is raw reward > 0; the page's own EPISODE_MAX_TIME ends slow episodes."""

    def __init__(self, name: str, page: AsyncBrowserPage, server: MiniWoBServer | None = None,
                 reload_every_episode: bool | None = None, ready_timeout_s: float = 20.0) -> None:
        self.name = name
        self.page = page
        self.server = server or MiniWoBServer.shared()
        self.url = self.server.url_for(name)
        self.reload_every_episode = (name.startswith(STATE_LEAKING_PREFIXES) if reload_every_episode is None
                                     else reload_every_episode)
        self.ready_timeout_s = ready_timeout_s
        self.max_time_s = 10.0
        self.goal: Goal | None = None
        self._reset_snapshot: PageSnapshot | None = None

    def _page_is_loaded(self) -> bool:
        return self.page.url.split("?", 1)[0].split("#", 1)[0] == self.url

    async def reset(self, seed: int | None = None, split: Split = "train") -> Goal:
        if self.reload_every_episode or not self._page_is_loaded():
            await self.page.goto(self.url)
            await self.page.evaluate(_PRELOAD_CSS_IMAGES_JS)
        # The episode's first observation comes back from the same page call (one round trip fewer).
        info, self._reset_snapshot = await self.page.evaluate_then_snapshot(_RESET_JS, [seed, split])
        if info is None:
            raise MiniWoBTaskError(f"{self.url}: the page has no MiniWoB core.js")
        self.max_time_s = info["max_time_ms"] / 1000
        utterance = info["utterance"]
        if not info["ready"]:  # flight wrappers load their site in an iframe first
            self._reset_snapshot = None  # taken before the site loaded: observe again once it is ready
            try:
                await self.page.raw.wait_for_function("WOB_TASK_READY", timeout=self.ready_timeout_s * 1000)
            except Exception as exc:
                raise BrowserTimeoutError(f"{self.name}: task not ready after {self.ready_timeout_s}s") from exc
            utterance = await self.page.evaluate(_UTTERANCE_JS)
        self.goal = _goal(self.name, utterance)
        return self.goal

    def pop_reset_snapshot(self) -> PageSnapshot | None:
        """The observation taken with the last reset (once; None when it must be taken anew)."""
        snapshot, self._reset_snapshot = self._reset_snapshot, None
        return snapshot

    async def outcome(self) -> TaskOutcome | None:
        done, raw, reason = await self.page.evaluate(_STATUS_JS)
        return _outcome(done, raw, reason)

    def outcome_from_snapshot(self, snapshot: PageSnapshot) -> TaskOutcome | None:
        if snapshot.miniwob is None:
            return None
        return _outcome(snapshot.miniwob.done, snapshot.miniwob.raw_reward, snapshot.miniwob.reason)

    async def close(self) -> None:
        await self.page.close()
