"""A rolled-out episode: the observations, the actions taken in them, and the outcome."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.actions import Action
from webagent.core.goal import Goal
from webagent.core.observation import Observation

Split = Literal["train", "test"]


class EpisodeStep(BaseModel):
    model_config = ConfigDict(frozen=True)
    observation: Observation
    action: Action


class Episode(BaseModel):
    """``reward`` is the task's raw reward (MiniWoB: +1 / -1, partial on flight pages); success is reward > 0.
    ``final_observation``: the page after the last action (None when it is not known, e.g. the action failed),
    what a policy learns to recognise as done."""

    model_config = ConfigDict(frozen=True)

    task: str
    goal: Goal
    steps: tuple[EpisodeStep, ...] = ()
    final_observation: Observation | None = None
    reward: float = 0.0
    seed: int | None = None
    split: Split = "train"
    reason: str = ""
    seconds: float = Field(default=0.0, ge=0.0)
    trace: Any = Field(default=None, exclude=True, repr=False,
                       description="what the actor recorded while it played (pi_w: the workflow edges it chose), "
                                   "for its policy's update; travels with the episode, is not saved")

    @property
    def success(self) -> bool:
        return self.reward > 0

    @property
    def actions(self) -> list[Action]:
        return [s.action for s in self.steps]

    def states(self) -> list[Observation]:
        """Every state: before each step, then the final one when known."""
        out = [s.observation for s in self.steps]
        if self.final_observation is not None:
            out.append(self.final_observation)
        return out
