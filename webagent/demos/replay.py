"""Re-execute a demo's actions on a fresh page in the same state, step by step, and say where it diverges.

The page state is rebuilt from the demo: a MiniWoB episode from ``demo.task`` and ``provenance.seed`` (the same
seed gives the same problem), a static page from its URL. Before each step the page is observed again and the
demo's target is looked up by its ref: when the element there has the recorded tag and text the step is ``ok``;
otherwise the target is searched by (tag, text, id) and the step is ``re-resolved`` when exactly one element, or
the nearest of several, matches; when none does the step ``diverged`` and (by default) replay stops there.

``result = await replay(demo)``; ``result.steps[i].status``; ``result.reward`` vs ``result.demo_reward``.
"""

from __future__ import annotations

import asyncio
import math
import time
from enum import Enum
from pathlib import Path

from typing import Annotated, Union

from pydantic import BaseModel, ConfigDict, Field

from webagent.browser import AsyncBrowser, BrowserError, AsyncBrowserPage
from webagent.core import Click, DOMElement, DoubleClick, Goal, Hover, InvalidActionError, Observation, Press, Type
from webagent.core.actions import ElementAction
from webagent.core.errors import WebAgentError
from webagent.demos.errors import ReplayError
from webagent.demos.format import Demo, DemoAction, Unresolved
from webagent.demos.io import MINIWOB_PREFIX, load_demo
from webagent.tasks import MiniWoBTask, Task, TaskOutcome, make_task
from webagent.tasks.base import Split
from webagent.tasks.page_task import SuccessCheck
from webagent.tasks.site import SITE_PREFIX, SiteTask

URL_SCHEMES = ("http://", "https://", "file://")
ExecutedAction = Annotated[Union[Click, Type, DoubleClick, Hover, Press], Field(discriminator="kind")]


class ReplayConfig(BaseModel):
    model_config = ConfigDict(frozen=True)
    settle_timeout_s: float = Field(default=2.0, ge=0, description="after the last step, wait this long for the outcome")
    poll_interval_s: float = Field(default=0.05, gt=0)
    stop_on_divergence: bool = Field(default=True, description="stop at the first diverged step (later refs are moot)")
    split: Split = "train"
    viewport: dict[str, int] | None = None


class StepStatus(str, Enum):
    OK = "ok"  # the recorded ref holds the recorded element
    RE_RESOLVED = "re-resolved"  # the element was found under another ref by (tag, text, id)
    DIVERGED = "diverged"  # the element is not on the page (or acting on it failed)
    SKIPPED = "skipped"  # an Unresolved step: nothing to execute


class ReplayStep(BaseModel):
    model_config = ConfigDict(frozen=True)
    index: int
    recorded: DemoAction
    executed: ExecutedAction | None = None
    status: StepStatus
    reason: str = ""


class ReplayResult(BaseModel):
    model_config = ConfigDict(frozen=True)
    task: str
    seed: int | None
    goal_matches: bool = Field(description="the fresh episode's goal equals the demo's (a seed that reproduces)")
    steps: tuple[ReplayStep, ...]
    reward: float | None = Field(description="the task's reward after the replay; None when it is unknown")
    demo_reward: float | None
    reason: str = ""

    @property
    def diverged_at(self) -> int | None:
        return next((s.index for s in self.steps if s.status is StepStatus.DIVERGED), None)

    @property
    def reproduced(self) -> bool:
        """Every step ran without divergence and the reward is the recorded one."""
        return self.diverged_at is None and self.reward == self.demo_reward

    def lines(self) -> list[str]:
        out = [f"{self.task} (seed {self.seed}): reward {self.reward} (recorded {self.demo_reward})"
               + ("" if self.goal_matches else "; the goal differs from the recorded one")]
        for s in self.steps:
            out.append(f"  {s.index + 1}. {s.status.value}: {s.recorded}" + (f" -> {s.executed}" if s.executed
                       and s.executed != s.recorded else "") + (f" ({s.reason})" if s.reason else ""))
        return out


# ---------------------------------------------------------------- finding a step's target on the fresh page


def _describe(element: DOMElement) -> str:
    return f"<{element.tag}> {element.text[:40]!r}" + (f" #{element.id}" if element.id else "")


def _same(a: DOMElement, b: DOMElement) -> bool:
    return a.tag == b.tag and a.text == b.text


def resolve_target(recorded: DOMElement, fresh: Observation) -> tuple[DOMElement | None, StepStatus, str]:
    """Where the recorded element is in ``fresh``: (element, status, reason); element None when it diverged."""
    here = fresh.element(recorded.ref)
    if here is not None and _same(here, recorded):
        return here, StepStatus.OK, ""
    was = f"ref {recorded.ref} is now {_describe(here)}" if here is not None else f"ref {recorded.ref} is gone"
    matches = [e for e in fresh.elements if not e.is_text and _same(e, recorded) and e.id == recorded.id]
    if not matches:
        return None, StepStatus.DIVERGED, f"{was}; no {_describe(recorded)} on the page"
    x, y = recorded.center
    nearest = min(matches, key=lambda e: math.dist(e.center, (x, y)))
    among = f" (nearest of {len(matches)})" if len(matches) > 1 else ""
    return nearest, StepStatus.RE_RESOLVED, f"{was}; {_describe(recorded)} found as ref {nearest.ref}{among}"


def _retarget(action: ElementAction, ref: int) -> ElementAction:
    return action.model_copy(update={"ref": ref})


# ---------------------------------------------------------------- opening the page state the demo started from


def _open_task(demo: Demo, page: AsyncBrowserPage, spec: str | None, success: SuccessCheck | None) -> Task:
    if not spec:
        raise ReplayError("the demo has no task; pass url= to replay it on a page")
    if spec.startswith((MINIWOB_PREFIX, SITE_PREFIX)):  # seeded tasks that report their own reward
        if demo.provenance.seed is None:
            raise ReplayError(f"{spec}: the demo has no provenance.seed, so its episode cannot be rebuilt")
        # A site draws its goal from the seed with its own expression; the demo's goal may come from another.
        kwargs: dict = {"goal": demo.goal} if spec.startswith(SITE_PREFIX) else {}
    elif spec.startswith(URL_SCHEMES):
        kwargs = {"goal": demo.goal, "success": success, "max_time_s": math.inf}
    else:
        raise ReplayError(f"task {spec!r} is neither miniwob:NAME, site:SPEC.json nor a URL; pass url= to say where to replay it")
    try:
        return make_task(spec, page, **kwargs)
    except WebAgentError as exc:
        raise ReplayError(f"{spec}: {exc}") from exc


async def _final_outcome(task: Task, settle_s: float, poll_s: float) -> TaskOutcome | None:
    """The task's outcome, waiting up to ``settle_s`` for pages that finish asynchronously."""
    deadline = time.monotonic() + settle_s
    while True:
        outcome = await task.outcome()
        if outcome is not None or time.monotonic() >= deadline:
            return outcome
        await asyncio.sleep(poll_s)  # polling the page: no event tells us it finished


async def _reward(task: Task, has_check: bool, settle_s: float, poll_s: float) -> float | None:
    """MiniWoB: the raw reward once done (None while still running). A page: +1 when its success check holds,
    -1 when it does not, None without a check (nothing to wait for then)."""
    seeded = isinstance(task, (MiniWoBTask, SiteTask))
    if not seeded and not has_check:
        return None
    outcome = await _final_outcome(task, settle_s, poll_s)
    if seeded:
        return outcome.reward if outcome is not None else None
    return 1.0 if outcome is not None and outcome.reward > 0 else -1.0


# ---------------------------------------------------------------- replay


async def replay(demo: Demo, *, browser: AsyncBrowser | None = None, url: str | None = None,
                 success: SuccessCheck | None = None, config: ReplayConfig | None = None) -> ReplayResult:
    """Replay ``demo`` on a fresh page. ``url`` overrides ``demo.task`` (e.g. a modified copy of the page);
    ``success`` (JS expression or callable) gives a URL demo its reward (+1 when it holds, else -1)."""
    config = config or ReplayConfig()
    owns = browser is None
    browser = browser or await AsyncBrowser.launch()
    try:
        page = await browser.new_page(viewport=config.viewport)
        spec = url or demo.task
        try:
            task = _open_task(demo, page, spec, success)
        except ReplayError:
            await page.close()
            raise
        try:
            return await _replay_on(task, spec or "", demo, success is not None, config)
        finally:
            await task.close()
    finally:
        if owns:
            await browser.close()


async def _replay_on(task: Task, spec: str, demo: Demo, has_check: bool, config: ReplayConfig) -> ReplayResult:
    goal: Goal = await task.reset(demo.provenance.seed, config.split)
    page = task.page
    steps: list[ReplayStep] = []
    reason = ""
    for index, step in enumerate(demo.steps):
        recorded_action = step.action
        if isinstance(recorded_action, Unresolved):
            steps.append(ReplayStep(index=index, recorded=recorded_action, status=StepStatus.SKIPPED,
                                    reason=recorded_action.reason))
            continue
        snapshot = await page.snapshot()
        fresh = Observation(goal=goal, elements=snapshot.elements, url=snapshot.url, step=index)
        recorded = step.observation.element(recorded_action.ref)
        if recorded is None:
            target, status, why = None, StepStatus.DIVERGED, f"ref {recorded_action.ref} is not in the demo's own observation"
        else:
            target, status, why = resolve_target(recorded, fresh)
        executed = _retarget(recorded_action, target.ref) if target is not None else None
        if executed is not None:
            try:
                await page.act(executed)
            except (BrowserError, InvalidActionError) as exc:
                status, why = StepStatus.DIVERGED, f"{executed} failed: {exc}"
        steps.append(ReplayStep(index=index, recorded=recorded_action, executed=executed, status=status, reason=why))
        if status is StepStatus.DIVERGED and config.stop_on_divergence:
            reason = f"stopped at step {index + 1}: {why}"
            break
    reward = await _reward(task, has_check, settle_s=0.0 if reason else config.settle_timeout_s,
                           poll_s=config.poll_interval_s)
    return ReplayResult(task=spec, seed=demo.provenance.seed,
                        goal_matches=goal == demo.goal, steps=tuple(steps), reward=reward,
                        demo_reward=demo.reward, reason=reason)


async def replay_file(path: str | Path, *, browser: AsyncBrowser | None = None, url: str | None = None,
                      success: SuccessCheck | None = None, config: ReplayConfig | None = None) -> ReplayResult:
    """``webagent demos replay FILE``: load a demo file (DemoLoadError when bad) and replay it."""
    demo = load_demo(path)
    try:
        return await replay(demo, browser=browser, url=url, success=success, config=config)
    except ReplayError as exc:
        raise ReplayError(f"{path}: {exc}") from exc
