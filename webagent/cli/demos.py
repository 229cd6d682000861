"""``webagent demos ...``: look at, check and import demonstrations."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

app = typer.Typer(help="Show, validate, import and replay demonstrations.", no_args_is_help=True)
console = Console()


@app.command()
def show(directory: Path = typer.Argument(..., help="A folder of demos (.json / .json.gz).")) -> None:
    """A readable summary of every demo: goal, actions, outcome."""
    from webagent.demos import show as show_demos

    for block in show_demos(directory):
        console.print(block, highlight=False)
        console.print()


@app.command()
def validate(directory: Path = typer.Argument(..., help="A folder of demos.")) -> None:
    """Load every demo; list the bad files with their reasons (exit 1 if any)."""
    from webagent.demos import validate_dir

    report = validate_dir(directory)
    for line in report.lines():
        console.print(line, highlight=False)
    if not report.ok:
        raise typer.Exit(1)


@app.command("import-miniwob")
def import_miniwob(
    src: Path = typer.Argument(..., help="Raw MiniWoB++ recordings: <task>/<task>_<id>.json(.gz) below this folder."),
    dst: Path = typer.Argument(..., help="Where to write webagent demos (same layout, .json.gz)."),
) -> None:
    """Turn raw MiniWoB++ recordings (mouse/keyboard events + DOM snapshots) into Click/Type demos."""
    from webagent.demos import import_miniwob as run_import

    report = run_import(src, dst)
    console.print(f"imported {len(report.imported)} of {report.files} files into {dst}")
    for error in report.errors:
        console.print(f"  ERROR {error}", highlight=False)
