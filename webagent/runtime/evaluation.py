"""An exported policy measured as ``webagent run`` executes it: one run of the runtime's own episode loop per seed.

A rollout in a training environment would skip what the runtime adds around the network (the origin lock, the
goal check, the typed-text check, no-progress detection, the learned stop where a run has no check of its own),
so a number from it would not be the number a user gets. Here each seed's goal is drawn by the task itself
(``task.reset(seed, split)``), and the task's own success check ends the run, as with ``webagent run --task``.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from dataclasses import dataclass

from webagent.browser import AsyncBrowser
from webagent.core.errors import WebAgentError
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

    @property
    def success(self) -> bool:
        return self.result is not None and bool(self.result.success)


async def run_seeds(agent: AsyncAgent, task_spec: str, seeds: Sequence[int], split: Split = "test", pages: int = 4,
                    **options: object) -> list[SeedRun]:
    """One ``agent.run`` per seed on ``task_spec`` (``miniwob:NAME`` or ``site:SPEC``), on ``pages`` pages of one
    headless browser, in the order of ``seeds``. ``options``: AsyncAgent.run's limits and checks for every run."""
    browser = await AsyncBrowser.launch(headless=True)
    queue = list(enumerate(seeds))
    runs: list[SeedRun | None] = [None] * len(seeds)

    async def worker() -> None:
        page = await browser.new_page()
        task = make_task(task_spec, page)
        try:
            while queue:
                index, seed = queue.pop(0)
                try:
                    goal = await task.reset(seed, split)
                    runs[index] = SeedRun(seed, await agent.run(goal, page, task=task, **options))
                except WebAgentError as error:  # counted as a failure; the next seed gets a fresh page
                    runs[index] = SeedRun(seed, None, f"{type(error).__name__}: {str(error)[:200]}")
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
