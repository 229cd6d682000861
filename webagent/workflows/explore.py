"""Workflow-guided exploration: run pi_w on parallel pages, update it after every episode, keep the successes.

``explore`` drives an ``EnvPool`` in batches of seeds; each finished episode immediately updates pi_w (REINFORCE
with the episode return) and, if it earned the reward, goes into the replay buffer. It records how fast that
went and where the wall-clock went: resetting pages, observing (DOM snapshots), the policy, and acting.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from webagent.core.actions import Action
from webagent.core.episode import Episode
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.core.policy import Policy, TracingPolicy
from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.policy import WorkflowPolicy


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
    rewards: list[float] = field(default_factory=list)  # in completion order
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
    """Run ``n_episodes`` exploration episodes of ``policy`` on ``pool`` (an ``EnvPool``).

    A WorkflowPolicy is updated after each episode when ``learn``; any policy's successes fill ``buffer``.
    With ``buffer_target``, record when the buffer first holds that many episodes (and stop there if
    ``stop_at_target``). Seeds are ``seed, seed + 1, ...``.
    """
    stats = ExploreStats(buffer_target=buffer_target)
    tracing = TracingPolicy(policy)  # remembers each episode's actor: pi_w's update needs its trace
    timed = _TimedPolicy(tracing, stats.time)
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    page_seconds = 0.0

    def on_episode(episode: Episode) -> None:
        nonlocal page_seconds
        trace = tracing.trace_of(episode)
        if learn and isinstance(policy, WorkflowPolicy) and trace is not None:
            policy.update(trace, episode.reward)
        stats.episodes += 1
        stats.successes += episode.success
        stats.rewards.append(episode.reward)
        page_seconds += episode.seconds
        if buffer is not None:
            buffer.add(episode)
        if buffer_target is not None and stats.episodes_to_target is None and buffer is not None \
                and len(buffer) >= buffer_target:
            stats.episodes_to_target = stats.episodes
            stats.seconds_to_target = time.perf_counter() - started

    batch = 4 * len(pool.envs)
    next_seed = seed
    while stats.episodes < n_episodes:
        if stop_at_target and stats.episodes_to_target is not None:
            break
        _time_page_calls(pool, stats.time)
        seeds = list(range(next_seed, next_seed + min(batch, n_episodes - stats.episodes)))
        next_seed += len(seeds)
        await pool.run(timed, seeds, split=split, rng=rng, on_episode=on_episode)
        tracing.clear()  # actors of crashed-and-retried episodes
    stats.wall_seconds = time.perf_counter() - started
    t = stats.time
    t.other = max(0.0, page_seconds - t.observe - t.act - t.policy)
    return stats
