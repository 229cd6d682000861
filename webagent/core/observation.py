"""What the agent sees at one step: the goal, the page's elements, where it is, when, and what it has done."""

from __future__ import annotations

from functools import cached_property

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.dom import DOMElement
from webagent.core.goal import Goal


class PastAction(BaseModel):
    """An action taken earlier in the episode, as a policy reads it: its kind (``Click.kind`` etc.) and the ref of
    the element it acted on. A page alone does not say what was done to reach it: an open editor looks the same
    before and after the text was typed, and a list with the new todo looks done before and after Enter."""

    model_config = ConfigDict(frozen=True)

    kind: str
    ref: int


class Observation(BaseModel):
    model_config = ConfigDict(frozen=True)

    goal: Goal
    elements: tuple[DOMElement, ...] = ()
    url: str = ""
    step: int = Field(default=0, ge=0)
    history: tuple[PastAction, ...] = Field(default=(), description="the episode's actions so far, oldest first")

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

    @cached_property
    def document_order(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(order, subtree_end): indices into ``elements`` in document pre-order (children in list order under
        their parent, an element whose parent is absent is a root), and for each element the pre-order position
        just past its subtree, so element j is in i's subtree iff pos[i] <= pos[j] < subtree_end[i]. Snapshots
        already list elements in this order; hand-built ones need not. Elements on a parent cycle are
        unreachable from any root and left out of ``order`` (their subtree_end is -1)."""
        children: dict[int | None, list[int]] = {}
        for i, e in enumerate(self.elements):
            children.setdefault(e.parent if e.parent in self.by_ref else None, []).append(i)
        order: list[int] = []
        end = [-1] * len(self.elements)
        stack: list[tuple[int, bool]] = [(i, False) for i in reversed(children.get(None, []))]
        while stack:
            i, finished = stack.pop()
            if finished:
                end[i] = len(order)
                continue
            order.append(i)
            stack.append((i, True))
            stack.extend((c, False) for c in reversed(children.get(self.elements[i].ref, [])))
        return tuple(order), tuple(end)

    def descendants(self, ref: int) -> list[DOMElement]:
        """The elements below ``ref`` (its whole subtree, itself excluded), in document order, so the last one a
        point lies in is the innermost. Empty when ``ref`` is not an element or sits on a parent cycle."""
        if ref not in self.by_ref:
            return []
        index = max(i for i, e in enumerate(self.elements) if e.ref == ref)  # the element by_ref holds
        order, end = self.document_order
        if end[index] < 0:
            return []
        # pre-order lists a subtree contiguously: the element, then everything below it up to its subtree_end
        return [self.elements[i] for i in order[order.index(index) + 1 : end[index]]]

    def target_under(self, ref: int, x: float, y: float) -> DOMElement | None:
        """The innermost non-text leaf below ``ref`` whose box holds the page point (x, y): what a mouse event there
        lands on when ``ref`` is a container. None when no such leaf holds the point."""
        under = [e for e in self.descendants(ref) if e.is_leaf and not e.is_text and e.contains(x, y)]
        return under[-1] if under else None  # document order: the last is the innermost
