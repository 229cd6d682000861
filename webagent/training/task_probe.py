"""What a training run reads from the task itself before it starts, from one draw of its goals (``TaskGoals``):
whether its goals come in words alone, the most fields a goal has (for the step limit), and which kinds of goal
it asks for that no demo shows.

A task whose test-mode goals carry no fields (MiniWoB++'s ``-nl`` tasks: "important email in primary inbox are from
Annemarie.") can only be done by a network that reads the utterance, so DOMnet is trained on the words alone
(pi_w still explores with the train-mode fields). That is ``FeaturizerConfig.goal_view = 'auto'``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from webagent.core.goal import Goal
from webagent.demos.format import Demo
from webagent.policies.goal_units import instruction_vocabulary
from webagent.tasks.env import AsyncWebEnv
from webagent.training.config import SeedConfig, TrainConfig

# Test goals drawn to decide: every one of them must lack fields for the task to count as a language task.
PROBE_GOALS = 3
# Train-mode goals drawn to see which kinds of goal the task asks for. A field whose values repeat, at most
# CATEGORY_SHARE distinct values per goal that has it (email-inbox's task: delete, star, forward, reply), names a
# kind; one with more (a sender's name, a message) is a slot.
KIND_SAMPLE = 40
CATEGORY_SHARE = 0.25


@dataclass(frozen=True)
class TaskGoals:
    """Goals drawn from a task before training: ``train`` from the first training seeds, ``test`` from the first
    test seeds (reading a goal plays no episode)."""

    train: tuple[Goal, ...]
    test: tuple[Goal, ...]

    @property
    def test_goals_carry_fields(self) -> bool:
        return any(goal.fields for goal in self.test)

    @property
    def most_fields(self) -> int:
        return max((len(goal.fields) for goal in self.train), default=0)


async def draw_goals(task: str, seeds: SeedConfig = SeedConfig(), train: int = KIND_SAMPLE,
                     test: int = PROBE_GOALS) -> TaskGoals:
    """``train`` train-mode and ``test`` test-mode goals of ``task``, on one page."""
    env = await AsyncWebEnv.create(task)
    try:
        drawn: dict[str, list[Goal]] = {"train": [], "test": []}
        for split, seed0, count in (("train", seeds.train0, train), ("test", seeds.test0, test)):
            for seed in range(seed0, seed0 + count):
                obs, _ = await env.reset(seed=seed, options={"split": split})
                drawn[split].append(obs.goal)
        return TaskGoals(tuple(drawn["train"]), tuple(drawn["test"]))
    finally:
        await env.close()


async def resolve_goal_view(config: TrainConfig, goals: TaskGoals | None = None) -> TrainConfig:
    """``config`` with ``featurizer.goal_view`` 'auto' resolved from the task's test goals (``goals``, drawn here
    when not given); unchanged otherwise, and 'as_given' for a run without DOMnet."""
    if config.featurizer.goal_view != "auto":
        return config
    view = "as_given"
    if config.mode != "workflow_only":
        goals = goals or await draw_goals(config.task, config.seeds, train=0)
        view = "as_given" if goals.test_goals_carry_fields else "language"
    return config.model_copy(update={"featurizer": config.featurizer.model_copy(update={"goal_view": view})})


def with_instruction_words(config: TrainConfig, goals: TaskGoals | None, demos: Sequence[Demo]) -> TrainConfig:
    """``config`` with ``featurizer.instruction_words`` read from the task's train goals and the demos' goals, for
    a network that reads goals in words (``TrainConfig.instruction_backoff``); unchanged when it is off, set by
    hand, or the run has no such network."""
    featurizer = config.featurizer
    if (not config.instruction_backoff or config.mode == "workflow_only" or featurizer.goal_view != "language"
            or featurizer.instruction_words or featurizer.synonyms == "none"):
        return config
    words = instruction_vocabulary([*(goals.train if goals is not None else ()), *(demo.goal for demo in demos)])
    return config.model_copy(update={"featurizer": featurizer.model_copy(update={"instruction_words": words})})


def goal_kinds(goals: Sequence[Goal], categorical: Sequence[str]) -> list[str]:
    """Each goal's kind: its field names, and the values of its ``categorical`` fields."""
    kinds = []
    for goal in goals:
        names = ",".join(sorted(goal.fields))
        values = ",".join(f"{k}={goal.fields[k]}" for k in sorted(goal.fields) if k in categorical)
        kinds.append(values or names or "(no fields)")
    return kinds


async def uncovered_goal_kinds(task: str, demos: Sequence[Demo], goals: TaskGoals | None = None
                               ) -> tuple[list[str], list[str]]:
    """(the goal kinds among the task's drawn train goals, those of them no demo shows); ``goals`` are drawn
    here when not given."""
    drawn = (goals or await draw_goals(task, test=0)).train
    values: dict[str, list[str]] = {}
    for goal in drawn:
        for key, value in goal.fields.items():
            values.setdefault(key, []).append(value)
    categorical = [key for key, seen in values.items() if len(set(seen)) <= max(1.0, CATEGORY_SHARE * len(seen))]
    kinds = list(dict.fromkeys(goal_kinds(drawn, categorical)))
    shown = set(goal_kinds([demo.goal for demo in demos], categorical))
    return kinds, [kind for kind in kinds if kind not in shown]
