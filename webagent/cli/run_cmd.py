"""``webagent run GOAL``: drive a page with a trained policy (ONNX, no torch).

With no ``--url``/``--task`` it runs on the embedded default: our example webmail app (examples/webmail), served
locally, with the shipped policy policies/webmail.json; both come with webagent (a wheel carries them in
webagent/_shipped/), so the default run works from any folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from webagent.core.limits import MAX_SECONDS_LIMIT, MAX_STEPS_LIMIT

DEFAULT_GOAL = "Forward Bob's message to Alice"


def default_site() -> Path:
    """The embedded webmail app's site spec, from the shipped files (the repository's, or the wheel's copy)."""
    from webagent.runtime.selection import SHIPPED_ROOT

    return SHIPPED_ROOT / "examples" / "webmail" / "task.json"


def default_policy(task: str) -> Path:
    """<name>.json for a task: ``webmail`` for site:.../webmail/task.json, ``miniwob-NAME`` for miniwob:NAME.
    Looked up in the policy search order (``webagent policies`` lists it)."""
    from webagent.runtime.selection import policy_folders

    if task.startswith("miniwob:"):
        name = "miniwob-" + task.removeprefix("miniwob:")
    else:
        name = Path(task.removeprefix("site:")).parent.name
    folders = policy_folders()
    for folder in folders:
        if (folder / f"{name}.json").is_file():
            return folder / f"{name}.json"
    searched = ", ".join(map(str, folders)) or "no policy folder exists"
    raise typer.BadParameter(f"no policy given and no {name}.json found (searched: {searched}): pass --policy",
                             param_hint="--policy")


def choose_policy(url: str | None, task: str | None, site: str | None) -> Path:
    """The installed policy that declares the run's page or site spec (``webagent.runtime.selection``); for a
    spec or MiniWoB task whose policy declares nothing, policies/<its name>.json."""
    from webagent.runtime.selection import PolicySelectionError, select_policy
    from webagent.tasks.site import SITE_PREFIX, SiteSpec, split_site_ref

    spec = site or (task.removeprefix(SITE_PREFIX) if task and task.startswith(SITE_PREFIX) else None)
    if task is not None and spec is None:
        return default_policy(task)
    name = SiteSpec.read(split_site_ref(spec)[0]).name if spec is not None else None
    try:
        return select_policy(url=url, site=name)
    except PolicySelectionError as error:
        if spec is not None and "several" not in str(error):
            return default_policy(f"{SITE_PREFIX}{split_site_ref(spec)[0]}")
        raise typer.BadParameter(str(error), param_hint="--policy") from None


def run(
    goal: str | None = typer.Argument(None, help=f"What to do, e.g. {DEFAULT_GOAL!r} (MiniWoB tasks bring their own)."),
    policy: Path | None = typer.Option(None, help="Policy manifest (policies/NAME.json); default: the installed "
                                                  "policy whose manifest declares the page or site spec, found in "
                                                  "./policies, $WEBAGENT_POLICY_PATH, the user folder, then the "
                                                  "packaged ones (see `webagent policies`)."),
    url: str | None = typer.Option(None, help="Start page (any site); default: the embedded webmail app."),
    task: str | None = typer.Option(None, help="site:SPEC.json or miniwob:NAME instead of a URL."),
    site: str | None = typer.Option(None, help="A site spec (SPEC.json, or SPEC.json#PAGE for one page of a "
                                                "family): its set-up for the goal runs first, on --url or the "
                                                "spec's page, and its success predicate judges the run."),
    seed: int | None = typer.Option(None, help="Seed for a site/MiniWoB task (default: its unseeded page)."),
    headed: bool = typer.Option(False, help="Show the browser window."),
    trace: Path | None = typer.Option(None, help="Write a Playwright trace.zip here."),
    log: Path | None = typer.Option(None, help="Write a JSONL step log here."),
    screenshots: Path | None = typer.Option(None, help="Save a screenshot per step in this folder."),
    max_steps: int | None = typer.Option(None, min=1, max=MAX_STEPS_LIMIT, help="Step limit (default: the policy's)."),
    max_seconds: float | None = typer.Option(None, min=0.001, max=MAX_SECONDS_LIMIT,
                                             help="Wall-clock limit of the run in seconds (default: the policy's)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Print the intended action without acting."),
    allow_origin: list[str] = typer.Option([], help="Also allow navigating to this origin (repeatable)."),
    success: str | None = typer.Option(None, help="JS expression that is true once the goal is reached (--url)."),
    goal_check: bool = typer.Option(True, "--goal-check/--no-goal-check",
                                    help="Refuse goals unlike the policy's training goals (empty goals and control "
                                         "characters are refused either way)."),
    learned_stop: Optional[bool] = typer.Option(None, "--learned-stop/--no-learned-stop",
                                                help="End the run when the policy's stop head judges the goal "
                                                     "done (default: when the run has no success check)."),
) -> None:
    """Run a trained policy on a page and print each action and the outcome."""
    from webagent.browser import InvalidOriginError, parse_origin
    from webagent.core.errors import WebAgentError
    from webagent.runtime.cli import run_cli
    from webagent.core.text import show_controls

    if goal is not None and not goal.strip():
        raise typer.BadParameter("the goal is empty: say what to do, or leave it out for the default "
                                 f"{DEFAULT_GOAL!r}", param_hint="GOAL")
    for origin in allow_origin:  # "localhost:8765" would allow nothing and say nothing: refuse it here
        try:
            parse_origin(origin)
        except InvalidOriginError as error:
            raise typer.BadParameter(str(error), param_hint="--allow-origin") from None
    if site is not None and (task is not None or success is not None):
        raise typer.BadParameter("a site spec brings its own task and success check", param_hint="--site")
    if site is None and url is None and task is None:
        task = f"site:{default_site()}"
        goal = goal or DEFAULT_GOAL
    try:
        policy_path = policy or choose_policy(url, task, site)
        result = run_cli(goal, policy_path, url, task=task, headed=headed, trace=trace, log=log,
                         screenshots=screenshots, max_steps=max_steps, max_seconds=max_seconds, dry_run=dry_run,
                         allowed_origins=tuple(allow_origin) or None, success=success, seed=seed,
                         check_goal=goal_check, site=site, learned_stop=learned_stop)
    except WebAgentError as error:  # bad policy files, goals the policy cannot take...: a message, not a traceback
        typer.echo(f"error: {show_controls(error)}", err=True)  # it may quote the page or the goal: no escapes
        raise typer.Exit(2) from None
    if not result.success and not dry_run:
        raise typer.Exit(1)
