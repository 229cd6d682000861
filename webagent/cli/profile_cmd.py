"""``webagent profile POLICY --demos DIR [--task T --episodes N]``: (re)build the goal profile of an exported policy.

Training writes the profile itself (``goal_profile.json`` in the run folder, which ``webagent export`` and the
exported manifest carry). This command is for a policy exported without one, or to widen what it accepts: the
profile is built from the demos' goals and, with ``--task``, from the goals and first pages of that many training
episodes (train split, seeds from 0, as training draws them). It writes a new manifest (``--out``, default: the
manifest itself, after keeping the old one as NAME.json.bak); the model file is untouched.
"""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path
from typing import Optional

import typer


async def _task_examples(task: str, episodes: int) -> list:
    from webagent.tasks.env import AsyncWebEnv

    env = await AsyncWebEnv.create(task)
    try:
        out = []
        for seed in range(episodes):
            obs, info = await env.reset(seed=seed, options={"split": "train"})
            out.append((info["goal"], obs))
        return out
    finally:
        await env.close()


def profile(
    policy: Path = typer.Argument(..., help="An exported policy manifest (policies/NAME.json)."),
    demos: Optional[Path] = typer.Option(None, "--demos", help="The folder of demos the policy was trained on."),
    task: Optional[str] = typer.Option(None, "--task", help="Also draw training goals from this task "
                                       "(miniwob:NAME or site:SPEC.json)."),
    episodes: int = typer.Option(200, "--episodes", min=1, max=10000, help="Training goals to draw from --task."),
    out: Optional[Path] = typer.Option(None, "--out", help="Where to write the manifest (default: in place, "
                                       "keeping POLICY.bak)."),
) -> None:
    """Build the goal profile that lets a policy refuse goals unlike its training goals."""
    from webagent.core.errors import WebAgentError
    from webagent.demos.io import load_demo_dir
    from webagent.policies.goal_profile import build_profile
    from webagent.policies.manifest import load_manifest

    if demos is None and task is None:
        raise typer.BadParameter("give --demos, --task or both: the profile is made of their goals")
    try:
        manifest = load_manifest(policy)
        examples = []
        if demos is not None:
            loaded, errors = load_demo_dir(demos)
            for error in errors:
                typer.echo(f"skipped {error}", err=True)
            examples += [(d.goal, d.steps[0].observation) for d in loaded if d.steps]
        if task is not None:
            examples += asyncio.run(_task_examples(task, episodes))
    except WebAgentError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    if not examples:
        typer.echo("error: no goals found in the demos or the task", err=True)
        raise typer.Exit(2)
    built = build_profile(examples)
    target = out or policy
    backup = policy.with_name(policy.name + ".bak")
    if out is None and backup.exists():
        raise typer.BadParameter(f"{backup} exists (from an earlier run); move it away or pass --out",
                                 param_hint="--out")
    if out is not None and out.exists():
        raise typer.BadParameter(f"{out} exists; refusing to overwrite it", param_hint="--out")
    if out is None:
        shutil.copy2(policy, backup)
    manifest.model_copy(update={"goal_profile": built}).save(target)
    typer.echo(f"wrote {target}: {built.n_goals} goals, {len(built.templates)} phrasings, "
               f"{len(built.key_sets)} field sets, page fields {list(built.page_fields)}")
