"""The exploration baseline: actions drawn uniformly from the whole Click/Type space pi_w explores within.

Click any leaf non-text element, or type any goal field value (``Field(*)``; utterance 1-3-grams for language
goals) into any leaf typeable element: the union of every workflow step's action set, with no demo guidance.
"""

from __future__ import annotations

import numpy as np

from webagent.core.actions import Action, Click, Type
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.workflows.constraints import utterance_tokens


def typeable_texts(goal: Goal) -> list[str]:
    if goal.fields:
        return list(dict.fromkeys(goal.fields.values()))
    tokens = utterance_tokens(goal)
    return list(dict.fromkeys(" ".join(tokens[k:k + n]) for n in (1, 2, 3) for k in range(len(tokens) - n + 1)))


class _UniformActor:
    def __init__(self, goal: Goal, rng: np.random.Generator) -> None:
        self.texts = typeable_texts(goal)
        self.rng = rng

    def act(self, obs: Observation) -> Action:
        clicks: list[Action] = [Click(ref=e.ref) for e in obs.leaves()]
        types: list[Action] = [Type(ref=e.ref, text=t) for e in obs.leaves() if e.is_typeable for t in self.texts]
        space = clicks + types
        return space[int(self.rng.integers(len(space)))]


class UniformRandomPolicy:
    """Implements ``webagent.core.policy.Policy``."""

    def start(self, goal: Goal, rng: np.random.Generator) -> _UniformActor:
        return _UniformActor(goal, rng)
