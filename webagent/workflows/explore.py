"""Workflow-guided exploration: pi_w plays, learns from every episode, and fills the replay buffer.

``explore_step`` is the exploration step of the paper's figure 1, the one thing training (``training/wge.py``),
this module's ``explore`` (what the exploration benchmark measures) and every rollout backend run. ``explore``
repeats it on an ``EnvPool`` and records how fast that went and where the wall-clock went: resetting pages,
observing (DOM snapshots), the policy, and acting.
"""

from __future__ import annotations

import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from webagent.core.actions import Action
from webagent.core.episode import Episode
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.core.policy import Policy
from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.policy import WorkflowPolicy, WorkflowTrace

# ``backend.run``: one episode of the policy per seed, in the order of the seeds (split "train" or "test").
RunEpisodes = Callable[[Policy, list[int], str], Awaitable[list[Episode]]]


async def explore_step(run: RunEpisodes, policy: Policy, buffer: ReplayBuffer | None, seeds: list[int],
                       learn: bool = True, split: str = "train") -> list[Episode]:
    """One exploration step: ``policy`` (pi_w) plays one episode per seed; each episode updates pi_w by REINFORCE
    with its return (when ``learn``), in seed order, so the updates do not depend on which page finished first,
    and goes into ``buffer``, which keeps those that earned the reward."""
    episodes = await run(policy, seeds, split)
    for episode in episodes:
        if learn and isinstance(policy, WorkflowPolicy) and isinstance(episode.trace, WorkflowTrace):
            policy.update(episode.trace, episode.reward)
        if buffer is not None:
            buffer.add(episode)
    return episodes


@dataclass
class TimeSplit:
    """Seconds summed over all pages (pages run concurrently, so the sum can exceed the wall clock)."""

    observe: float = 0.0
    act: float = 0.0
    policy: float = 0.0
    other: float = 0.0  # reset, task bookkeeping, waiting on the event loop

    def as_dict(self) -> dict[str, float]:
        return {"observe": self.observe, "act": self.act, "policy": self.policy, "other": self.other}


@dataclass
class ExploreStats:
    episodes: int = 0
    successes: int = 0
    wall_seconds: float = 0.0
    rewards: list[float] = field(default_factory=list)  # in seed order
    buffer_target: int | None = None
    episodes_to_target: int | None = None  # episodes until the buffer first held buffer_target episodes
    seconds_to_target: float | None = None
    time: TimeSplit = field(default_factory=TimeSplit)

    @property
    def episodes_per_second(self) -> float:
        return self.episodes / self.wall_seconds if self.wall_seconds else 0.0

    def successes_in_first(self, n: int) -> int:
        return sum(r > 0 for r in self.rewards[:n])

    def as_dict(self) -> dict[str, Any]:
        return {"episodes": self.episodes, "successes": self.successes, "wall_seconds": self.wall_seconds,
                "episodes_per_second": self.episodes_per_second, "buffer_target": self.buffer_target,
                "episodes_to_target": self.episodes_to_target, "seconds_to_target": self.seconds_to_target,
                "time_split_s": self.time.as_dict()}


class _TimedActor:
    def __init__(self, actor: Any, split: TimeSplit) -> None:
        self.actor, self.split = actor, split

    @property
    def trace(self) -> Any:  # the timed actor's, so its episode carries it (Episode.trace)
        return getattr(self.actor, "trace", None)

    def act(self, obs: Observation) -> Action:
        started = time.perf_counter()
        try:
            return self.actor.act(obs)
        finally:
            self.split.policy += time.perf_counter() - started


class _TimedPolicy:
    """Hands out actors whose ``act`` time is added to the run's time split."""

    def __init__(self, policy: Policy, split: TimeSplit) -> None:
        self.policy, self.split = policy, split

    def start(self, goal: Goal, rng: np.random.Generator) -> _TimedActor:
        return _TimedActor(self.policy.start(goal, rng), self.split)


def _time_page_calls(pool: Any, split: TimeSplit) -> None:
    """Count time in each page's snapshot/act (instance attributes; a page replaced after a crash is re-wrapped)."""
    for env in pool.envs:
        page = env.page
        page._webagent_split = split  # the wrappers below add to whichever run is current
        if getattr(page, "_webagent_timed", False):
            continue
        for name, bucket in (("snapshot", "observe"), ("act", "act")):

            async def timed(*args: Any, _original: Callable = getattr(page, name), _bucket: str = bucket,
                            _page: Any = page, **kwargs: Any) -> Any:
                started = time.perf_counter()
                try:
                    return await _original(*args, **kwargs)
                finally:
                    current = _page._webagent_split
                    setattr(current, _bucket, getattr(current, _bucket) + time.perf_counter() - started)

            setattr(page, name, timed)
        page._webagent_timed = True


async def explore(pool: Any, policy: Policy, n_episodes: int, buffer: ReplayBuffer | None = None, seed: int = 0,
                  buffer_target: int | None = None, stop_at_target: bool = False, learn: bool = True,
                  split: str = "train") -> ExploreStats:
    """``explore_step`` on ``pool`` (an ``EnvPool``), one episode per page each step, until ``n_episodes``.

    Seeds are ``seed, seed + 1, ...``, each episode with its own generator (from ``seed`` and its own seed), so a
    run repeats whatever the pages' timing. With ``buffer_target``, record when the buffer first holds that many
    episodes (and stop there if ``stop_at_target``).
    """
    stats = ExploreStats(buffer_target=buffer_target)
    started = time.perf_counter()

    async def run(played: Policy, seeds: list[int], split: str) -> list[Episode]:
        _time_page_calls(pool, stats.time)
        return await pool.run(_TimedPolicy(played, stats.time), seeds, split=split,
                              episode_rng=lambda episode_seed: np.random.default_rng([seed, episode_seed]))

    page_seconds, next_seed = 0.0, seed
    while stats.episodes < n_episodes and not (stop_at_target and stats.episodes_to_target is not None):
        seeds = list(range(next_seed, next_seed + min(len(pool.envs), n_episodes - stats.episodes)))
        next_seed += len(seeds)
        for episode in await explore_step(run, policy, buffer, seeds, learn=learn, split=split):
            stats.episodes += 1
            stats.successes += episode.success
            stats.rewards.append(episode.reward)
            page_seconds += episode.seconds
        if buffer_target is not None and stats.episodes_to_target is None and buffer is not None \
                and len(buffer) >= buffer_target:
            stats.episodes_to_target = stats.episodes
            stats.seconds_to_target = time.perf_counter() - started
    stats.wall_seconds = time.perf_counter() - started
    t = stats.time
    t.other = max(0.0, page_seconds - t.observe - t.act - t.policy)
    return stats
