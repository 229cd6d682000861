"""What every task offers the environment: reset to a goal, report an outcome, close."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict

from webagent.browser import AsyncBrowserPage, PageSnapshot
from webagent.core import Goal
from webagent.core.episode import Split  # defined in core (an Episode records its split); importable from here too


class TaskOutcome(BaseModel):
    """``reward`` is the task's raw reward (MiniWoB: +1 success, -1 failure, partial on flight pages)."""

    model_config = ConfigDict(frozen=True)
    reward: float
    done: bool
    reason: str = ""


@runtime_checkable
class Task(Protocol):
    name: str
    page: AsyncBrowserPage

    async def reset(self, seed: int | None = None, split: Split = "train") -> Goal:
        """Start a new episode; return its goal."""
        ...

    async def outcome(self) -> TaskOutcome | None:
        """The episode's outcome, or None while it is still running."""
        ...

    async def close(self) -> None: ...


@runtime_checkable
class SnapshotOutcome(Protocol):
    """Tasks that can read their outcome from an observation snapshot (saves a page round trip per step)."""

    def outcome_from_snapshot(self, snapshot: PageSnapshot) -> TaskOutcome | None: ...
