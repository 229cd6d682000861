"""The interface every policy implements, so exploration, evaluation and the runtime drive them alike.

A policy is asked for a fresh ``EpisodeActor`` at the start of each episode; the actor keeps whatever per-episode
state the policy needs (pi_w: the chosen demo and its cursor; DOMnet: nothing much) and picks one action per step.
An actor with a ``trace`` attribute (pi_w's record of its choices) has it returned with the episode it played
(``Episode.trace``), wherever the episode was played, for the policy's update.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from webagent.core.actions import Action
from webagent.core.goal import Goal
from webagent.core.observation import Observation


@runtime_checkable
class EpisodeActor(Protocol):
    def act(self, obs: Observation) -> Action:
        """The next action for ``obs``; ``Terminate()`` to end the episode."""
        ...


@runtime_checkable
class Policy(Protocol):
    def start(self, goal: Goal, rng: np.random.Generator) -> EpisodeActor:
        """A new actor for one episode towards ``goal``."""
        ...
