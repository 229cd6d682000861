"""Readable workflows: per demo, the lattice and the currently most probable workflow in the paper's notation."""

from __future__ import annotations

from typing import get_args

import numpy as np

from webagent.workflows.lattice import EdgeKind
from webagent.workflows.policy import WorkflowPolicy


def best_workflow(policy: WorkflowPolicy, demo: int) -> list[str]:
    """Follow the most probable edge from vertex 0 to the end (skips shown as 'Skip')."""
    lattice, out, vertex = policy.lattices[demo], [], 0
    while vertex < lattice.n_steps:
        k = int(np.argmax(policy.probabilities(demo, vertex)))
        edge = lattice.edges[vertex][k]
        out.append(str(edge) if edge.target == vertex + 1 else f"{edge}  [-> {edge.target}]")
        vertex = edge.target
    return out


def render_lattice(policy: WorkflowPolicy, demo: int, top: int = 3) -> list[str]:
    lattice, lines = policy.lattices[demo], []
    for vertex, edges in enumerate(lattice.edges):
        probs = policy.probabilities(demo, vertex)
        kinds = {kind: sum(e.kind == kind for e in edges) for kind in get_args(EdgeKind)}
        lines.append(f"  vertex {vertex}: {len(edges)} edges ({', '.join(f'{v} {k}' for k, v in kinds.items() if v)})")
        for k in np.argsort(-probs, kind="stable")[:top]:
            lines.append(f"    {probs[k]:.3f}  {edges[k]}  -> {edges[k].target}")
    return lines


def render_workflows(policy: WorkflowPolicy, top: int = 3) -> str:
    """Text for ``webagent workflows DIR``: each demo's goal, best workflow, and top edges per vertex."""
    blocks = []
    for d, lattice in enumerate(policy.lattices):
        fields = ", ".join(f"{k}: {v}" for k, v in lattice.goal.fields.items())
        head = [f"demo {d}: {lattice.source or lattice.task or ''}", f"  {lattice.goal.utterance or ''}"]
        if fields:
            head.append(f"  {{{fields}}}")
        body = ["  best workflow:"] + [f"    {s}" for s in best_workflow(policy, d)] + ["  lattice:"]
        blocks.append("\n".join(head + body + render_lattice(policy, d, top)))
    return "\n\n".join(blocks)
