"""Test helpers for training: demos made by running a scripted solver through the real env (no recordings needed)."""

from __future__ import annotations

import asyncio

from webagent.core.actions import Click, Type
from webagent.demos.format import Demo, DemoStep, Provenance
from webagent.tasks.env import AsyncWebEnv, rollout
from tests.solvers import SOLVERS


def demo_from_episode(episode, task: str) -> Demo:
    """A successful scripted episode as a Demo: each observation with the action taken in it."""
    steps = tuple(DemoStep(observation=s.observation, action=s.action) for s in episode.steps
                  if isinstance(s.action, (Click, Type)))
    return Demo(task=task, goal=episode.goal, steps=steps, reward=episode.reward,
                provenance=Provenance(recorder="tests/solvers.py", seed=episode.seed))


async def _solve(task: str, seeds: list[int]) -> list[Demo]:
    spec = f"miniwob:{task}"
    env = await AsyncWebEnv.create(spec)
    try:
        episodes = [await rollout(env, SOLVERS[task], seed=seed) for seed in seeds]
    finally:
        await env.close()
    return [demo_from_episode(e, spec) for e in episodes if e.success]


def scripted_demos(task: str, seeds: list[int]) -> list[Demo]:
    """Demos of ``task`` from its scripted solver on the given train-mode seeds (failed episodes dropped)."""
    return asyncio.run(_solve(task, seeds))
