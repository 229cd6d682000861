"""Workflow-guided exploration: the constraint language, lattice induction from demos, pi_w, the replay buffer."""

from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.constraints import (
    After, And, AnyField, ClickStep, Day, DoubleClickStep, Field, HoverStep, InGroup, Key, Like, Lit, Near, PressStep,
    SameCol, SameRow, Tag, Text, TypeStep, WorkflowStep,
)
from webagent.workflows.explore import ExploreStats, explore
from webagent.workflows.induction import InductionConfig, induce_lattice
from webagent.workflows.lattice import Edge, WorkflowLattice
from webagent.workflows.parse import ConstraintSyntaxError, parse_element_set, parse_step
from webagent.workflows.policy import WorkflowPolicy, WorkflowPolicyConfig
from webagent.workflows.render import render_workflows

__all__ = [
    "After", "And", "AnyField", "ClickStep", "ConstraintSyntaxError", "Day", "DoubleClickStep", "Edge", "ExploreStats",
    "Field", "HoverStep", "InductionConfig", "InGroup", "Key", "Like", "Lit", "Near", "PressStep", "ReplayBuffer", "SameCol",
    "SameRow", "Tag", "Text", "TypeStep", "WorkflowLattice", "WorkflowPolicy", "WorkflowPolicyConfig", "WorkflowStep",
    "explore", "induce_lattice", "parse_element_set", "parse_step", "render_workflows",
]
