"""Fetching the files of a site we do not ship (an app we cannot modify) into a local cache, once.

A site spec may say where its files come from (``"source": {"npm": "todomvc@0.1.1"}``). ``provision(spec)`` runs
``npm pack`` into a temporary folder inside the cache, unpacks the tarball there with safe extraction (no member
may land outside that folder, no links or devices) and renames the result into place, so a folder that exists is
always complete and a second call is a no-op. The spec's ``root`` is then relative to the unpacked package.

The cache is ``$WEBAGENT_CACHE/sites/<name>/<package>`` (``$XDG_CACHE_HOME/webagent`` or ``~/.cache/webagent``
when WEBAGENT_CACHE is unset). Nothing of the package lands in the repository.
"""

from __future__ import annotations

import base64
import hashlib
import os
import re
import shutil
import subprocess
import tarfile
import tempfile
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.errors import WebAgentError

if TYPE_CHECKING:
    from webagent.tasks.site import SiteSpec

CACHE_ENV = "WEBAGENT_CACHE"
# npm packs a package's files under this folder of its tarball; the provisioned folder is its content.
NPM_PACKAGE_DIR = "package"
# npm pack of an 11 MB package takes a second or two from a warm npm cache; a cold one downloads, and an
# offline one retries for a while before it gives up.
NPM_TIMEOUT_S = 180.0
# An npm spec as we accept it: a (scoped) name and an exact version, so the cache folder names one tarball.
NPM_SPEC = re.compile(r"^(@[a-z0-9][a-z0-9._-]*/)?[a-z0-9][a-z0-9._-]*@[0-9][0-9A-Za-z.+-]*$")


class ProvisionError(WebAgentError, RuntimeError):
    """A site's files could not be fetched or unpacked (npm missing or failing, an unsafe tarball)."""


class NpmSource(BaseModel):
    """Files from the npm registry: the tarball ``npm pack NAME@VERSION`` fetches."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    npm: str = Field(description="NAME@VERSION, an exact version (the cache folder is named after it)",
                     pattern=NPM_SPEC.pattern)
    integrity: str | None = Field(default=None, description="the tarball's 'sha512-<base64>' (npm's integrity), "
                                                            "checked before unpacking when given")

    @property
    def folder_name(self) -> str:
        """``todomvc@0.1.1`` -> ``todomvc-0.1.1``; ``@scope/pkg@1.0.0`` -> ``scope-pkg-1.0.0``."""
        return self.npm.lstrip("@").replace("/", "-").replace("@", "-")


def cache_dir() -> Path:
    """Where webagent keeps what it fetched: WEBAGENT_CACHE, else XDG_CACHE_HOME/webagent, else ~/.cache/webagent."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "webagent"


def site_cache_dir(spec: SiteSpec) -> Path:
    """The folder a spec's source is (or would be) unpacked into. The spec must have a source."""
    if spec.source is None:
        raise ProvisionError(f"site {spec.name!r} has no source to fetch: its files come with the spec")
    return cache_dir() / "sites" / spec.name / spec.source.folder_name


def provisioned(spec: SiteSpec) -> Path | None:
    """The unpacked folder of a spec's source, or None while it has not been fetched."""
    folder = site_cache_dir(spec)
    return folder if folder.is_dir() else None


def provision(spec: SiteSpec, *, npm: str = "npm", timeout_s: float = NPM_TIMEOUT_S) -> tuple[Path, bool]:
    """Fetch and unpack the spec's source unless it is there already: (folder, whether it was fetched now)."""
    target = site_cache_dir(spec)
    if target.is_dir():
        return target, False
    assert spec.source is not None
    if shutil.which(npm) is None:
        raise ProvisionError(f"site {spec.name!r} comes from npm ({spec.source.npm}), and npm is not installed "
                             "(apt install npm, or see https://nodejs.org)")
    target.parent.mkdir(parents=True, exist_ok=True)
    # The temporary folder sits beside the target (same file system), so the final rename is atomic, and a run
    # that died half-way leaves only a .tmp-* folder, never a partial target.
    with tempfile.TemporaryDirectory(prefix=".tmp-", dir=target.parent) as tmp:
        work = Path(tmp)
        tarball = _npm_pack(npm, spec.source.npm, work, timeout_s)
        if spec.source.integrity is not None:
            _check_integrity(tarball, spec.source.integrity)
        unpacked = work / "unpacked"
        safe_extract(tarball, unpacked)
        package = unpacked / NPM_PACKAGE_DIR
        if not package.is_dir():
            raise ProvisionError(f"{spec.source.npm}: the tarball has no {NPM_PACKAGE_DIR}/ folder")
        try:
            package.rename(target)
        except OSError:
            if not target.is_dir():  # not a concurrent run that got there first
                raise
            return target, False
    return target, True


def _npm_pack(npm: str, package: str, into: Path, timeout_s: float) -> Path:
    try:
        done = subprocess.run([npm, "pack", package, "--json", "--pack-destination", str(into)], cwd=into,
                              capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as error:
        raise ProvisionError(f"npm pack {package}: no answer within {timeout_s:g} s") from error
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        raise ProvisionError(f"npm pack {package} failed (exit {done.returncode}): " + " / ".join(tail))
    tarballs = sorted(into.glob("*.tgz"))
    if len(tarballs) != 1:
        raise ProvisionError(f"npm pack {package}: expected one tarball in {into}, found {len(tarballs)}")
    return tarballs[0]


def _check_integrity(tarball: Path, integrity: str) -> None:
    algorithm, _, expected = integrity.partition("-")
    if algorithm not in {"sha512", "sha384", "sha256", "sha1"}:
        raise ProvisionError(f"integrity {integrity!r}: unknown algorithm {algorithm!r}")
    actual = base64.b64encode(hashlib.new(algorithm, tarball.read_bytes()).digest()).decode()
    if actual != expected:
        raise ProvisionError(f"{tarball.name}: integrity {algorithm}-{actual} is not the spec's {integrity}")


def safe_extract(tarball: Path, into: Path) -> None:
    """Unpack ``tarball`` into ``into``, refusing any member that would land outside it (absolute names, ``..``),
    links and special files: a package needs regular files and folders only."""
    into.mkdir(parents=True, exist_ok=True)
    root = into.resolve()
    with tarfile.open(tarball, "r:*") as archive:
        members = archive.getmembers()
        for member in members:
            name = PurePosixPath(member.name)
            if name.is_absolute() or ".." in name.parts or "\\" in member.name:
                raise ProvisionError(f"{tarball.name}: member {member.name!r} would land outside the folder")
            if not (member.isfile() or member.isdir()):
                raise ProvisionError(f"{tarball.name}: member {member.name!r} is a link or special file")
            if not (root / member.name).resolve().is_relative_to(root):
                raise ProvisionError(f"{tarball.name}: member {member.name!r} would land outside the folder")
        # Python's own "data" filter (3.11.4+) says the same again, and drops modes and owners we do not want.
        if hasattr(tarfile, "data_filter"):
            archive.extractall(root, members=members, filter="data")
        else:  # pragma: no cover - older Pythons: the checks above are the whole guard
            archive.extractall(root, members=members)



def load_provisioned(spec_path: str | Path) -> SiteSpec | None:
    """The loaded spec (root resolved into the cache), or None while its files are not fetched."""
    from webagent.tasks.site import SiteNotProvisionedError, SiteSpec

    try:
        return SiteSpec.load(spec_path)
    except SiteNotProvisionedError:
        return None


def load_or_skip(spec_path: str | Path) -> SiteSpec:
    """For tests and benchmarks: the loaded spec, or ``pytest.skip`` saying how to fetch its files."""
    spec = load_provisioned(spec_path)
    if spec is None:
        import pytest

        pytest.skip(f"{spec_path}: the site's files are not fetched (run: webagent sites fetch {spec_path})")
    return spec
