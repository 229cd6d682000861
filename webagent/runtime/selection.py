"""Which installed policy a run uses when none is named: the one whose manifest declares the page.

A manifest's ``sites`` lists what it was trained for: URL patterns (``*`` matches within one path segment or
host part, ``**`` across segments: ``http://127.0.0.1:*/examples/*/index.html``) and site spec names
(``site:todomvc``, matched against the spec a run opens). Policies are looked up in ``./policies``, in the folders
of ``WEBAGENT_POLICY_PATH`` (``os.pathsep``-separated) and in the policies shipped with webagent. Exactly one
match is used; several or none is an error that names the candidates, so a run never guesses between policies.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from webagent.core.errors import WebAgentError

SHIPPED_POLICIES = Path(__file__).resolve().parents[2] / "policies"
POLICY_PATH_ENV = "WEBAGENT_POLICY_PATH"
SITE_PREFIX = "site:"


class PolicySelectionError(WebAgentError, ValueError):
    """No installed policy declares the page, or several do."""


@dataclass(frozen=True)
class Candidate:
    path: Path
    name: str
    sites: tuple[str, ...]


def policy_folders() -> list[Path]:
    extra = [Path(p) for p in os.environ.get(POLICY_PATH_ENV, "").split(os.pathsep) if p]
    folders = [Path.cwd() / "policies", *extra, SHIPPED_POLICIES]
    unique: list[Path] = []
    for folder in folders:
        if folder.is_dir() and folder.resolve() not in [u.resolve() for u in unique]:
            unique.append(folder)
    return unique


def installed_policies(folders: list[Path] | None = None) -> list[Candidate]:
    """Every readable manifest in the folders (the first of equal names wins). Only ``name`` and ``sites`` are
    read here; the chosen one is validated in full when it is loaded."""
    found: dict[str, Candidate] = {}
    for folder in policy_folders() if folders is None else folders:
        for path in sorted(folder.glob("*.json")):
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if not isinstance(data, dict) or data.get("format") != "webagent.policy":
                continue
            name = str(data.get("name") or path.stem)
            sites = tuple(str(s) for s in data.get("sites") or () if isinstance(s, str))
            found.setdefault(name, Candidate(path, name, sites))
    return list(found.values())


@lru_cache(maxsize=256)
def _pattern(pattern: str) -> re.Pattern[str]:
    parts = re.split(r"(\*\*|\*)", pattern)
    regex = "".join(".*" if p == "**" else "[^/:?#]*" if p == "*" else re.escape(p) for p in parts)
    return re.compile(regex + r"(?:[?#].*)?\Z")


def declares(candidate: Candidate, url: str | None = None, site: str | None = None) -> bool:
    """Whether the manifest declares ``url`` (query and fragment aside) or the site spec named ``site``."""
    for entry in candidate.sites:
        if entry.startswith(SITE_PREFIX):
            if site is not None and entry.removeprefix(SITE_PREFIX) == site:
                return True
        elif url is not None and _pattern(entry).match(url):
            return True
    return False


def select_policy(url: str | None = None, site: str | None = None,
                  candidates: list[Candidate] | None = None) -> Path:
    """The manifest of the one installed policy that declares ``url`` or ``site``; PolicySelectionError otherwise."""
    candidates = installed_policies() if candidates is None else candidates
    matches = [c for c in candidates if declares(c, url, site)]
    if len(matches) == 1:
        return matches[0].path
    what = " and ".join(x for x in (f"site {site!r}" if site else "", url or "") if x) or "this run"
    if matches:
        names = ", ".join(f"{c.name} ({c.path})" for c in matches)
        raise PolicySelectionError(f"several policies declare {what}: {names}; pick one with --policy")
    listed = "; ".join(f"{c.name}: {', '.join(c.sites) or 'no sites declared'}" for c in candidates) or "none"
    raise PolicySelectionError(f"no installed policy declares {what} (installed: {listed}); pass --policy")


LOCAL_ORIGINS = ("http://127.0.0.1:*", "http://localhost:*")  # where `webagent sites` and a user's server serve


def declared_sites(task: str) -> tuple[str, ...]:
    """What a policy trained on ``task`` declares: for a site spec, its name and its pages (all of a family's,
    served on any local port); nothing for other tasks."""
    from webagent.tasks.site import SITE_PREFIX as TASK_SITE_PREFIX
    from webagent.tasks.site import PageGlob, SiteSpec, split_site_ref

    if not task.startswith(TASK_SITE_PREFIX):
        return ()
    path, _ = split_site_ref(task.removeprefix(TASK_SITE_PREFIX))
    spec = SiteSpec.read(path)
    if isinstance(spec.pages, PageGlob):
        pages = [spec.pages.glob]
    elif isinstance(spec.pages, dict):
        pages = sorted(spec.pages.values())
    else:
        pages = [spec.url]
    return (f"{SITE_PREFIX}{spec.name}", *(f"{origin}/{page}" for page in pages for origin in LOCAL_ORIGINS))
