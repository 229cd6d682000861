"""``Agent`` and ``AsyncAgent``: run an exported policy on a web page, with onnxruntime + numpy + Playwright only
(no torch). The two mirror each other: the same methods with the same arguments, blocking or awaited.

    agent = Agent.load("policies/login-user.json")      # checks the model's sha256 and that it loads
    result = agent.run("Enter ashlea and k0UQp", url="http://...", fields=lambda u: {...})
    result = await AsyncAgent.load("policies/login-user.json").run(goal, page=my_playwright_async_page)
    result = agent.run("Delete 'buy milk'", site="examples/todomvc/todomvc.json", url="http://.../react/index.html")

With ``site`` (a site spec, ``SPEC.json`` or ``SPEC.json#PAGE``), the goal's fields come from the spec's phrasings,
the spec's set-up for that goal runs before the first step (a clean slate, then the items it needs, entered
through the page's UI), and the spec's success predicate is the run's success check.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from collections.abc import Callable, Sequence
from typing import Any, Self

import numpy as np
from playwright.async_api import Page as AsyncPage
from playwright.sync_api import Page as SyncPage
from rich.console import Console

from webagent.browser import AsyncBrowser, AsyncBrowserPage
from webagent.browser.sync import BrowserPage, shared_loop
from webagent.core.actions import Action, history_of
from webagent.core.errors import WebAgentError
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.policies.manifest import PolicyManifest
from webagent.runtime.drivers import AsyncDriver, Driver, async_drive, drive, wrap_async_page
from webagent.runtime.episode import FieldParser, RunOptions, as_goal, check_goal, episode
from webagent.runtime.goals import ParsedGoal
from webagent.runtime.inference import OnnxPolicy
from webagent.runtime.log import StepLog
from webagent.runtime.result import RunResult, StepRecord
from webagent.tasks.base import Task
from webagent.tasks.factory import make_task
from webagent.tasks.site import SITE_PREFIX, SiteTask

GoalLike = str | dict[str, str] | Goal
SiteLike = str | os.PathLike[str]
# Stops that, on a run with a success check, mean the check did not pass in time (as the episode loop says for a
# success expression): a site's predicate is such a check.
_UNMET_STOPS = ("step_limit", "time_limit", "action_failed")


class RunSetupError(WebAgentError, ValueError):
    """A run that cannot start: no page and no URL, or a page of a kind this call cannot drive."""


class _GreedyActor:
    def __init__(self, policy: OnnxPolicy) -> None:
        self.policy = policy

    def act(self, obs: Observation) -> Action:
        return self.policy.decide(obs).action


class _LoadedPolicy:
    """What both agents share: the verified policy, and the core Policy interface (so evaluation code can roll
    an agent out like any other policy)."""

    def __init__(self, policy: OnnxPolicy) -> None:
        self.policy = policy

    @classmethod
    def load(cls, manifest_path: str | os.PathLike[str], *, threads: int = 1) -> Self:
        """Read the manifest, verify the model file (exists, sha256, loads as a DOMnet graph). Raises
        ManifestError / ModelMissingError / ModelIntegrityError / ModelLoadError, never touching a page."""
        return cls(OnnxPolicy.load(manifest_path, threads=threads))

    @property
    def manifest(self) -> PolicyManifest:
        return self.policy.manifest

    @property
    def name(self) -> str:
        return self.policy.manifest.name

    def start(self, goal: Goal, rng: np.random.Generator) -> _GreedyActor:
        return _GreedyActor(self.policy)

    def act(self, obs: Observation) -> Action:
        return self.policy.decide(obs).action

    def _prepare(self, goal: GoalLike, options: RunOptions, log: Path | None, console: Console | None,
                 site: bool = False, parsed: ParsedGoal | None = None) -> tuple[Goal, RunOptions, StepLog]:
        """``parsed``: the goal's fields as its task drew or parsed them, which ground it (``goals.ground_goal``).
        On a site the goal is grounded once the spec has parsed its words (``_set_up_site``)."""
        checked = check_goal(as_goal(goal), self.policy, can_parse=site or options.fields is not None,
                             ground=options.check_goal and not site, parsed=parsed)
        step_log = StepLog(console, log)
        user_hook = options.on_step

        def on_step(record: Any) -> None:
            step_log.step(record)
            if user_hook is not None:
                user_hook(record)

        return checked, dataclasses.replace(options, on_step=on_step), step_log

    @staticmethod
    def _finish(result: RunResult, step_log: StepLog, trace: Path | None, log: Path | None) -> RunResult:
        result = result.model_copy(update={"trace": None if trace is None else str(trace),
                                           "log": None if log is None else str(log)})
        step_log.end(result)
        return result


def parsed_goal(task: Task, goal: Goal) -> ParsedGoal | None:
    """The fields ``task`` drew or parsed ``goal`` into, as they ground it; a site spec with a goal sampler names
    its kind field as the one whose value must be a trained one (see ``ParsedGoal``)."""
    if not goal.fields:
        return None
    sampler = task.spec.goals if isinstance(task, SiteTask) else None
    return ParsedGoal(dict(goal.fields), None if sampler is None else (sampler.kind_field,))


class AsyncAgent(_LoadedPolicy):
    """An exported policy run with asyncio, on a webagent AsyncBrowserPage, a Playwright async Page or a browser
    of its own. ``Agent`` is its blocking mirror: the same methods with the same arguments."""

    async def judges_done(self, goal: GoalLike, page: AsyncBrowserPage, history: Sequence[Action] = ()
                          ) -> float | None:
        """p(stop) of the policy's stop head on the page as it is now, after the run's actions ``history`` (None:
        the network has none): whether a run would end by itself here. Benchmarks ask it on the page where a
        task's own check first held."""
        if not self.policy.has_stop:
            return None
        snapshot = await page.snapshot()
        obs = Observation(goal=as_goal(goal), elements=snapshot.elements, url=page.url, step=len(history),
                          history=history_of(history))
        return self.policy.decide(obs).stop_p

    async def run(
        self, goal: GoalLike, page: AsyncBrowserPage | AsyncPage | None = None, *, url: str | None = None,
        task: Task | None = None, site: SiteLike | None = None,
        max_steps: int | None = RunOptions.max_steps, max_seconds: float | None = RunOptions.max_seconds,
        allowed_origins: Sequence[str] | None = RunOptions.allowed_origins, dry_run: bool = RunOptions.dry_run,
        success: str | None = RunOptions.success, fields: FieldParser | None = RunOptions.fields,
        max_repeats: int = RunOptions.max_repeats, screenshots: str | os.PathLike[str] | None = None,
        on_step: Callable[[StepRecord], None] | None = RunOptions.on_step, check_goal: bool = RunOptions.check_goal,
        learned_stop: bool | None = RunOptions.learned_stop, trace: str | os.PathLike[str] | None = None,
        log: str | os.PathLike[str] | None = None, console: Console | None = None, headed: bool = False,
    ) -> RunResult:
        """Run on ``page`` (opened at ``url`` if given), or on a browser of its own at ``url``. ``task``: a
        site/MiniWoB task whose outcome ends the run. ``site``: a site spec whose set-up runs first and whose
        predicate ends the run (``url`` then defaults to the spec's page). The limits and checks are RunOptions'
        fields; ``trace``: a Playwright trace file, ``log``: one JSON line per step, ``console``: where steps
        print."""
        options = RunOptions(max_steps=max_steps, max_seconds=max_seconds, allowed_origins=_origins(allowed_origins),
                             dry_run=dry_run, success=success, fields=fields, max_repeats=max_repeats,
                             screenshots=_path(screenshots), on_step=on_step, check_goal=check_goal,
                             learned_stop=learned_stop)
        return await self._run(goal, page, url, task, site, options, _path(trace), _path(log), console, headed)

    async def _run(self, goal: GoalLike, page: AsyncBrowserPage | AsyncPage | None, url: str | None,
                   task: Task | None, site: SiteLike | None, options: RunOptions, trace_path: Path | None,
                   log_path: Path | None, console: Console | None, headed: bool) -> RunResult:
        parsed = parsed_goal(task, goal) if task is not None and isinstance(goal, Goal) else None
        checked, run_options, step_log = self._prepare(goal, options, log_path, console, site=site is not None,
                                                       parsed=parsed)
        if site is not None and task is not None:
            raise RunSetupError("run: give a site or a task, not both")
        if page is None and url is None and site is None:
            raise RunSetupError("run: give a page or a url to open")
        if isinstance(page, BrowserPage | SyncPage):
            raise RunSetupError("AsyncAgent.run: this is a sync page; use webagent.Agent instead")
        own_browser = await AsyncBrowser.launch(headless=not headed) if page is None else None
        try:
            browser_page = (await own_browser.new_page() if own_browser is not None
                            else page if isinstance(page, AsyncBrowserPage) else wrap_async_page(page))
            if site is not None:
                task, checked, parsed = await self._set_up_site(site, browser_page, checked, url, run_options)
                url = url if url is not None else browser_page.url  # the spec's page, where the set-up left it
            if run_options.learned_stop is None:  # a check of the run's own knows better when it is done
                run_options = dataclasses.replace(run_options,
                                                  learned_stop=task is None and run_options.success is None)
            driver = AsyncDriver(browser_page, task)
            if url is not None and site is None:
                await driver.goto(url)
            if trace_path is not None:
                await driver.start_trace()
            try:
                # The lock is anchored on the URL given, not on wherever the start page's scripts took the browser.
                start_url = url if url is not None else browser_page.url
                result = await async_drive(episode(self.policy, checked, run_options, start_url, parsed), driver)
            finally:
                if trace_path is not None:
                    await driver.stop_trace(trace_path)
            if site is not None and result.success is None and result.stop in _UNMET_STOPS:
                result = result.model_copy(update={"success": False})
        finally:
            if own_browser is not None:
                await own_browser.close()
        return self._finish(result, step_log, trace_path, log_path)

    async def _set_up_site(self, site: SiteLike, page: AsyncBrowserPage, goal: Goal, url: str | None,
                           options: RunOptions) -> tuple[Task, Goal, ParsedGoal | None]:
        """The site task of a run on ``page``: reset on the goal (its fields parsed from the words by the spec,
        its set-up done), the goal as the policy takes it, and the parsed fields it is grounded by."""
        ref = os.fspath(site)
        the_task = make_task(ref if ref.startswith(SITE_PREFIX) else SITE_PREFIX + ref, page, goal=goal, url=url)
        drawn = await the_task.reset(None)
        parsed = parsed_goal(the_task, drawn)
        return the_task, check_goal(drawn, self.policy, can_parse=True, ground=options.check_goal,
                                    parsed=parsed), parsed


class Agent(_LoadedPolicy):
    """An exported policy run blocking: on a Playwright sync Page, a webagent BrowserPage or a browser of its
    own. The blocking mirror of ``AsyncAgent``, with the same methods and arguments."""

    def judges_done(self, goal: GoalLike, page: BrowserPage, history: Sequence[Action] = ()) -> float | None:
        """AsyncAgent.judges_done on a webagent BrowserPage."""
        return shared_loop().run(AsyncAgent(self.policy).judges_done(goal, page.page, history))

    def run(
        self, goal: GoalLike, page: BrowserPage | SyncPage | None = None, *, url: str | None = None,
        task: Task | None = None, site: SiteLike | None = None,
        max_steps: int | None = RunOptions.max_steps, max_seconds: float | None = RunOptions.max_seconds,
        allowed_origins: Sequence[str] | None = RunOptions.allowed_origins, dry_run: bool = RunOptions.dry_run,
        success: str | None = RunOptions.success, fields: FieldParser | None = RunOptions.fields,
        max_repeats: int = RunOptions.max_repeats, screenshots: str | os.PathLike[str] | None = None,
        on_step: Callable[[StepRecord], None] | None = RunOptions.on_step, check_goal: bool = RunOptions.check_goal,
        learned_stop: bool | None = RunOptions.learned_stop, trace: str | os.PathLike[str] | None = None,
        log: str | os.PathLike[str] | None = None, console: Console | None = None, headed: bool = False,
    ) -> RunResult:
        """AsyncAgent.run, blocking. On a Playwright sync Page the run acts on the caller's thread; ``site`` and
        ``task`` then need a BrowserPage or the agent's own browser, whose set-up and outcomes run on asyncio."""
        options = RunOptions(max_steps=max_steps, max_seconds=max_seconds, allowed_origins=_origins(allowed_origins),
                             dry_run=dry_run, success=success, fields=fields, max_repeats=max_repeats,
                             screenshots=_path(screenshots), on_step=on_step, check_goal=check_goal,
                             learned_stop=learned_stop)
        trace_path, log_path = _path(trace), _path(log)
        if isinstance(page, AsyncPage | AsyncBrowserPage):
            raise RunSetupError("Agent.run: this is an async page; use webagent.AsyncAgent instead")
        if not isinstance(page, SyncPage):
            inner = page.page if isinstance(page, BrowserPage) else None
            return shared_loop().run(AsyncAgent(self.policy)._run(goal, inner, url, task, site, options, trace_path,
                                                                  log_path, console, headed))
        if site is not None or task is not None:
            raise RunSetupError("run: site= and task= need a BrowserPage or a browser of the agent's own, not a "
                                "Playwright sync Page")
        checked, run_options, step_log = self._prepare(goal, options, log_path, console)
        if run_options.learned_stop is None:
            run_options = dataclasses.replace(run_options, learned_stop=run_options.success is None)
        driver = Driver(page)
        if url is not None:
            driver.goto(url)
        if trace_path is not None:
            driver.start_trace()
        try:
            result = drive(episode(self.policy, checked, run_options, url if url is not None else page.url), driver)
        finally:
            if trace_path is not None:
                driver.stop_trace(trace_path)
        return self._finish(result, step_log, trace_path, log_path)


def _origins(value: Sequence[str] | None) -> tuple[str, ...] | None:
    if value is None or isinstance(value, str | bytes):  # RunOptions names a lone string as the mistake it is
        return value  # type: ignore[return-value]
    return tuple(value)


def _path(value: str | os.PathLike[str] | None) -> Path | None:
    return None if value is None else Path(value)


__all__ = ["Agent", "RunSetupError"]
