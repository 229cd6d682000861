"""What a run returns: every action with its target, why the run stopped, and per-step timings."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.actions import Action
from webagent.core.goal import Goal

StopReason = Literal[
    "success",  # the success check (JS, task outcome, MiniWoB reward > 0) passed
    "failure",  # the task reported a finished episode that did not succeed
    "policy_ended",  # the policy chose Terminate (no target on the page)
    "policy_done",  # the policy's stop head judged the goal done (p(stop) > 0.5) before acting again
    "no_progress",  # the same action on the same page again: a greedy policy would loop forever
    "step_limit",
    "time_limit",  # the run's wall-clock limit (max_seconds) passed
    "repeated_sequence",  # the next action would finish a block of actions a second time (a sent form again)
    "left_origin",  # the page is on an origin the run may not visit, or was stopped from going to one
    "action_failed",  # the page refused an action (stale ref, navigation under us...)
    "dry_run",
]


class StepTimings(BaseModel):
    model_config = ConfigDict(frozen=True)
    observe_ms: float
    featurize_ms: float
    infer_ms: float
    act_ms: float

    @property
    def total_ms(self) -> float:
        return self.observe_ms + self.featurize_ms + self.infer_ms + self.act_ms


class StepRecord(BaseModel):
    model_config = ConfigDict(frozen=True)
    index: int
    action: Action
    target_tag: str = ""
    target_text: str = Field(default="", description="the target's text, else its value, else its id")
    url: str
    acted: bool = Field(description="False in a dry run")
    timings: StepTimings
    screenshot: str | None = None

    def describe(self) -> str:
        target = f" <{self.target_tag}> {self.target_text!r}" if self.target_tag else ""
        return f"{self.action}{target}"


class RunResult(BaseModel):
    model_config = ConfigDict(frozen=True)
    policy: str
    goal: Goal
    success: bool | None = Field(description="None when no success check was available")
    stop: StopReason
    reason: str
    steps: tuple[StepRecord, ...] = ()
    start_url: str = ""
    end_url: str = ""
    seconds: float = 0.0
    dry_run: bool = False
    trace: str | None = None
    log: str | None = None

    @property
    def actions(self) -> list[Action]:
        return [s.action for s in self.steps]
