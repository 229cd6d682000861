"""``webagent export RUN_OR_CHECKPOINT --name NAME``: a trained pi_n -> models/NAME.onnx + policies/NAME.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

# Files a training run folder holds, in order of preference (the checkpoint with the best validation first).
RUN_POLICY_FILES = ("best.pt", "policy.pt")


def _policy_file(source: Path) -> Path:
    if source.is_file():
        return source
    for name in RUN_POLICY_FILES:
        if (source / name).is_file():
            return source / name
    raise typer.BadParameter(f"{source}: neither a policy checkpoint nor a run folder with {' or '.join(RUN_POLICY_FILES)}")


def _run_summary(source: Path) -> dict[str, Any]:
    summary = (source if source.is_dir() else source.parent) / "summary.json"
    try:
        return json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}


def export(
    source: Path = typer.Argument(..., help="A training run folder (uses best.pt, else policy.pt) or a checkpoint."),
    name: str = typer.Option(..., "--name", help="Policy name: writes MODELS/NAME.onnx and POLICIES/NAME.json."),
    models_dir: Path = typer.Option(Path("models"), "--models-dir"),
    policies_dir: Path = typer.Option(Path("policies"), "--policies-dir"),
    goal_kind: Optional[str] = typer.Option(None, "--goal-kind", help="structured or language (default: structured)."),
    max_steps: int = typer.Option(10, "--max-steps", help="Action limit per run stored in the manifest."),
    allow_origin: list[str] = typer.Option([], "--allow-origin", help="Origins a run may visit besides its start page's."),
) -> None:
    """Export a trained DOMnet to ONNX (checked against torch) with its policy manifest."""
    from webagent.core.errors import WebAgentError
    from webagent.export import export_policy
    from webagent.policies.manifest import ActionLimits
    from webagent.policies.neural_policy import NeuralPolicy

    if goal_kind not in (None, "structured", "language"):
        raise typer.BadParameter(f"--goal-kind {goal_kind!r}: use structured or language")
    checkpoint = _policy_file(source)
    summary = _run_summary(source)
    try:
        policy = NeuralPolicy.load(checkpoint, greedy=True)
        manifest = export_policy(
            policy, name, models_dir=models_dir, policies_dir=policies_dir, goal_kind=goal_kind,  # type: ignore[arg-type]
            provenance={"checkpoint": str(checkpoint.resolve()), **{k: v for k, v in summary.items() if k != "metrics"}},
            metrics=summary.get("metrics", {}), limits=ActionLimits(max_steps=max_steps, allowed_origins=tuple(allow_origin)),
        )
    except WebAgentError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(1) from error
    typer.echo(f"wrote {manifest} and {models_dir / (name + '.onnx')}")
