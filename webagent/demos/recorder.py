"""Record a person's demonstrations on any page: what they do becomes a Demo of Click, Type, DoubleClick, Hover
and Press steps.

How the observation before each action is taken: ``recorder.js`` (an init script) listens on ``window`` in the
capture phase, so its listeners run before any of the page's. On ``mousedown`` (a click), on ``beforeinput``
(the first edit of a field) and on a ``keydown`` that is not an edit (Enter, Escape...), it runs our DOM
extraction *synchronously, inside the event*, before the page's handlers and the browser's default action have
run, and sends that observation with the event's target ref to Python through an exposed binding. No
observation is ever taken after the fact, and no race with a re-render is possible.

What the reports become (a Type per field typed into, Press, DoubleClick, a Hover before a click on what hovering
revealed...) is ``webagent.demos.recorder_steps``; this module is the browser session that records them.

``recorder = await Recorder.open("miniwob:login-user", browser=browser)``; ``goal = await recorder.start(seed=3)``;
the person (or a script) acts on ``recorder.page``; ``demo = await recorder.finish()`` waits until the episode ends:
the MiniWoB task is done, the success check holds, ``recorder.stop()`` is called, or the timeout passes.
"""

from __future__ import annotations

import asyncio
import random
import re
import time
from collections.abc import Awaitable, Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

from playwright.async_api import Error as PlaywrightError
from pydantic import BaseModel, ConfigDict, Field

from webagent import __version__
from webagent.browser import AsyncBrowser, AsyncBrowserPage
from webagent.core import Goal, Observation
from webagent.core.errors import WebAgentError
from webagent.demos.errors import RecorderError
from webagent.demos.format import Demo, Provenance
from webagent.demos.io import MINIWOB_PREFIX, save_demo
from webagent.demos.recorder_steps import (  # noqa: F401 - the translation's public names, importable from here too
    RecordedEvent,
    click_action,
    events_to_steps,
    hover_action,
    key_action,
    type_action,
)
from webagent.tasks import MiniWoBTask, Task, TaskOutcome, make_task
from webagent.tasks.base import Split
from webagent.tasks.page_task import SuccessCheck
from webagent.tasks.session import BrowserSession
from webagent.tasks.site import SITE_PREFIX

RECORDER_NAME = f"webagent-recorder/{__version__}"
RECORDER_JS = Path(__file__).with_name("recorder.js").read_text(encoding="utf-8")
BINDING = "__webagentRecord"
_SENT_JS = "() => window.__webagentRecorder ? [window.__webagent.docId, window.__webagentRecorder.sent] : [null, 0]"
_RESET_JS = "() => { if (window.__webagentRecorder) window.__webagentRecorder.reset(); }"
# Seeds drawn for MiniWoB episodes when none is given: replay needs one, so every recorded episode has a seed.
_MAX_SEED = 2**31 - 1

EpisodeScript = Callable[["Recorder", Goal], Awaitable[None]]
# Why a recording ended (not runtime.result.StopReason, why a policy's run ended).
RecordingEnd = Literal["task done", "success check passed", "stopped", "timed out"]


class NothingRecordedError(RecorderError):
    """The episode ended before the person did anything."""


class RecorderConfig(BaseModel):
    """The recorder's knobs, in one place."""

    model_config = ConfigDict(frozen=True)
    timeout_s: float = Field(default=300.0, gt=0, description="an episode ends after this long without another end")
    poll_interval_s: float = Field(default=0.05, gt=0, description="how often the task's outcome is checked")
    flush_timeout_s: float = Field(default=5.0, gt=0, description="how long to wait for in-flight reports at the end")
    viewport: dict[str, int] | None = Field(default=None, description="page size; None: the browser's default")


def goal_from_js(value: Any, where: str) -> Goal:
    """A goal read from the page: ``{utterance, fields}`` or a plain instruction string."""
    if isinstance(value, str) and value.strip():
        return Goal(utterance=value)
    if isinstance(value, dict) and ("utterance" in value or "fields" in value):
        fields = {str(k): str(v) for k, v in (value.get("fields") or {}).items()}
        return Goal(utterance=value.get("utterance"), fields=fields)
    raise RecorderError(f"{where}: the goal expression gave {value!r}, not a string or {{utterance, fields}}")


class Recorder(BrowserSession):
    """Records episodes of one task (``miniwob:NAME`` or a URL) on one page of a webagent AsyncBrowser."""

    def __init__(self, spec: str, task: Task, browser: AsyncBrowser, owns_browser: bool, config: RecorderConfig,
                 goal_js: str | None, has_success_check: bool) -> None:
        super().__init__(browser, owns_browser)
        self.spec = spec
        self.task = task
        self.config = config
        self._goal_js = goal_js
        self._has_success_check = has_success_check
        self._events: list[RecordedEvent] = []
        self._arrived = asyncio.Event()
        self._stop_requested = asyncio.Event()
        self.goal: Goal | None = None
        self.seed: int | None = None
        self._episode: int | None = None
        self._started = 0.0
        self.last_stop_reason: RecordingEnd | None = None  # why the last finished episode ended

    @classmethod
    async def open(cls, spec: str, *, browser: AsyncBrowser | None = None, headless: bool = False,
                   goal: Goal | str | None = None, goal_js: str | None = None, success: SuccessCheck | None = None,
                   config: RecorderConfig | None = None) -> Recorder:
        """A page for ``spec`` with the listeners installed (headed by default: a person records).

        MiniWoB tasks bring their goal and reward. For a URL: ``goal`` (text or Goal), or ``goal_js`` (a JS
        expression giving ``{utterance, fields}`` or a string, evaluated after the page loads), else the page
        title; ``success`` (a JS expression or a callable on the page) ends the episode with reward +1.
        """
        config = config or RecorderConfig()
        is_miniwob = spec.startswith(MINIWOB_PREFIX)
        is_site = spec.startswith(SITE_PREFIX)
        if is_miniwob and (goal is not None or success is not None):
            raise RecorderError(f"{spec}: a MiniWoB task has its own goal and reward; do not pass goal/success")
        if is_site and success is not None:
            raise RecorderError(f"{spec}: a site task has its own success check (the spec's); do not pass success")
        owns = browser is None
        browser = browser or await AsyncBrowser.launch(headless=headless)
        try:
            page = await browser.new_page(viewport=config.viewport)
            fixed_goal = Goal(utterance=goal) if isinstance(goal, str) else goal
            # A site task draws its goal (unless given one) and judges it by its spec; the person recording gets
            # the recorder's time, not the spec's episode limit.
            kwargs: dict[str, Any] = {} if is_miniwob else (
                {"goal": fixed_goal, "max_time_s": config.timeout_s} if is_site else
                {"goal": fixed_goal, "success": success, "max_time_s": config.timeout_s})
            try:
                task = make_task(spec, page, **kwargs)
            except WebAgentError as exc:  # an unknown MiniWoB task, a spec that is not a URL: say which
                await page.close()
                raise RecorderError(f"{spec}: cannot open the task ({exc})") from exc
            recorder = cls(spec, task, browser, owns, config, goal_js, success is not None or is_site)
            await recorder._install()
        except BaseException:
            if owns:
                await browser.close()
            raise
        return recorder

    @property
    def page(self) -> AsyncBrowserPage:
        return self.task.page

    async def _install(self) -> None:
        """Bind the report channel and add the listeners to every document this page will load."""
        raw = self.page.raw
        try:
            await asyncio.wait_for(raw.expose_binding(BINDING, self._on_report), self.page.timeout_s)
            await asyncio.wait_for(raw.add_init_script(script=RECORDER_JS), self.page.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError) as exc:
            await self.page.close()
            raise RecorderError(f"{self.spec}: cannot install the recorder on the page ({exc})") from exc

    def _on_report(self, _source: Any, report: dict[str, Any]) -> None:
        self._events.append(RecordedEvent.model_validate(report))
        self._arrived.set()

    async def start(self, seed: int | None = None, split: Split = "train") -> Goal:
        """Begin an episode: reset the task (a MiniWoB task with ``seed``, drawn at random when None) and
        return its goal. Actions from before this call are forgotten."""
        if seed is None and isinstance(self.task, MiniWoBTask):
            seed = random.randint(0, _MAX_SEED)  # replay needs the seed, so never record without one
        goal = await self.task.reset(seed, split)
        if self._goal_js is not None:
            goal = goal_from_js(await self.page.evaluate(f"() => ({self._goal_js})"), self.spec)
        snapshot = await self.page.snapshot()  # also numbers the page, as AsyncWebEnv.reset does
        await self.page.evaluate(_RESET_JS)
        self._episode = snapshot.miniwob.episode if snapshot.miniwob is not None else None
        self.goal, self.seed = goal, seed
        self._events.clear()
        self._stop_requested.clear()
        self._started = time.monotonic()
        return goal

    def stop(self) -> None:
        """End the current episode now (from another task, a signal handler or a UI callback)."""
        self._stop_requested.set()

    async def _wait_for_end(self, timeout_s: float) -> tuple[TaskOutcome | None, RecordingEnd]:
        deadline = self._started + timeout_s
        while True:
            outcome = await self.task.outcome()
            if outcome is not None and isinstance(self.task, MiniWoBTask):
                return outcome, "task done"  # including MiniWoB's own time limit (raw reward -1)
            if outcome is not None and outcome.reward > 0:
                return outcome, "success check passed"
            if outcome is not None or time.monotonic() >= deadline:  # a PageTask's outcome <= 0 is its time limit
                return None, "timed out"
            if self._stop_requested.is_set():
                return None, "stopped"
            try:
                await asyncio.wait_for(self._stop_requested.wait(), self.config.poll_interval_s)
            except asyncio.TimeoutError:
                pass

    async def _flush(self) -> None:
        """Wait until every report the current document sent has arrived (a binding call is asynchronous)."""
        doc, sent = await self.page.evaluate(_SENT_JS)
        deadline = time.monotonic() + self.config.flush_timeout_s
        while not any(e.doc == doc and e.seq >= sent for e in self._events) and sent > 0:
            self._arrived.clear()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise RecorderError(f"{self.spec}: {sent} reports sent by the page, not all arrived "
                                    f"within {self.config.flush_timeout_s}s")
            try:
                await asyncio.wait_for(self._arrived.wait(), remaining)
            except asyncio.TimeoutError:
                pass

    def _reward(self, outcome: TaskOutcome | None) -> float | None:
        if outcome is not None:
            return outcome.reward
        # Ended by stop() or the timeout: with a success check that never held it is a failure; a MiniWoB task
        # that is still running, or a page without a check, has no known outcome.
        return -1.0 if self._has_success_check else None

    async def finish(self, timeout_s: float | None = None) -> Demo:
        """Wait for the episode to end, then return its demo (RecorderError when nothing was recorded)."""
        if self.goal is None:
            raise RecorderError(f"{self.spec}: call start() before finish()")
        outcome, reason = await self._wait_for_end(self.config.timeout_s if timeout_s is None else timeout_s)
        self.last_stop_reason = reason
        await self._flush()
        events = [e for e in self._events if self._episode is None or e.episode == self._episode]
        steps = events_to_steps(events, self.goal)
        if not steps:
            raise NothingRecordedError(f"{self.spec}: no actions were recorded before the episode ended ({reason})")
        final = await self.page.snapshot()
        demo = Demo(
            task=self.spec,
            goal=self.goal,
            steps=tuple(steps),
            final_observation=Observation(goal=self.goal, elements=final.elements, url=final.url, step=len(steps)),
            reward=self._reward(outcome),
            provenance=Provenance(recorder=RECORDER_NAME, seed=self.seed,
                                  created=datetime.now(timezone.utc).isoformat(timespec="seconds")),
        )
        self.goal = None
        return demo

    async def record_episode(self, seed: int | None = None, split: Split = "train",
                             timeout_s: float | None = None) -> Demo:
        await self.start(seed, split)
        return await self.finish(timeout_s)

    async def close(self) -> None:
        await self.task.close()
        await super().close()


def demo_file_name(demo: Demo, index: int) -> str:
    """``login-user_seed3_20261212T045800_0.json.gz``: task, seed, time, episode number."""
    task = (demo.task or "demo").removeprefix(MINIWOB_PREFIX)
    slug = re.sub(r"[^A-Za-z0-9.-]+", "-", task.split("://", 1)[-1]).strip("-")[:60] or "demo"
    stamp = re.sub(r"[-:]", "", (demo.provenance.created or "")[:19])
    seed = f"_seed{demo.provenance.seed}" if demo.provenance.seed is not None else ""
    return f"{slug}{seed}_{stamp}_{index}.json.gz"


async def record(spec: str, out_dir: str | Path, *, goal: Goal | str | None = None, goal_js: str | None = None,
                 success: SuccessCheck | None = None, episodes: int = 1, seed: int | None = None,
                 split: Split = "train", headless: bool = False, browser: AsyncBrowser | None = None,
                 config: RecorderConfig | None = None, on_start: EpisodeScript | None = None,
                 on_demo: Callable[[Demo, Path], None] | None = None) -> list[Path]:
    """``webagent record SPEC --out DIR``: record ``episodes`` demos in a row, each saved as it finishes.

    Seeds are ``seed, seed + 1, ...`` when ``seed`` is given (MiniWoB episodes get random seeds otherwise).
    ``on_start(recorder, goal)`` runs once each episode has started (show the goal to the person, or act as
    one from a script); ``on_demo(demo, path)`` after each is saved. An episode in which nothing was done is
    skipped; NothingRecordedError when every episode was.
    """
    if episodes < 1:
        raise RecorderError(f"{spec}: episodes must be >= 1, got {episodes}")
    out = Path(out_dir)
    saved: list[Path] = []
    empty: list[str] = []
    async with await Recorder.open(spec, browser=browser, headless=headless, goal=goal, goal_js=goal_js,
                                   success=success, config=config) as recorder:
        for index in range(episodes):
            try:
                goal = await recorder.start(None if seed is None else seed + index, split)
                if on_start is not None:
                    await on_start(recorder, goal)
                demo = await recorder.finish()
            except NothingRecordedError as exc:
                empty.append(str(exc))
                continue
            path = save_demo(demo, out / demo_file_name(demo, index))
            saved.append(path)
            if on_demo is not None:
                on_demo(demo, path)
    if not saved:
        raise NothingRecordedError(f"{spec}: no demo recorded ({'; '.join(empty)})")
    return saved
