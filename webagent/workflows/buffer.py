"""Replay buffer of reward-earning episodes, grouped by goal keys (what DOMnet later learns from).

Grouping by the goal's field-key set keeps goals of different shapes (click-checkboxes with 2 vs 5 targets)
equally represented when sampling; each group is a FIFO of at most ``max_per_group`` episodes.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from webagent.core.cache import IdentityCache
from webagent.core.episode import Episode
from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_text, read_text


class ReplayBufferError(WebAgentError, ValueError):
    """A buffer file that cannot be read back."""


def goal_group(episode: Episode) -> str:
    """The group key: sorted field names joined by '|' ('' for natural-language goals)."""
    return "|".join(sorted(episode.goal.keys))


class ReplayBuffer:
    def __init__(self, max_per_group: int = 1000, min_reward: float = 1.0) -> None:
        self.max_per_group = max_per_group
        self.min_reward = min_reward  # authors keep only episodes with return +1
        self.groups: dict[str, deque[Episode]] = {}
        # Each stored episode's JSON, made once: training checkpoints save the whole buffer every 20 steps, and
        # re-encoding it all took 1.3 s for 300 email-inbox episodes (the pages wait meanwhile).
        self._json: IdentityCache[Episode, str] = IdentityCache(maxsize=None)

    def __len__(self) -> int:
        return sum(len(g) for g in self.groups.values())

    def add(self, episode: Episode) -> bool:
        """Store ``episode`` if it earned the reward; returns whether it was stored."""
        if episode.reward < self.min_reward or not episode.steps:
            return False
        group = self.groups.setdefault(goal_group(episode), deque(maxlen=self.max_per_group))
        if len(group) == group.maxlen:  # the oldest drops out, and its JSON with it
            self._json.discard(group[0])
        group.append(episode)
        return True

    def episodes(self) -> list[Episode]:
        """Every stored episode, group by group."""
        return [episode for group in self.groups.values() for episode in group]

    def sample(self, n: int, rng: np.random.Generator, min_group_size: int = 1) -> list[Episode]:
        """``n`` episodes: a uniformly chosen eligible group each time, then a uniform episode in it."""
        eligible = [g for g in self.groups.values() if len(g) >= min_group_size]
        if not eligible:
            return []
        picks = rng.integers(len(eligible), size=n)
        return [eligible[k][int(rng.integers(len(eligible[k])))] for k in picks]

    def save(self, path: str | Path) -> Path:
        """One JSON document (gzipped when ``path`` ends in .gz, at the fastest level: a checkpoint is written
        often and read on resume only)."""
        header = json.dumps({"format": "webagent.replay-buffer", "version": 1, "max_per_group": self.max_per_group,
                             "min_reward": self.min_reward})
        episodes = ",".join(self._json.get(e, Episode.model_dump_json) for g in self.groups.values() for e in g)
        return atomic_write_text(path, f'{header[:-1]}, "episodes": [{episodes}]}}', compresslevel=1)

    @classmethod
    def load(cls, path: str | Path) -> ReplayBuffer:
        try:
            data = json.loads(read_text(path))
            if data.get("format") != "webagent.replay-buffer":
                raise ReplayBufferError(f"{path}: not a webagent replay buffer")
            buffer = cls(data["max_per_group"], data["min_reward"])
            for raw in data["episodes"]:
                buffer.add(Episode.model_validate(raw))
        except (OSError, json.JSONDecodeError, KeyError, ValidationError) as error:
            raise ReplayBufferError(f"{path}: cannot read replay buffer: {error}") from error
        return buffer
