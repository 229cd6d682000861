"""Where training episodes come from: a small backend interface, and the in-process EnvPool backend.

The training loop only calls ``await backend.run(policy, seeds, split)`` and ``await backend.close()``, so a
backend that spreads pages over processes or machines (Ray) can replace ``EnvPoolBackend`` without touching it.

Each episode gets its own random generator derived from ``(run seed, episode seed, split)``: which page finishes
first then changes nothing, and a run with the same seed repeats.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import torch

from webagent.core.episode import Episode
from webagent.core.policy import Policy
from webagent.tasks.base import Split
from webagent.tasks.pool import EnvPool

_SPLIT_STREAM = {"train": 0, "test": 1}


@runtime_checkable
class RolloutBackend(Protocol):
    async def run(self, policy: Policy, seeds: list[int], split: Split) -> list[Episode]:
        """One episode of ``policy`` per seed, returned in the order of ``seeds``."""
        ...

    async def close(self) -> None: ...


class EnvPoolBackend:
    """Episodes on ``pages`` pages of one local Chromium (the default backend)."""

    def __init__(self, pool: EnvPool, run_seed: int) -> None:
        self.pool = pool
        self.run_seed = run_seed

    @classmethod
    async def create(cls, task_spec: str, pages: int, max_steps: int, run_seed: int) -> EnvPoolBackend:
        return cls(await EnvPool.create(task_spec, n_pages=pages, max_steps=max_steps), run_seed)

    async def run(self, policy: Policy, seeds: list[int], split: Split) -> list[Episode]:
        # DOMnet forwards during rollouts are tiny: more torch threads only fight the browser for the cores.
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return await self.pool.run(
                policy, seeds, split=split,
                episode_rng=lambda seed: np.random.default_rng([self.run_seed, _SPLIT_STREAM[split], seed]))
        finally:
            torch.set_num_threads(threads)

    async def close(self) -> None:
        await self.pool.close()
