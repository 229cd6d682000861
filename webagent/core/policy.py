"""The interface every policy implements, so exploration, evaluation and the runtime drive them alike.

A policy is asked for a fresh ``EpisodeActor`` at the start of each episode; the actor keeps whatever per-episode
state the policy needs (pi_w: the chosen demo and its cursor; DOMnet: nothing much) and picks one action per step.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from webagent.core.actions import Action
from webagent.core.episode import Episode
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


class TracingPolicy:
    """Wraps a policy so each finished episode can be matched with the actor that played it (pi_w's update needs
    the actor's trace). ``rollout`` keeps the goal object it started the actor on as ``Episode.goal``.

    A backend that plays episodes in other processes (``ray_backend``) cannot match by object identity there: it
    sends back each episode's trace with it and hands it over with ``attach_trace``; ``trace_of`` then finds it
    the same way for both kinds of backend."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self._actors: dict[int, EpisodeActor] = {}
        self._traces: dict[int, Any] = {}

    def start(self, goal: Goal, rng: np.random.Generator) -> EpisodeActor:
        actor = self.policy.start(goal, rng)
        self._actors[id(goal)] = actor
        return actor

    def actor_of(self, episode: Episode) -> EpisodeActor | None:
        return self._actors.pop(id(episode.goal), None)

    def attach_trace(self, episode: Episode, trace: Any) -> None:
        """Record the trace of an episode played elsewhere (the actor stayed in the worker process)."""
        self._traces[id(episode.goal)] = trace

    def trace_of(self, episode: Episode) -> Any | None:
        """The ``trace`` of the actor that played ``episode`` (None when its actor keeps none)."""
        if id(episode.goal) in self._traces:
            return self._traces.pop(id(episode.goal))
        return getattr(self.actor_of(episode), "trace", None)

    def clear(self) -> None:
        self._actors.clear()
        self._traces.clear()
