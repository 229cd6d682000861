"""Success rate of a policy on fresh episodes, with a 95% Wilson interval.

Success = reward > 0, counted over all episodes (a timeout or a forced Terminate is a failure, not left out).
"""

from __future__ import annotations

import asyncio
import math
import time

from pydantic import BaseModel, ConfigDict

from webagent.core.episode import Episode
from webagent.core.policy import Policy
from webagent.tasks.base import Split
from webagent.training.rollouts import EnvPoolBackend, RolloutBackend
from webagent.training.step_limits import default_max_steps

Z_95 = 1.959964


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval for a binomial proportion (sane at 0 and n successes, unlike the normal one)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # Exact at the ends (the formula gives 1 - 1e-16 at p = 1)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


class EvalResult(BaseModel):
    model_config = ConfigDict(frozen=True)

    task: str
    split: str
    episodes: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_reward: float
    episodes_per_second: float
    seed0: int

    @classmethod
    def from_episodes(cls, episodes: list[Episode], task: str, split: str, seed0: int, seconds: float) -> EvalResult:
        n = len(episodes)
        successes = sum(e.success for e in episodes)
        low, high = wilson_interval(successes, n)
        return cls(task=task, split=split, episodes=n, successes=successes, success_rate=successes / n if n else 0.0,
                   ci_low=low, ci_high=high, mean_reward=sum(e.reward for e in episodes) / n if n else 0.0,
                   episodes_per_second=n / seconds if seconds > 0 else 0.0, seed0=seed0)

    def __str__(self) -> str:
        return (f"{self.task} [{self.split}]: {self.successes}/{self.episodes} = {self.success_rate:.3f} "
                f"(95% CI {self.ci_low:.3f}-{self.ci_high:.3f}), mean reward {self.mean_reward:.3f}, "
                f"{self.episodes_per_second:.1f} episodes/s")


async def evaluate_on(backend: RolloutBackend, policy: Policy, task: str, episodes: int, seed0: int,
                      split: Split = "test") -> EvalResult:
    """Run seeds ``seed0 .. seed0 + episodes - 1`` on an existing backend (training reuses its pages)."""
    started = time.perf_counter()
    done = await backend.run(policy, list(range(seed0, seed0 + episodes)), split)
    return EvalResult.from_episodes(done, task, split, seed0, time.perf_counter() - started)


async def evaluate_async(policy: Policy, task_spec: str, episodes: int, seed0: int, split: Split = "test",
                         pages: int = 4, max_steps: int | None = None) -> EvalResult:
    backend = await EnvPoolBackend.create(task_spec, pages, max_steps or default_max_steps(task_spec), run_seed=seed0)
    try:
        return await evaluate_on(backend, policy, task_spec, episodes, seed0, split)
    finally:
        await backend.close()


def evaluate(policy: Policy, task_spec: str, episodes: int = 500, seed0: int = 2_000_000, split: Split = "test",
             pages: int = 4, max_steps: int | None = None) -> EvalResult:
    """Blocking: ``episodes`` fresh episodes of ``policy`` on ``task_spec`` (``miniwob:NAME``, ``site:...``, URL)."""
    return asyncio.run(evaluate_async(policy, task_spec, episodes, seed0, split, pages, max_steps))
