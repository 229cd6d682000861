"""An episode's step limit, read from the demos: the actions the longest demo takes, with headroom. No table of
task names: a user's own task gets the limit its demos show it needs.

A demo of a small goal understates a big one (one checkbox to tick where other goals ask for four), so a demo's
actions are scaled by how many more fields the task's largest goal has than the demo's goal."""

from __future__ import annotations

import math
from collections.abc import Sequence

from webagent.core.limits import DEFAULT_MAX_STEPS, MAX_STEPS_LIMIT
from webagent.workflows.lattice import WorkflowLattice

# A learner's episode may take a wrong step and recover, so it gets more room than the demo took; a limit much
# looser than that lets failing episodes wander and costs training time (benchmarks/results/step_limits.md).
HEADROOM = 1.5
EXTRA_STEPS = 1


def actions_needed(lattice: WorkflowLattice) -> int:
    """The demo's actions that did something: a step with a skip edge to the next vertex changed nothing on the
    page (a human's stray click on text), and an agent following the demo does without it."""
    return sum(1 for i, out in enumerate(lattice.edges)
               if not any(edge.step is None and edge.target == i + 1 for edge in out))


def demo_step_limit(lattices: Sequence[WorkflowLattice], most_fields: int | None = None) -> int:
    """HEADROOM x the actions the longest demo needs, plus EXTRA_STEPS; DEFAULT_MAX_STEPS without demos.
    ``most_fields``: the most fields a goal of the task has; a demo whose goal has fewer needs proportionally more
    actions for that goal."""
    if not lattices:
        return DEFAULT_MAX_STEPS

    def needed(lattice: WorkflowLattice) -> float:
        fields = len(lattice.goal.fields)
        scale = most_fields / fields if most_fields and fields and most_fields > fields else 1.0
        return actions_needed(lattice) * scale

    return max(1, min(MAX_STEPS_LIMIT, math.ceil(HEADROOM * max(needed(lattice) for lattice in lattices))
                      + EXTRA_STEPS))
