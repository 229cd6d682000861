"""An exported policy measured as ``webagent run`` executes it: one run of the runtime's own episode loop per seed.

A rollout in a training environment would skip what the runtime adds around the network (the origin lock, the
goal check, the typed-text check, no-progress detection, the learned stop where a run has no check of its own),
so a number from it would not be the number a user gets. Here each seed's goal is drawn by the task itself
(``task.reset(seed, split)``), and the task's own success check ends the run, as with ``webagent run --task``.
"""

from __future__ import annotations

import asyncio
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from webagent.browser import AsyncBrowser
from webagent.core.errors import WebAgentError
from webagent.core.failures import FailedEpisode, describe_target, failure_folder, keep_failure
from webagent.runtime.agent import AsyncAgent
from webagent.runtime.result import RunResult
from webagent.tasks.base import Split
from webagent.tasks.factory import make_task


@dataclass(frozen=True)
class SeedRun:
    """One seed's run: its result, or why there is none (the page or the browser failed under it: a failure)."""

    seed: int
    result: RunResult | None
    error: str = ""
    goal: str = ""  # the goal drawn for the seed, kept also when the run could not start

    @property
    def success(self) -> bool:
        return self.result is not None and bool(self.result.success)


async def run_seeds(agent: AsyncAgent, task_spec: str, seeds: Sequence[int], split: Split = "test", pages: int = 4,
                    failures: Path | None = None, **options: object) -> list[SeedRun]:
    """One ``agent.run`` per seed on ``task_spec`` (``miniwob:NAME`` or ``site:SPEC``), on ``pages`` pages of one
    headless browser, in the order of ``seeds``. ``options``: AsyncAgent.run's limits and checks for every run.
    ``failures``: keep each failed run's screenshots (one per step), step log and FailedEpisode record in
    ``failures/seed-N/``; a successful run's folder is removed."""
    browser = await AsyncBrowser.launch(headless=True)
    queue = list(enumerate(seeds))
    runs: list[SeedRun | None] = [None] * len(seeds)

    async def worker() -> None:
        page = await browser.new_page()
        task = make_task(task_spec, page)
        try:
            while queue:
                index, seed = queue.pop(0)
                goal = None
                try:
                    goal = await task.reset(seed, split)
                    kept = {} if failures is None else {"screenshots": failure_folder(failures, seed),
                                                        "log": failure_folder(failures, seed) / "run.jsonl"}
                    runs[index] = SeedRun(seed, await agent.run(goal, page, task=task, **options, **kept))
                    if failures is not None:
                        _keep_or_drop(failures, runs[index])
                except WebAgentError as error:  # counted as a failure; the next seed gets a fresh page
                    runs[index] = SeedRun(seed, None, f"{type(error).__name__}: {str(error)[:200]}",
                                          "" if goal is None else str(goal))
                    if failures is not None:
                        _keep_or_drop(failures, runs[index])
                    await task.close()
                    page = await browser.new_page()
                    task = make_task(task_spec, page)
        finally:
            await task.close()

    try:
        await asyncio.gather(*(worker() for _ in range(max(1, min(pages, len(seeds))))))
    finally:
        await browser.close()
    return [run for run in runs if run is not None]


def _keep_or_drop(root: Path, run: SeedRun) -> None:
    folder = failure_folder(root, run.seed)
    if run.success:
        shutil.rmtree(folder, ignore_errors=True)
    else:
        keep_failure(root, failed_run(run))


def failed_run(run: SeedRun) -> FailedEpisode:
    result = run.result
    if result is None:
        return FailedEpisode(seed=run.seed, goal=run.goal, actions=(), targets=(), reward=None, reason=run.error)
    return FailedEpisode(seed=run.seed, goal=str(result.goal), actions=tuple(str(s.action) for s in result.steps),
                         targets=tuple(describe_target(s.target_tag, s.target_text) for s in result.steps),
                         reward=None, reason=f"{result.stop}: {result.reason}")
