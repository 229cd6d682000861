"""``webagent sites ...``: fetch the files of sites we do not ship, look at a spec, probe which pages work."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

app = typer.Typer(help="Site specs: fetch their files, show them, probe their pages.", no_args_is_help=True)
console = Console(soft_wrap=True)


def _fail(error: Exception | str) -> typer.Exit:
    console.print(f"[red]error:[/red] {escape(str(error))}", highlight=False)
    return typer.Exit(1)


@app.command()
def fetch(specs: list[Path] = typer.Argument(..., help="Site specs (JSON) whose `source` to fetch.")) -> None:
    """Fetch and unpack each spec's source into the cache, once (a spec without a source has nothing to fetch)."""
    from webagent.core.errors import WebAgentError
    from webagent.tasks.provision import provision
    from webagent.tasks.site import SiteSpec

    failed = False
    for path in specs:
        try:
            spec = SiteSpec.read(path)
            if spec.source is None:
                console.print(f"{escape(str(path))}: no source, its files come with the spec", highlight=False)
                continue
            folder, fetched = provision(spec)
        except WebAgentError as error:
            console.print(f"[red]error:[/red] {escape(str(error))}", highlight=False)
            failed = True
            continue
        state = "fetched into" if fetched else "already in"
        console.print(f"{escape(spec.name)} ({escape(spec.source.npm)}): {state} {escape(str(folder))}", highlight=False)
    if failed:
        raise typer.Exit(1)


@app.command()
def show(spec_path: Path = typer.Argument(..., help="A site spec (JSON)."),
         as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Where the spec's files are, its pages and its goal kinds."""
    from webagent.tasks.provision import provisioned
    from webagent.tasks.site import SiteNotProvisionedError, SiteSpec, SiteSpecError

    try:
        written = SiteSpec.read(spec_path)
        try:
            spec = SiteSpec.load(spec_path)
        except SiteNotProvisionedError:
            spec = None
    except SiteSpecError as error:
        raise _fail(error) from None
    folder = provisioned(written) if written.source is not None else None
    info = {
        "name": written.name,
        "source": written.source.npm if written.source is not None else None,
        "fetched": None if written.source is None else folder is not None,
        "root": str(spec.root) if spec is not None else None,
        "pages": dict(spec.pages) if spec is not None and isinstance(spec.pages, dict) else None,
        "excluded_pages": written.excluded_pages or None,
        "goal_kinds": list(written.goals.kinds) if written.goals is not None else None,
    }
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return
    for key, value in info.items():
        if key == "excluded_pages" and value:
            shown = "; ".join(f"{name} ({why})" for name, why in value.items())
        else:
            shown = ", ".join(value) if isinstance(value, dict | list) else value
        console.print(f"{key}: {escape(str(shown))}", highlight=False)


@app.command()
def probe(
    spec_path: Path = typer.Argument(..., help="A site spec (JSON) with pages."),
    pages: str | None = typer.Option(None, help="Comma-separated page names (default: all of the spec's)."),
    seeds: int = typer.Option(2, min=1, help="Episodes set up on each page."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Set up a few seeded episodes on each page; list the pages where it worked and why the others did not."""
    import asyncio

    from webagent.core.errors import WebAgentError
    from webagent.tasks.site_probe import probe_pages

    wanted = [p.strip() for p in pages.split(",") if p.strip()] if pages else None
    try:
        results = asyncio.run(probe_pages(str(spec_path), wanted, seeds))
    except WebAgentError as error:
        raise _fail(error) from None
    if as_json:
        typer.echo(json.dumps([r.__dict__ for r in results], indent=2))
    else:
        table = Table(title=f"{spec_path}: {sum(r.ok for r in results)} of {len(results)} pages work")
        for column in ("page", "ok", "set-up ms", "reason"):
            table.add_column(column)
        for r in results:
            ms = f"{max(r.reset_ms):.0f}" if r.reset_ms else ""
            table.add_row(escape(r.page), "yes" if r.ok else "[red]no[/red]", ms, escape(r.reason))
        console.print(table)
    if not all(r.ok for r in results):
        raise typer.Exit(1)


@app.command()
def schema() -> None:
    """The JSON Schema of a site spec."""
    from webagent.tasks.site import SiteSpec

    typer.echo(json.dumps(SiteSpec.model_json_schema(), indent=2))
