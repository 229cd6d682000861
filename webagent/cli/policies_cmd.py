"""``webagent policies``: the policies ``webagent run`` can pick without ``--policy``, where each was found, and
what it declares. The search itself is ``webagent.runtime.selection``; this only shows it."""

from __future__ import annotations

import json

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

console = Console(soft_wrap=True)
SHOWN_SITES = 4  # a policy for a family of apps can declare a hundred pages: the table shows a few, --json all


def policies(
    as_json: bool = typer.Option(False, "--json", help="Print JSON: the folders searched and every manifest."),
    all_sites: bool = typer.Option(False, "--all-sites", help="List every site a manifest declares."),
) -> None:
    """List the installed policies: name, source, manifest file and the sites it declares.

    Without --policy, `webagent run` searches these folders in order; the first manifest of a name wins:

    1. ./policies in the current folder

    2. the folders in $WEBAGENT_POLICY_PATH (separated like PATH)

    3. the user folder: $XDG_DATA_HOME/webagent/policies, by default ~/.local/share/webagent/policies

    4. the policies packaged with webagent

    A later manifest of an earlier name is listed as shadowed and never used.

    The run takes the one policy whose manifest declares its page (a URL pattern) or site spec (site:NAME).

    None or several is an error that names the candidates; --policy FILE skips the search.
    """
    from webagent.runtime.selection import discover_policies, search_folders

    folders = search_folders()
    found = discover_policies()
    used = {candidate.name: candidate for candidate in reversed(found)}  # the first of each name
    if as_json:
        typer.echo(json.dumps({
            "folders": [{"source": f.source, "path": str(f.path), "exists": f.path.is_dir()} for f in folders],
            "policies": [{"name": c.name, "source": c.source, "path": str(c.path), "sites": list(c.sites),
                          "shadowed_by": None if used[c.name] is c else str(used[c.name].path)} for c in found],
        }, indent=2))
        return
    table = Table(title=f"{len(used)} policies ({len(found) - len(used)} shadowed)")
    for column in ("name", "source", "manifest", "sites"):
        table.add_column(column, overflow="fold")  # paths and URL patterns are read, not skimmed: never cut
    for c in found:
        name = escape(c.name) if used[c.name] is c else f"[dim]{escape(c.name)} (shadowed by {used[c.name].source})[/dim]"
        table.add_row(name, c.source, escape(str(c.path)), escape(_sites(c.sites, all_sites)))
    console.print(table)
    for folder in folders:
        state = "" if folder.path.is_dir() else " (not there)"
        console.print(f"searched {folder.source}: {escape(str(folder.path))}{state}", highlight=False)


def _sites(sites: tuple[str, ...], every: bool) -> str:
    if not sites:
        return "none declared"
    if every or len(sites) <= SHOWN_SITES:
        return "\n".join(sites)
    return "\n".join([*sites[:SHOWN_SITES], f"... {len(sites) - SHOWN_SITES} more (--all-sites)"])
