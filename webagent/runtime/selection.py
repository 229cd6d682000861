"""Which installed policy a run uses when none is named: the one whose manifest declares the page.

A manifest's ``sites`` lists what it was trained for: URL patterns (``*`` matches within one path segment or
host part, ``**`` across segments: ``http://127.0.0.1:*/examples/*/index.html``) and site spec names
(``site:todomvc``, matched against the spec a run opens). Exactly one match is used; several or none is an error
that names the candidates, so a run never guesses between policies.

Policies are looked up, in this order (the first manifest of a name wins, so a copy shadows what comes later):
``--policy`` (never searched: a named file is used as it is), ``./policies`` in the current folder, the folders of
``WEBAGENT_POLICY_PATH`` (``os.pathsep``-separated), the user folder (``$XDG_DATA_HOME/webagent/policies``, by
default ``~/.local/share/webagent/policies``) and last the policies shipped with webagent.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from webagent.core.errors import WebAgentError

_PACKAGE = Path(__file__).resolve().parents[1]
# A wheel carries the shipped files (policies/, models/, examples/webmail/) in webagent/_shipped/, laid out as in
# the repository (pyproject.toml maps them there), so a manifest's "../models/NAME.onnx" resolves the same in both.
# A checkout or an editable install has no _shipped/: its files are the repository's own top-level folders.
SHIPPED_ROOT = _PACKAGE / "_shipped" if (_PACKAGE / "_shipped").is_dir() else _PACKAGE.parent
SHIPPED_POLICIES = SHIPPED_ROOT / "policies"
POLICY_PATH_ENV = "WEBAGENT_POLICY_PATH"
SITE_PREFIX = "site:"

# Where a folder in the search order comes from, as `webagent policies` names it.
SOURCE_CWD, SOURCE_ENV, SOURCE_USER, SOURCE_PACKAGED = "./policies", POLICY_PATH_ENV, "user", "packaged"


class PolicySelectionError(WebAgentError, ValueError):
    """No installed policy declares the page, or several do."""


@dataclass(frozen=True)
class Candidate:
    path: Path
    name: str
    sites: tuple[str, ...]
    source: str = ""  # one of the SOURCE_* names; empty for folders a caller passed in


@dataclass(frozen=True)
class PolicyFolder:
    path: Path
    source: str


def user_policy_folder() -> Path | None:
    """``$XDG_DATA_HOME/webagent/policies``, else ``~/.local/share/webagent/policies``; None without a home."""
    base = os.environ.get("XDG_DATA_HOME", "")
    if base and Path(base).is_absolute():  # the XDG spec says a relative value is to be ignored
        return Path(base) / "webagent" / "policies"
    try:
        return Path.home() / ".local" / "share" / "webagent" / "policies"
    except RuntimeError:  # no HOME and no password entry (some containers): there is no user folder
        return None


def search_folders() -> list[PolicyFolder]:
    """The folders searched, in order, whether they exist or not; a folder listed twice keeps its first place."""
    extra = [Path(p) for p in os.environ.get(POLICY_PATH_ENV, "").split(os.pathsep) if p]
    user = user_policy_folder()
    ordered = [PolicyFolder(Path.cwd() / "policies", SOURCE_CWD), *(PolicyFolder(p, SOURCE_ENV) for p in extra),
               *([PolicyFolder(user, SOURCE_USER)] if user else []), PolicyFolder(SHIPPED_POLICIES, SOURCE_PACKAGED)]
    unique: list[PolicyFolder] = []
    seen: set[Path] = set()
    for folder in ordered:
        key = folder.path.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(folder)
    return unique


def policy_folders() -> list[Path]:
    return [folder.path for folder in search_folders() if folder.path.is_dir()]


def _read_folder(folder: Path, source: str) -> list[Candidate]:
    """The readable manifests in one folder. Only ``name`` and ``sites`` are read here; the chosen one is
    validated in full when it is loaded."""
    found = []
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else ():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if not isinstance(data, dict) or data.get("format") != "webagent.policy":
            continue
        name = str(data.get("name") or path.stem)
        sites = tuple(str(s) for s in data.get("sites") or () if isinstance(s, str))
        found.append(Candidate(path, name, sites, source))
    return found


def discover_policies(folders: list[Path] | None = None) -> list[Candidate]:
    """Every readable manifest in the folders (default: the search order), shadowed ones included, in order."""
    pairs = search_folders() if folders is None else [PolicyFolder(f, "") for f in folders]
    return [candidate for folder in pairs for candidate in _read_folder(folder.path, folder.source)]


def installed_policies(folders: list[Path] | None = None) -> list[Candidate]:
    """Every readable manifest in the folders, the first of equal names winning."""
    found: dict[str, Candidate] = {}
    for candidate in discover_policies(folders):
        found.setdefault(candidate.name, candidate)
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
