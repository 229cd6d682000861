"""``webagent demos ...``: look at, check and import demonstrations."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape

app = typer.Typer(help="Show, validate, import and replay demonstrations.", no_args_is_help=True)
console = Console(soft_wrap=True)  # long file names and reasons stay on one line (greppable)


def _fail(error: Exception | str) -> typer.Exit:
    # escaped: a file name such as "[b]x.json" is text, not console markup
    console.print(f"[red]error:[/red] {escape(str(error))}", highlight=False)
    return typer.Exit(1)


@app.command()
def show(directory: Path = typer.Argument(..., help="A folder of demos (.json / .json.gz): webagent demos, or raw "
                                                    "MiniWoB++ recordings (imported on the fly).")) -> None:
    """A readable summary of every demo: goal, actions, outcome."""
    from webagent.demos import DemoError
    from webagent.demos import show as show_demos

    try:
        blocks = show_demos(directory)
    except DemoError as error:
        raise _fail(error) from None
    for block in blocks:
        console.print(block, highlight=False, markup=False)
        console.print()


@app.command()
def validate(directory: Path = typer.Argument(..., help="A folder of demos: webagent demos, or raw MiniWoB++ "
                                                        "recordings (imported on the fly).")) -> None:
    """Load every demo; list the bad files with their reasons (exit 1 if any)."""
    from webagent.demos import DemoError, validate_dir

    try:
        report = validate_dir(directory)
    except DemoError as error:
        raise _fail(error) from None
    for line in report.lines():
        console.print(line, highlight=False, markup=False)
    if not report.ok:
        raise typer.Exit(1)


@app.command("import-miniwob")
def import_miniwob(
    src: Path = typer.Argument(..., help="Raw MiniWoB++ recordings: <task>/<task>_<id>.json(.gz) below this folder."),
    dst: Path = typer.Argument(..., help="Where to write webagent demos (same layout, .json.gz)."),
) -> None:
    """Turn raw MiniWoB++ recordings (mouse/keyboard events + DOM snapshots) into Click/Type demos.

    Bad files are listed with their reasons and the others imported; exits 1 when nothing was imported.
    Never overwrites a file, and refuses an output folder that is the input folder or inside it."""
    from webagent.demos import DemoError
    from webagent.demos import import_miniwob as run_import
    from webagent.demos.errors import display_path
    from webagent.demos.summary import import_lines

    try:
        report = run_import(src, dst)
    except DemoError as error:
        raise _fail(error) from None
    for line in import_lines(report, dst):
        console.print(line, highlight=False, markup=False)
    if not report.imported:
        found = f"all {report.files} files failed" if report.files else "no .json / .json.gz files found"
        raise _fail(f"nothing imported from {display_path(src)}: {found}")


@app.command()
def replay(
    path: Path = typer.Argument(..., help="A demo file (.json / .json.gz)."),
    url: str | None = typer.Option(None, help="Page to replay on (default: the demo's own task)."),
    success: str | None = typer.Option(None, help="JS expression that is true when the task is done."),
) -> None:
    """Re-execute a demo's actions on the same page state and report step by step where it diverges."""
    import asyncio

    from webagent.demos import DemoError
    from webagent.demos.replay import replay_file

    try:
        result = asyncio.run(replay_file(path, url=url, success=success))
    except DemoError as error:
        raise _fail(error) from None
    for line in result.lines():
        console.print(line, highlight=False, markup=False)
    if not result.reproduced:
        raise typer.Exit(1)


async def _stop_on_enter(recorder) -> None:  # noqa: ANN001 - a webagent.demos.recorder.Recorder
    import asyncio

    await asyncio.to_thread(input)
    recorder.stop()


def record(
    target: str = typer.Argument(..., help="A URL, or miniwob:TASK to record episodes of a MiniWoB++ task."),
    out: Path = typer.Option(..., "--out", help="Folder to write the demos into."),
    goal: str | None = typer.Option(None, help="What you are demonstrating (MiniWoB tasks bring their own)."),
    success: str | None = typer.Option(None, help="JS expression that ends the episode with success when true."),
    episodes: int = typer.Option(1, min=1, help="How many demos to record in a row."),
    seed: int | None = typer.Option(None, help="First seed (MiniWoB; later episodes use seed+1, ...)."),
    headless: bool = typer.Option(False, help="No window (for scripts that act as the user)."),
) -> None:
    """Open a browser, record your clicks and typing with the page observed before each, write demos."""
    import asyncio

    from webagent.demos.recorder import record as record_demos

    async def on_start(recorder, drawn_goal) -> None:  # noqa: ANN001
        console.print(f"[bold]goal:[/bold] {drawn_goal}")
        if not target.startswith("miniwob:") and success is None:
            console.print("do the task in the browser window, then press Enter here")
            asyncio.get_running_loop().create_task(_stop_on_enter(recorder))

    paths = asyncio.run(record_demos(target, out, goal=goal, success=success, episodes=episodes, seed=seed,
                                     headless=headless, on_start=on_start))
    for saved in paths:
        console.print(f"saved {saved}")
