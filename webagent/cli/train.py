"""``webagent train`` and ``webagent eval``: learn a policy from a folder of demos, and measure one."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

console = Console()

MODES = ("wge", "bc_rl", "workflow_only")


def _slug(task: str) -> str:
    """A file-name-safe name for a task spec (``miniwob:login-user`` -> ``login-user``)."""
    name = task.removeprefix("miniwob:").removeprefix("site:")
    name = Path(name).stem if name.endswith(".json") else name
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "policy"


def train_command(
    demos: Optional[Path] = typer.Option(None, "--demos", help="Folder of demos: webagent demos, or raw MiniWoB++ "
                                                               "recordings (imported on the fly)."),
    task: Optional[str] = typer.Option(None, "--task", help="miniwob:NAME, site:path/task.json or a URL "
                                                           "(default: the task the demos were recorded on)."),
    demos_limit: int = typer.Option(10, "--demos-limit", help="Use at most this many successful demos (sorted by name)."),
    minutes: Optional[float] = typer.Option(10.0, "--minutes", help="Training wall-clock budget."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Training episode budget."),
    workers: int = typer.Option(4, "--workers", help="Parallel browser pages."),
    seed: int = typer.Option(0, "--seed"),
    mode: str = typer.Option("wge", "--mode", help="wge | bc_rl | workflow_only"),
    out: Optional[Path] = typer.Option(None, "--out", help="Run folder (default: runs/<task>-<mode>)."),
    resume: bool = typer.Option(False, "--resume", help="Continue from the run folder's last checkpoint."),
    test_episodes: int = typer.Option(200, "--test-episodes", help="Final test episodes (test-mode seeds)."),
    name: Optional[str] = typer.Option(None, "--name", help="Exported policy name (default: the task's name)."),
    neural_goal: str = typer.Option("as_given", "--neural-goal",
                                    help="as_given | language: DOMnet learns from the utterance alone (pi_w still "
                                         "uses fields); the policy then takes goals in words"),
) -> None:
    """Train a policy from demonstrations with workflow-guided exploration (or a baseline)."""
    from webagent.core.errors import WebAgentError
    from webagent.training.demo_source import select_demos
    from webagent.training.wge import TrainConfig, train

    if mode not in MODES:
        raise typer.BadParameter(f"--mode must be one of {', '.join(MODES)}, not {mode!r}")
    if demos is None:
        raise typer.BadParameter("--demos DIR is required: every mode learns from demonstrations")
    try:
        selection = select_demos(demos, demos_limit)
        spec = task or selection.task
        if spec is None:
            raise typer.BadParameter("the demos do not name their task: pass --task")
        for line in selection.skipped:
            console.print(f"  skipped {line}", highlight=False)
        console.print(f"training {mode} on {spec} from {len(selection.demos)} demos", highlight=False)
        config = TrainConfig(task=spec, mode=mode, seed=seed, pages=workers, max_minutes=minutes,  # type: ignore[arg-type]
                             max_episodes=episodes, test_episodes=test_episodes,
                             neural_goal=neural_goal)  # type: ignore[arg-type]
        run_dir = out or Path("runs") / f"{_slug(spec)}-{mode}"
        result = train(config, selection.demos, run_dir, resume=resume, export_name=name or _slug(spec),
                       provenance={"demos": selection.files})
    except WebAgentError as error:
        console.print(f"[red]error:[/red] {error}", highlight=False)
        raise typer.Exit(1) from None
    console.print(f"run folder: {result.out_dir} (metrics.jsonl, curve.png, policy.pt)", highlight=False)
    if result.test is not None:
        console.print(str(result.test), highlight=False)
    if result.exported is not None:
        console.print(f"exported policy: {result.exported}", highlight=False)


def eval_command(
    policy: Path = typer.Argument(..., help="A trained network (policy.pt / best.pt) or a run folder."),
    task: Optional[str] = typer.Option(None, "--task", help="Task spec (default: the run folder's task)."),
    episodes: int = typer.Option(500, "--episodes"),
    seed0: int = typer.Option(2_000_000, "--seed0", help="First seed (test-mode seeds)."),
    workers: int = typer.Option(4, "--workers"),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Success rate (with a 95% interval) of a trained policy on fresh test-mode episodes."""
    from webagent.core.errors import WebAgentError
    from webagent.policies.neural_policy import NeuralPolicy
    from webagent.training.evaluate import evaluate

    weights = policy / "policy.pt" if policy.is_dir() else policy
    if task is None and policy.is_dir() and (policy / "summary.json").exists():
        task = json.loads((policy / "summary.json").read_text())["config"]["task"]
    if task is None:
        raise typer.BadParameter("pass --task (only a run folder knows its task)")
    try:
        result = evaluate(NeuralPolicy.load(weights, greedy=True), task, episodes, seed0, pages=workers)
    except WebAgentError as error:
        console.print(f"[red]error:[/red] {error}", highlight=False)
        raise typer.Exit(1) from None
    typer.echo(result.model_dump_json() if as_json else str(result))
