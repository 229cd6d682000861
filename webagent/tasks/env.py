"""The agent-facing environment: reset to a goal, step with Click/Type/Terminate, recover from crashes."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from playwright.async_api import Error as PlaywrightError

from webagent.browser import (
    AsyncBrowser,
    BrowserCrashedError,
    AsyncBrowserPage,
    BrowserTimeoutError,
    NavigationError,
    PageCrashedError,
    PageSnapshot,
    StaleRefError,
)
from webagent.core import Action, Episode, EpisodeStep, Goal, Observation, Terminate, validate_action
from webagent.core.actions import history_of
from webagent.core.errors import WebAgentError
from webagent.core.limits import DEFAULT_MAX_STEPS
from webagent.core.observation import PastAction
from webagent.core.policy import EpisodeActor, Policy
from webagent.tasks.base import SnapshotOutcome, Split, Task, TaskOutcome
from webagent.tasks.factory import make_task
from webagent.tasks.session import BrowserSession
from webagent.tasks.site_setup import SiteSetupError

TaskFactory = Callable[[AsyncBrowserPage], Task]

# Ending an episode with Terminate() before the task finished counts as a failure, like a timeout.
TERMINATE_UNFINISHED_REWARD = -1.0
# Errors after which the page (or browser) is replaced on the next reset.
RECOVERABLE_ERRORS = (PageCrashedError, BrowserCrashedError, BrowserTimeoutError)
# An action the page made impossible, or a step whose page went away under it (a link that navigated while it
# was observed): the episode fails, and the run goes on.
ACTION_FAILED_REWARD = -1.0
# An episode that hits max_steps without finishing is a failure, in what ``step`` returns and what a rollout records.
TRUNCATED_REWARD = -1.0


class EnvStateError(WebAgentError, RuntimeError):
    """step() before reset(), or after the episode ended."""


@runtime_checkable
class ObservesOnReset(Protocol):
    """Tasks whose reset already observed the page in the same page call (saves a round trip per episode)."""

    def pop_reset_snapshot(self) -> PageSnapshot | None: ...


@runtime_checkable
class StaysOnSite(Protocol):
    """Tasks on one site: a step whose page left it (a link to another site; offline, the browser's error page)
    ends the episode with the task's failure, before anything is read from the foreign page."""

    def left_site(self, url: str, leaving: str | None = None) -> TaskOutcome | None: ...


class AsyncWebEnv(BrowserSession):
    """One task on one page. ``step`` returns ``(obs, reward, terminated, truncated, info)``.

    reward is the task's raw reward on the step that ends the episode, else 0.0. ``Terminate()`` ends the
    episode: reward = the outcome if the task is done, else -1.0. ``truncated`` after ``max_steps`` actions.
    A crashed page or browser is replaced on the next ``reset`` (the browser is restarted, old processes killed).
    """

    def __init__(self, browser: AsyncBrowser, owns_browser: bool, factory: TaskFactory, name: str, max_steps: int,
                 viewport: dict[str, int] | None) -> None:
        super().__init__(browser, owns_browser)
        self._factory = factory
        self.name = name
        self.max_steps = max_steps
        self._viewport = viewport
        self.task: Task | None = None
        self.obs: Observation | None = None
        self._steps = 0
        self._history: tuple[PastAction, ...] = ()  # Observation.history of the episode so far
        self._done = True
        self._generation = 0
        self._goal: Goal | None = None

    @classmethod
    async def create(cls, spec_or_task_factory: str | TaskFactory, browser: AsyncBrowser | None = None,
                     max_steps: int = DEFAULT_MAX_STEPS, viewport: dict[str, int] | None = None,
                     **task_kwargs: Any) -> AsyncWebEnv:
        """``spec_or_task_factory``: ``"miniwob:click-button"``, a URL (``task_kwargs`` go to PageTask), or a
        callable ``page -> Task``. Without ``browser`` the env launches (and later closes) its own."""
        if isinstance(spec_or_task_factory, str):
            spec = spec_or_task_factory
            factory: TaskFactory = lambda page: make_task(spec, page, **task_kwargs)  # noqa: E731
            name = spec
        else:
            factory, name = spec_or_task_factory, getattr(spec_or_task_factory, "__name__", "task")
        owns = browser is None
        browser = browser or await AsyncBrowser.launch()
        env = cls(browser, owns, factory, name, max_steps, viewport)
        try:
            await env._new_task()
        except BaseException:
            await env.close()
            raise
        return env

    async def _new_task(self) -> None:
        self._generation = self.browser.generation
        page = await self.browser.new_page(viewport=self._viewport)
        self.task = self._factory(page)
        if self.name == "task":  # a factory without a useful __name__: use the task's own name
            self.name = self.task.name

    @property
    def page(self) -> AsyncBrowserPage:
        if self.task is None:
            raise EnvStateError("the env is closed")
        return self.task.page

    async def _recover(self) -> None:
        """Replace a dead page (and a dead browser) with fresh ones."""
        if self.task is not None:
            await self.task.close()
            self.task = None
        if not self.browser.is_connected():
            await self.browser.restart(if_generation=self._generation)
        await self._new_task()

    async def _observe(self, snapshot: PageSnapshot | None = None) -> tuple[Observation, TaskOutcome | None]:
        """The observation and the task's outcome, in one page call where the task allows it (none at all when
        ``snapshot`` was already taken)."""
        assert self.task is not None and self._goal is not None
        if snapshot is None:
            snapshot = await self.page.snapshot()
        obs = Observation(goal=self._goal, elements=snapshot.elements, url=snapshot.url, step=self._steps,
                          history=self._history)
        if isinstance(self.task, SnapshotOutcome):
            return obs, self.task.outcome_from_snapshot(snapshot)
        return obs, await self.task.outcome()

    async def _observe_after_action(self) -> tuple[Observation, TaskOutcome | None]:
        """As ``_observe``, where the action may have started a navigation: a document that went away while it
        was observed is waited for and observed again, and a page that left its site (or is leaving it) ends
        the episode there."""
        assert self.task is not None and self._goal is not None
        try:
            snapshot = await self.page.snapshot()
        except NavigationError:
            await self._wait_for_load()
            snapshot = await self.page.snapshot()
        if isinstance(self.task, StaysOnSite):
            left = self.task.left_site(snapshot.url, snapshot.leaving)
            if left is not None:
                return Observation(goal=self._goal, elements=snapshot.elements, url=snapshot.url,
                                   step=self._steps, history=self._history), left
        return await self._observe(snapshot)

    async def _wait_for_load(self) -> None:
        try:
            await asyncio.wait_for(self.page.raw.wait_for_load_state("load"), self.page.timeout_s)
        except (asyncio.TimeoutError, PlaywrightError):
            pass  # a document that never finishes loading is observed as it is

    async def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
                    ) -> tuple[Observation, dict[str, Any]]:
        split: Split = (options or {}).get("split", "train")
        for attempt in range(2):
            if self.task is None or not self.task.page.is_usable:
                await self._recover()
            assert self.task is not None
            try:
                goal = self._goal = await self.task.reset(seed, split)
                self._steps, self._history = 0, ()
                taken = self.task.pop_reset_snapshot() if isinstance(self.task, ObservesOnReset) else None
                obs, _ = await self._observe(taken)
                break
            except NavigationError:
                # A navigation the last episode started (a link to another site, failing slowly offline) cut
                # into this reset's: it has landed by now, so the same page can start over.
                if attempt == 1:
                    raise
            except (*RECOVERABLE_ERRORS, SiteSetupError):
                if attempt == 1:
                    raise
                self.task.page.crashed = True  # force a fresh page (and browser if needed) on the retry
        self._done = False
        self.obs = obs
        return obs, {"goal": goal, "seed": seed, "split": split, "task": self.name,
                     "max_time_s": getattr(self.task, "max_time_s", None)}

    async def step(self, action: Action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if self.obs is None or self._done:
            raise EnvStateError("call reset() before step() (the episode has ended)")
        validate_action(action, self.obs)  # InvalidActionError for unknown refs / typing into non-inputs
        assert self.task is not None
        if isinstance(action, Terminate):
            outcome = await self.task.outcome()
            self._done = True
            reward = outcome.reward if outcome is not None else TERMINATE_UNFINISHED_REWARD
            reason = outcome.reason if outcome is not None else "terminated before the task finished"
            return self.obs, reward, True, False, {"reason": reason, "outcome": outcome}
        try:
            await self.page.act(action)
            self._steps += 1
            self._history = (*self._history, *history_of([action]))
            obs, outcome = await self._observe_after_action()
        except RECOVERABLE_ERRORS:
            self._done = True
            raise
        except NavigationError as error:  # the document went away twice while it was being observed
            self._done = True
            return self.obs, ACTION_FAILED_REWARD, True, False, {
                "reason": f"the page navigated away during the step ({error})", "outcome": None}
        self.obs = obs
        terminated = outcome is not None
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        reward = outcome.reward if outcome is not None else (TRUNCATED_REWARD if truncated else 0.0)
        reason = outcome.reason if outcome is not None else ("max steps reached" if truncated else "")
        return obs, reward, terminated, truncated, {"reason": reason, "outcome": outcome}

    async def close(self) -> None:
        if self.task is not None:
            await self.task.close()
            self.task = None
        await super().close()


# Actions the page made impossible after it was observed (a dropdown item that vanished, a link that navigated):
# rollout() records them as the episode's failure instead of raising, so one such step cannot stop a training run.
ACTION_FAILURES = (StaleRefError, NavigationError)



async def rollout(env: AsyncWebEnv, actor: EpisodeActor | Policy, seed: int | None = None, split: Split = "train",
                  max_steps: int | None = None, rng: np.random.Generator | None = None) -> Episode:
    """Run one episode. ``actor`` may be an EpisodeActor, or a Policy (started on the goal with ``rng``).

    The Episode holds every step's observation and action; its reward is the task's raw reward, -1.0 when the
    episode was truncated at ``max_steps`` (default: the env's) or terminated unfinished.
    """
    started = time.perf_counter()
    limit = env.max_steps if max_steps is None else max_steps
    obs, _ = await env.reset(seed, {"split": split})
    if isinstance(actor, Policy):
        actor = actor.start(obs.goal, rng if rng is not None else np.random.default_rng(seed))
    steps: list[EpisodeStep] = []
    reward, reason = TRUNCATED_REWARD, "max steps reached"
    final_obs = None  # the page after the last action, once seen
    for _ in range(limit):
        action = actor.act(obs)
        steps.append(EpisodeStep(observation=obs, action=action))
        try:
            next_obs, step_reward, terminated, truncated, info = await env.step(action)
        except ACTION_FAILURES as error:  # the page changed under the agent: a failed episode, not a crash
            reward, reason = ACTION_FAILED_REWARD, f"action failed: {error}"
            final_obs = None
            break
        final_obs = next_obs
        if terminated:
            reward, reason = step_reward, info["reason"]
            break
        if truncated:
            break
        obs = next_obs
    return Episode(task=env.name, goal=steps[0].observation.goal if steps else obs.goal, steps=tuple(steps),
                   final_observation=final_obs, reward=reward, seed=seed, split=split, reason=reason,
                   seconds=time.perf_counter() - started, trace=getattr(actor, "trace", None))
