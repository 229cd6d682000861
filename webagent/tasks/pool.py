"""Many episodes at once: N pages of one browser, driven concurrently by asyncio."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

import numpy as np

from webagent.browser import AsyncBrowser
from webagent.core import Episode
from webagent.core.limits import DEFAULT_MAX_STEPS
from webagent.core.policy import Policy
from webagent.tasks.base import Split
from webagent.tasks.env import RECOVERABLE_ERRORS, AsyncWebEnv, TaskFactory, rollout

# How often one episode is re-run after its page or browser crashed before the error propagates.
MAX_EPISODE_RETRIES = 2

# A crash is survivable but never silent: a training run that keeps restarting Chromium is slow or starved of
# memory, and its user should see why. (Training's progress display shows these; elsewhere Python's logging.)
log = logging.getLogger(__name__)


class EnvPool:
    """``pool = await EnvPool.create("miniwob:click-button", n_pages=8)``; ``await pool.run(policy, seeds)``.

    Each page is its own AsyncWebEnv on a shared browser; an episode whose page or browser crashed is re-run
    on a fresh page (the browser is restarted once for all pages that saw the same crash).
    """

    def __init__(self, envs: list[AsyncWebEnv], browser: AsyncBrowser, owns_browser: bool) -> None:
        self.envs = envs
        self.browser = browser
        self._owns_browser = owns_browser
        self.reruns = 0  # episodes re-run after a page or browser crash

    @classmethod
    async def create(cls, spec: str | TaskFactory, n_pages: int, browser: AsyncBrowser | None = None,
                     max_steps: int = DEFAULT_MAX_STEPS) -> EnvPool:
        if n_pages < 1:
            raise ValueError(f"n_pages must be >= 1, got {n_pages}")
        owns = browser is None
        browser = browser or await AsyncBrowser.launch()
        envs = [await AsyncWebEnv.create(spec, browser=browser, max_steps=max_steps) for _ in range(n_pages)]
        return cls(envs, browser, owns)

    async def run(self, policy: Policy, seeds: list[int], split: Split = "train",
                  rng: np.random.Generator | None = None,
                  on_episode: Callable[[Episode], None] | None = None,
                  episode_rng: Callable[[int], np.random.Generator] | None = None) -> list[Episode]:
        """One episode per seed, in the order of ``seeds``. ``rng`` (default: seeded by the first seed) is
        shared by all actors; ``on_episode`` is called as each episode finishes. ``episode_rng(seed)``, when
        given, makes each episode's own generator instead, so a run does not depend on which page finishes first."""
        rng = rng if rng is not None else np.random.default_rng(seeds[0] if seeds else None)
        queue: asyncio.Queue[tuple[int, int]] = asyncio.Queue()
        for index, seed in enumerate(seeds):
            queue.put_nowait((index, seed))
        results: list[Episode | None] = [None] * len(seeds)

        async def worker(env: AsyncWebEnv) -> None:
            while not queue.empty():
                index, seed = queue.get_nowait()
                for attempt in range(MAX_EPISODE_RETRIES + 1):
                    try:
                        episode_generator = episode_rng(seed) if episode_rng is not None else rng
                        episode = await rollout(env, policy, seed=seed, split=split, rng=episode_generator)
                        break
                    except RECOVERABLE_ERRORS as error:
                        if attempt == MAX_EPISODE_RETRIES:
                            raise
                        # env.reset() replaces the dead page/browser on the re-run
                        self.reruns += 1
                        reason = (str(error).splitlines() or [""])[0][:200]
                        log.warning("%s: episode seed %d failed (%s: %s); re-running it on a new page%s "
                                    "(retry %d of %d)", env.name, seed, type(error).__name__, reason,
                                    "" if self.browser.is_connected() else " of a restarted browser", attempt + 1,
                                    MAX_EPISODE_RETRIES)
                results[index] = episode
                if on_episode is not None:
                    on_episode(episode)

        await asyncio.gather(*(worker(env) for env in self.envs))
        return [e for e in results if e is not None]

    async def close(self) -> None:
        for env in self.envs:
            await env.close()
        if self._owns_browser:
            await self.browser.close()
