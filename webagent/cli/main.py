"""``webagent``: the command-line entry point. Commands import their layers lazily so ``--help`` is instant
and ``webagent run`` never pulls in torch."""

from __future__ import annotations

import asyncio
import json

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(
    name="webagent",
    help="Web agents that learn from a handful of demonstrations (Workflow-Guided Exploration).",
    no_args_is_help=True,
    add_completion=False,
)
console = Console()

from webagent.cli import demos as _demos  # noqa: E402 - sub-commands register after the app exists

app.add_typer(_demos.app, name="demos")

from webagent.cli import export_cmd as _export_cmd  # noqa: E402

app.command("export")(_export_cmd.export)

from webagent.cli import profile_cmd as _profile_cmd  # noqa: E402

app.command("profile")(_profile_cmd.profile)

from webagent.cli import train as _train  # noqa: E402

app.command("train")(_train.train_command)
app.command("eval")(_train.eval_command)
app.command()(_demos.record)

from webagent.cli import run_cmd as _run_cmd  # noqa: E402

app.command("run")(_run_cmd.run)

from webagent.cli import policies_cmd as _policies_cmd  # noqa: E402

app.command("policies")(_policies_cmd.policies)

from webagent.cli import sites_cmd as _sites_cmd  # noqa: E402

app.add_typer(_sites_cmd.app, name="sites")

from webagent.cli import workflows_cmd as _workflows_cmd  # noqa: E402

app.command("workflows")(_workflows_cmd.workflows)


@app.command()
def tasks(as_json: bool = typer.Option(False, "--json", help="Print a JSON list instead of a table.")) -> None:
    """List the MiniWoB++ tasks available (from the installed ``miniwob`` package)."""
    from webagent.tasks import list_miniwob_tasks

    names = list_miniwob_tasks()
    if as_json:
        typer.echo(json.dumps(names))
        return
    table = Table(title=f"{len(names)} MiniWoB++ tasks (use as miniwob:NAME)")
    table.add_column("task")
    for name in names:
        table.add_row(name)
    console.print(table)


@app.command()
def doctor() -> None:
    """Check the set-up: is a browser found, which versions, can a page open, are MiniWoB pages there?"""
    from webagent.browser.doctor import diagnose

    report = asyncio.run(diagnose())
    table = Table(title="webagent doctor", show_header=False)
    for key, value in report.model_dump().items():
        table.add_row(key, str(value))
    console.print(table)
    if not report.ok:
        raise typer.Exit(1)


if __name__ == "__main__":
    app()
