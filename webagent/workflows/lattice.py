"""The workflow lattice of one demonstration (paper section 3) and the DOM diff its shortcut edges rely on.

Vertex ``i`` is "about to perform demonstrated action ``i``" (vertex ``n_steps`` = done). Every edge leaving a
vertex is one choice of the workflow policy: a workflow step leading to the next vertex, a shortcut step that
does the work of several demonstrated actions at once (``i -> j``, ``j <= i + 5``), a skip (no action), or a
step repeated until the page shows a goal field (``until``: the demo clicked Prev until the picker showed the
goal's month, and another goal needs another count of clicks, none included), or a step taken once on each
element it selects (``each``: the demo clicked every shade of the goal's colour, and another goal has another
number of them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from webagent.core.dom import DOMElement
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.workflows.constraints import WorkflowStep
from webagent.workflows.strings import Field

EdgeKind = Literal["step", "shortcut", "skip", "until", "each"]


@dataclass(frozen=True)
class Edge:
    """``step`` None means skip: the cursor moves to ``target`` without acting. ``until`` (kind "until"): the step
    is taken while the page does not show goal field ``until`` (``Scene.shows``), then the cursor moves on. Kind
    "each": the step acts once on each element it selects, then the cursor moves on."""

    target: int
    step: WorkflowStep | None
    init_logit: float
    kind: EdgeKind
    until: str | None = None

    @property
    def is_skip(self) -> bool:
        return self.step is None

    def __str__(self) -> str:
        if self.step is None:
            return "Skip"
        if self.kind == "each":
            return f"{self.step} for each"
        return f"{self.step} until Shows({Field(self.until)})" if self.until is not None else str(self.step)


@dataclass(frozen=True)
class WorkflowLattice:
    """``edges[i]`` are the edges leaving vertex ``i``; ``len(edges) == n_steps``."""

    goal: Goal
    task: str | None
    source: str | None
    n_steps: int
    edges: tuple[tuple[Edge, ...], ...]

    @property
    def n_edges(self) -> int:
        return sum(len(out) for out in self.edges)


def _diff_key(element: DOMElement, text_rank: dict[int | None, int]) -> object:
    """Elements keep their ref across snapshots, but text pseudo-elements are numbered afresh in every snapshot
    (refs -3, then -19, then -31 for the same line): they are matched by (parent, order under the parent)."""
    if not element.is_text:
        return element.ref
    rank = text_rank.get(element.parent, 0)
    text_rank[element.parent] = rank + 1
    return ("t", element.parent, rank)


def element_signature(obs: Observation, with_tampered: bool) -> dict[object, tuple[int, tuple[object, ...]]]:
    """What counts as a change: text, value/checked, size, classes, tag, colours (and tampered); not position/focus.
    Keyed by ``_diff_key``; values are (ref, signature)."""
    out: dict[object, tuple[int, tuple[object, ...]]] = {}
    text_rank: dict[int | None, int] = {}
    for e in obs.elements:
        sig: tuple[object, ...] = (e.tag, e.text, e.value, e.checked, e.width, e.height, e.classes, e.fg_color, e.bg_color)
        out[_diff_key(e, text_rank)] = (e.ref, sig + (e.tampered,) if with_tampered else sig)
    return out


def dom_diff(before: Observation, after: Observation, with_tampered: bool = True) -> list[int]:
    """Refs of elements that appeared, disappeared or changed between two states, in ``before``-then-new order
    (a changed text pseudo-element is named by its ref in ``before``)."""
    a = element_signature(before, with_tampered)
    b = element_signature(after, with_tampered)
    changed = [ref for key, (ref, sig) in a.items() if key not in b or b[key][1] != sig]
    changed += [ref for key, (ref, _) in b.items() if key not in a]
    return changed
