"""What a training run reads from the task itself before it starts: whether its goals come in words alone, and
which kinds of goal it asks for that no demo shows.

A task whose test-mode goals carry no fields (MiniWoB++'s ``-nl`` tasks: "important email in primary inbox are from
Annemarie.") can only be done by a network that reads the utterance, so DOMnet is trained on the words alone
(pi_w still explores with the train-mode fields). That is ``FeaturizerConfig.goal_view = 'auto'``."""

from __future__ import annotations

from collections.abc import Sequence

from webagent.core.goal import Goal
from webagent.demos.format import Demo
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


# Train-mode goals drawn to see which kinds of goal the task asks for. A field whose values repeat, at most
# CATEGORY_SHARE distinct values per goal that has it (email-inbox's task: delete, star, forward, reply), names a
# kind; one with more (a sender's name, a message) is a slot.
KIND_SAMPLE = 40
CATEGORY_SHARE = 0.25


def goal_kinds(goals: Sequence[Goal], categorical: Sequence[str]) -> list[str]:
    """Each goal's kind: its field names, and the values of its ``categorical`` fields."""
    kinds = []
    for goal in goals:
        names = ",".join(sorted(goal.fields))
        values = ",".join(f"{k}={goal.fields[k]}" for k in sorted(goal.fields) if k in categorical)
        kinds.append(values or names or "(no fields)")
    return kinds


async def uncovered_goal_kinds(task: str, demos: Sequence[Demo], seed0: int = 0,
                               sample: int = KIND_SAMPLE) -> tuple[list[str], list[str]]:
    """(the goal kinds among ``sample`` train-mode goals of ``task``, those of them no demo shows)."""
    env = await AsyncWebEnv.create(task)
    try:
        drawn = [(await env.reset(seed=seed0 + i, options={"split": "train"}))[0].goal for i in range(sample)]
    finally:
        await env.close()
    values: dict[str, list[str]] = {}
    for goal in drawn:
        for key, value in goal.fields.items():
            values.setdefault(key, []).append(value)
    categorical = [key for key, seen in values.items() if len(set(seen)) <= max(1.0, CATEGORY_SHARE * len(seen))]
    kinds = list(dict.fromkeys(goal_kinds(drawn, categorical)))
    shown = set(goal_kinds([demo.goal for demo in demos], categorical))
    return kinds, [kind for kind in kinds if kind not in shown]


async def most_goal_fields(task: str, seed0: int = 0, sample: int = KIND_SAMPLE) -> int:
    """The most fields among ``sample`` train-mode goals of ``task`` (for the step limit: step_limits.py)."""
    env = await AsyncWebEnv.create(task)
    try:
        most = 0
        for seed in range(seed0, seed0 + sample):
            obs, _ = await env.reset(seed=seed, options={"split": "train"})
            most = max(most, len(obs.goal.fields))
        return most
    finally:
        await env.close()
