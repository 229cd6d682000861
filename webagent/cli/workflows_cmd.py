"""``webagent workflows DIR``: the workflow lattices induced from a folder of demos, in the paper's notation."""

from __future__ import annotations

from pathlib import Path

import typer


def workflows(
    directory: Path = typer.Argument(..., help="A folder of demos (webagent demos or raw MiniWoB++ recordings)."),
    limit: int = typer.Option(10, min=1, help="Use the first N successful demos (sorted by file name)."),
    scores: Path | None = typer.Option(None, help="Learned pi_w scores (a training run's workflow_scores.json)."),
    top: int = typer.Option(3, min=1, help="Edges shown per lattice vertex."),
) -> None:
    """Print, per demo, its lattice and the currently best workflow (as in the paper's appendix B)."""
    from webagent.training.demo_source import select_demos
    from webagent.workflows import WorkflowPolicy, induce_lattice, render_workflows

    selection = select_demos(directory, limit)
    policy = WorkflowPolicy([induce_lattice(demo) for demo in selection.demos])
    if scores is not None:
        policy.load_scores(scores)
    typer.echo(render_workflows(policy, top))
    for skipped in selection.skipped:
        typer.echo(f"skipped {skipped}", err=True)
