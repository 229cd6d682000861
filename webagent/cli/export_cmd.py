"""``webagent export RUN_OR_CHECKPOINT --name NAME``: a trained pi_n -> models/NAME.onnx + policies/NAME.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

from webagent.core.limits import DEFAULT_MAX_STEPS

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
        data = json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # a run's own file: unreadable means absent, not fatal
        return {}
    return data if isinstance(data, dict) else {}


def _goal_profile(source: Path) -> Any:
    """The run's goal profile (written at the end of training), or None for a run that has none."""
    from webagent.policies.goal_profile import GOAL_PROFILE_FILE, GoalProfile

    path = (source if source.is_dir() else source.parent) / GOAL_PROFILE_FILE
    if not path.is_file():
        typer.echo(f"note: {path} not found; the policy will accept any non-empty goal", err=True)
        return None
    return GoalProfile.model_validate_json(path.read_text(encoding="utf-8"))


def export(
    source: Path = typer.Argument(..., help="A training run folder (uses best.pt, else policy.pt) or a checkpoint."),
    name: str = typer.Option(..., "--name", help="Policy name: writes MODELS/NAME.onnx and POLICIES/NAME.json."),
    models_dir: Path = typer.Option(Path("models"), "--models-dir"),
    policies_dir: Path = typer.Option(Path("policies"), "--policies-dir"),
    goal_kind: Optional[str] = typer.Option(None, "--goal-kind", help="structured or language (default: what the "
                                            "run trained for, else structured)."),
    max_steps: int = typer.Option(DEFAULT_MAX_STEPS, "--max-steps", help="Action limit per run stored in the manifest."),
    max_seconds: float = typer.Option(120.0, "--max-seconds", help="Wall-clock limit per run stored in the "
                                                                    "manifest."),
    allow_origin: list[str] = typer.Option([], "--allow-origin", help="Origins a run may visit besides its start page's."),
    site: list[str] = typer.Option([], "--site", help="What the policy is for, so `webagent run` picks it: a URL "
                                   "pattern (* within a segment, ** across) or site:NAME (repeatable; default: "
                                   "the run's site spec and its pages on local ports)."),
) -> None:
    """Export a trained DOMnet to ONNX (checked against torch, on the run's replayed pages too) with its policy
    manifest."""
    from pydantic import ValidationError

    from webagent.core.errors import WebAgentError
    from webagent.export import export_policy
    from webagent.policies.manifest import ActionLimits
    from webagent.policies.neural_policy import NeuralPolicy
    from webagent.runtime.selection import declared_sites
    from webagent.training.checkpoint import checkpoint_observations

    if goal_kind not in (None, "structured", "language"):
        raise typer.BadParameter(f"--goal-kind {goal_kind!r}: use structured or language")
    try:
        limits = ActionLimits(max_steps=max_steps, max_seconds=max_seconds, allowed_origins=tuple(allow_origin))
    except ValidationError as error:  # the bounds a manifest may hold (the runtime refuses others on load)
        raise typer.BadParameter("; ".join(f"--{str(e['loc'][0]).replace('_', '-')}: {e['msg']}"
                                           for e in error.errors())) from None
    checkpoint = _policy_file(source)
    summary = _run_summary(source)
    config = summary.get("config")
    run_dir = source if source.is_dir() else source.parent
    try:
        policy = NeuralPolicy.load(checkpoint, greedy=True)
        if goal_kind is None and policy.featurizer.config.goal_view == "language":
            goal_kind = "language"  # what the run trained DOMnet for: a structured export would lack the span head
        manifest = export_policy(
            policy, name, models_dir=models_dir, policies_dir=policies_dir, goal_kind=goal_kind,  # type: ignore[arg-type]
            provenance={"checkpoint": str(checkpoint.resolve()), **{k: v for k, v in summary.items() if k != "metrics"}},
            metrics=summary.get("metrics", {}), observations=checkpoint_observations(run_dir), limits=limits,
            goal_profile=_goal_profile(source),
            sites=site or declared_sites(str(config.get("task", ""))) if isinstance(config, dict) else site,
        )
    except WebAgentError as error:
        typer.echo(f"error: {error} (nothing was written; {checkpoint} is unchanged)", err=True)
        raise typer.Exit(1) from error
    typer.echo(f"wrote {manifest} and {models_dir / (name + '.onnx')}")
