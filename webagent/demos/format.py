"""The demonstration format: a goal, the ordered (observation, action) steps, the outcome, and provenance.

A demo is saved as JSON (or JSON.gz) with a schema version; a directory of such files is what
``webagent train --demos DIR`` takes. A step's action is any element action (Click, Type, DoubleClick, Hover,
Press) or an Unresolved placeholder; schema version 1 covers them all, since a file without the newer kinds reads
exactly as before.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

from webagent.core import Click, DoubleClick, Goal, Hover, Observation, Press, Type
from webagent.core.actions import history_of

SCHEMA_VERSION = 1
SCHEMA_NAME = "webagent.demo"


class Unresolved(BaseModel):
    """A recorded step we could not turn into an action (a hotkey, a click on a non-leaf with many leaves...).

    Kept visible rather than dropped or guessed, so workflow induction can skip it with a shortcut edge.
    """

    model_config = ConfigDict(frozen=True)
    kind: Literal["unresolved"] = "unresolved"
    reason: str
    ref: int | None = None

    def __str__(self) -> str:
        return f"Unresolved({self.reason})"


DemoAction = Annotated[Union[Click, Type, DoubleClick, Hover, Press, Unresolved], Field(discriminator="kind")]


class DemoStep(BaseModel):
    """``observation`` is the page just before ``action``."""

    model_config = ConfigDict(frozen=True)
    observation: Observation
    action: DemoAction


class Provenance(BaseModel):
    model_config = ConfigDict(frozen=True)
    source: str | None = Field(default=None, description="file the demo came from (e.g. a raw MiniWoB recording)")
    recorder: str = Field(description="what produced it, with its version, e.g. 'webagent-recorder/0.1.0'")
    created: str | None = Field(default=None, description="ISO 8601 time")
    seed: int | None = None


class Demo(BaseModel):
    model_config = ConfigDict(frozen=True)

    schema_name: Literal["webagent.demo"] = SCHEMA_NAME
    schema_version: int = SCHEMA_VERSION
    task: str | None = Field(default=None, description="e.g. 'miniwob:login-user', or a URL")
    goal: Goal
    steps: tuple[DemoStep, ...]
    final_observation: Observation | None = Field(default=None, description="the page after the last action")
    # A NaN passes every "reward <= 0" test (comparisons with it are false) and JSON saves it as null, an unknown
    # outcome, which training takes for a success: so a reward is a finite number or absent.
    reward: float | None = Field(default=None, allow_inf_nan=False)
    provenance: Provenance

    @model_validator(mode="after")
    def _with_history(self) -> "Demo":
        """Each state holds the demo's earlier actions (``Observation.history``), as a policy's observations do:
        recordings and files store the pages only."""
        actions = [s.action for s in self.steps]
        if any(s.observation.history for s in self.steps) or not actions:
            return self
        steps = tuple(s.model_copy(update={"observation": s.observation.model_copy(update={"history": history_of(actions[:i])})})
                      for i, s in enumerate(self.steps))
        object.__setattr__(self, "steps", steps)  # frozen: filled once, while the demo is made
        if self.final_observation is not None and not self.final_observation.history:
            object.__setattr__(self, "final_observation",
                               self.final_observation.model_copy(update={"history": history_of(actions)}))
        return self

    @property
    def success(self) -> bool:
        return self.reward is not None and self.reward > 0

    def states(self) -> list[Observation]:
        """Every state: before each step, then the final one when known."""
        out = [s.observation for s in self.steps]
        if self.final_observation is not None:
            out.append(self.final_observation)
        return out
