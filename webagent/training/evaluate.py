"""Success rate of a policy on fresh episodes, with a 95% Wilson interval; and how well a stop head ends them.

Success = reward > 0, counted over all episodes (a timeout or a forced Terminate is a failure, not left out).
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from webagent.core.episode import Episode
from webagent.core.failures import FailedEpisode, describe_target, failure_folder, keep_failure, target_of
from webagent.core.files import atomic_write_text
from webagent.core.limits import DEFAULT_MAX_STEPS
from webagent.core.observation import Observation
from webagent.core.policy import Policy
from webagent.policies.action_coding import STOP_THRESHOLD
from webagent.tasks.base import Split
from webagent.training.config import SeedConfig
from webagent.training.rollouts import EnvPoolBackend, RolloutBackend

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


# p(the goal is done) on each of a batch of observations: NeuralPolicy.stop_probabilities, or a runtime policy's.
StopScorer = Callable[[Sequence[Observation]], Sequence[float]]


class TerminationReport(BaseModel):
    """Where a stop head first says "done" (p(stop) > threshold) along each episode's states (``Episode.states``),
    against the first state where the task is done.

    Of the episodes whose task got done: ``exact`` stopped first at that state, ``early`` before it (the run would
    end with the task undone), ``late`` after it and ``never`` on none of the states (the run would go on acting
    on a finished task until a limit ends it). Of the episodes whose task was never done, ``false_stops``
    stopped somewhere (a run would end there, claiming nothing but having done nothing more)."""

    model_config = ConfigDict(frozen=True)

    threshold: float = STOP_THRESHOLD
    done_episodes: int = 0
    exact: int = 0
    early: int = 0
    late: int = 0
    never: int = 0
    undone_episodes: int = 0
    false_stops: int = 0
    skipped: int = 0  # done after the last state given (a success without its final observation): not scored

    @property
    def exact_rate(self) -> float:
        return self.exact / self.done_episodes if self.done_episodes else 0.0

    def __str__(self) -> str:
        return (f"stop head: {self.exact}/{self.done_episodes} stop when done, {self.early} early, {self.late} late, "
                f"{self.never} never; {self.false_stops}/{self.undone_episodes} unfinished episodes stopped")


def default_done_at(episode: Episode) -> int | None:
    """The index in ``episode.states()`` of the first state where the task is done: a successful episode's final
    state (environments end episodes on success, so it is the page after the action that finished the task),
    None for an episode that failed."""
    return len(episode.steps) if episode.success else None


def termination_report(stop_probabilities: StopScorer, episodes: Sequence[Episode],
                       done_at: Callable[[Episode], int | None] = default_done_at,
                       threshold: float = STOP_THRESHOLD) -> TerminationReport:
    """Score the stop head on every state of every episode (one batch per episode) and count where it first
    stops against ``done_at(episode)`` (an index into ``episode.states()``, None: the task was never done)."""
    counts = dict.fromkeys(("done_episodes", "exact", "early", "late", "never", "undone_episodes", "false_stops",
                            "skipped"), 0)
    for episode in episodes:
        done = done_at(episode)
        states = episode.states()
        if done is not None and done >= len(states):  # done after the last action, and that page is not known
            counts["skipped"] += 1
            continue
        stops = [t for t, p in enumerate(stop_probabilities(states)) if p > threshold]
        first = stops[0] if stops else None
        if done is None:
            counts["undone_episodes"] += 1
            counts["false_stops"] += first is not None
            continue
        counts["done_episodes"] += 1
        outcome = "never" if first is None else "exact" if first == done else "early" if first < done else "late"
        counts[outcome] += 1
    return TerminationReport(threshold=threshold, **counts)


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
    # A won episode's reward up to 1, averaged: the success rate where a win is worth 1, and partial credit where a
    # task pays a fraction for a partly right answer (some of a form's fields), so "all episodes won" is not "done"
    credit: float = 0.0
    episodes_per_second: float
    seed0: int
    termination: TerminationReport | None = None  # when a stop head was measured on the episodes

    @classmethod
    def from_episodes(cls, episodes: list[Episode], task: str, split: str, seed0: int, seconds: float,
                      termination: TerminationReport | None = None) -> EvalResult:
        return cls.from_outcomes([e.success for e in episodes], [e.reward for e in episodes], task, split, seed0,
                                 seconds, termination)

    @classmethod
    def from_outcomes(cls, wins: Sequence[bool], rewards: Sequence[float], task: str, split: str, seed0: int,
                      seconds: float, termination: TerminationReport | None = None) -> EvalResult:
        """From each episode's success and reward (runs of the runtime report a success, not a reward)."""
        n, successes = len(wins), sum(wins)
        low, high = wilson_interval(successes, n)
        return cls(task=task, split=split, episodes=n, successes=successes, success_rate=successes / n if n else 0.0,
                   ci_low=low, ci_high=high, mean_reward=sum(rewards) / n if n else 0.0,
                   credit=sum(min(1.0, r) for w, r in zip(wins, rewards, strict=True) if w) / n if n else 0.0,
                   episodes_per_second=n / seconds if seconds > 0 else 0.0, seed0=seed0, termination=termination)

    def __str__(self) -> str:
        return (f"{self.task} [{self.split}]: {self.successes}/{self.episodes} = {self.success_rate:.3f} "
                f"(95% CI {self.ci_low:.3f}-{self.ci_high:.3f}), mean reward {self.mean_reward:.3f}, "
                f"{self.episodes_per_second:.1f} episodes/s" + (f"; {self.termination}" if self.termination else ""))


async def evaluate_on(backend: RolloutBackend, policy: Policy, task: str, episodes: int, seed0: int,
                      split: Split = "test", stop_scorer: StopScorer | None = None,
                      failures: Path | None = None) -> EvalResult:
    """Run seeds ``seed0 .. seed0 + episodes - 1`` on an existing backend (training reuses its pages).
    ``stop_scorer``: also measure a stop head on the episodes (``termination_report``); the environment's own
    success check still ends them. ``failures``: keep each failed episode in ``failures/seed-N/`` (its
    FailedEpisode record, and the whole episode, every page it saw, as episode.json.gz)."""
    started = time.perf_counter()
    done = await backend.run(policy, list(range(seed0, seed0 + episodes)), split)
    seconds = time.perf_counter() - started
    termination = termination_report(stop_scorer, done) if stop_scorer is not None else None
    if failures is not None:
        for episode in done:
            if not episode.success:
                keep_failure(failures, failed_episode(episode))
                atomic_write_text(failure_folder(failures, episode.seed or 0) / "episode.json.gz",
                                  episode.model_dump_json())
    return EvalResult.from_episodes(done, task, split, seed0, seconds, termination)


def failed_episode(episode: Episode) -> FailedEpisode:
    targets = tuple(describe_target(*target_of(s.action, s.observation)) for s in episode.steps)
    return FailedEpisode(seed=episode.seed or 0, goal=str(episode.goal), actions=tuple(str(a) for a in episode.actions),
                         targets=targets, reward=episode.reward, reason=episode.reason)


async def async_evaluate(policy: Policy, task_spec: str, episodes: int, seed0: int, split: Split = "test",
                         pages: int = 4, max_steps: int | None = None, failures: Path | None = None) -> EvalResult:
    backend = await EnvPoolBackend.create(task_spec, pages, max_steps or DEFAULT_MAX_STEPS, run_seed=seed0)
    try:
        return await evaluate_on(backend, policy, task_spec, episodes, seed0, split, failures=failures)
    finally:
        await backend.close()


def evaluate(policy: Policy, task_spec: str, episodes: int = 500, seed0: int = SeedConfig().test0,
             split: Split = "test", pages: int = 4, max_steps: int | None = None,
             failures: Path | None = None) -> EvalResult:
    """Blocking: ``episodes`` fresh episodes of ``policy`` on ``task_spec`` (``miniwob:NAME``, ``site:...``, URL)."""
    return asyncio.run(async_evaluate(policy, task_spec, episodes, seed0, split, pages, max_steps, failures))
