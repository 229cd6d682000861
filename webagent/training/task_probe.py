"""What a training run reads from the task itself before it starts: whether its goals come in words alone.

A task whose test-mode goals carry no fields (MiniWoB++'s ``-nl`` tasks: "important email in primary inbox are from
Annemarie.") can only be done by a network that reads the utterance, so DOMnet is trained on the words alone
(pi_w still explores with the train-mode fields). That is ``FeaturizerConfig.goal_view = 'auto'``."""

from __future__ import annotations

from webagent.tasks.env import AsyncWebEnv
from webagent.training.config import TrainConfig

# Test goals drawn to decide: every one of them must lack fields for the task to count as a language task.
PROBE_GOALS = 3


async def test_goals_carry_fields(task: str, seed0: int, goals: int = PROBE_GOALS) -> bool:
    """Whether any of the task's first ``goals`` test-mode goals (seeds from ``seed0``) has fields."""
    env = await AsyncWebEnv.create(task)
    try:
        for seed in range(seed0, seed0 + goals):
            obs, _ = await env.reset(seed=seed, options={"split": "test"})
            if obs.goal.fields:
                return True
        return False
    finally:
        await env.close()


async def resolve_goal_view(config: TrainConfig) -> TrainConfig:
    """``config`` with ``featurizer.goal_view`` 'auto' resolved from the task's test goals (unchanged otherwise,
    and for a run without DOMnet)."""
    if config.featurizer.goal_view != "auto":
        return config
    view = "as_given"
    if config.mode != "workflow_only":
        view = "as_given" if await test_goals_carry_fields(config.task, config.seeds.test0) else "language"
    return config.model_copy(update={"featurizer": config.featurizer.model_copy(update={"goal_view": view})})
