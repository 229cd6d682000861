"""What the agent sees at one step: the goal, the page's elements, where it is and when."""

from __future__ import annotations

from functools import cached_property

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.dom import DOMElement
from webagent.core.goal import Goal


class Observation(BaseModel):
    model_config = ConfigDict(frozen=True)

    goal: Goal
    elements: tuple[DOMElement, ...] = ()
    url: str = ""
    step: int = Field(default=0, ge=0)

    @cached_property
    def by_ref(self) -> dict[int, DOMElement]:
        return {e.ref: e for e in self.elements}

    def element(self, ref: int) -> DOMElement | None:
        return self.by_ref.get(ref)

    def leaves(self) -> list[DOMElement]:
        """Leaf elements that can be acted on (text pseudo-elements excluded)."""
        return [e for e in self.elements if e.is_leaf and not e.is_text]

    def children(self, ref: int) -> list[DOMElement]:
        return [e for e in self.elements if e.parent == ref]
