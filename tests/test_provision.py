"""Fetching a site's files from npm into the cache: once, atomically, safely. A fake ``npm`` (a script that packs
a tarball we build) stands in for the registry, so these run offline and fast."""

from __future__ import annotations

import io
import json
import os
import stat
import sys
import tarfile
from pathlib import Path

import pytest

from webagent.tasks.provision import (
    CACHE_ENV,
    ProvisionError,
    cache_dir,
    load_provisioned,
    provision,
    provisioned,
    safe_extract,
)
from webagent.tasks.site import SiteNotProvisionedError, SiteSpec

FAKE_NPM = """#!{python}
import shutil, sys
args = sys.argv[1:]
assert args[0] == "pack", args
with open({log!r}, "a") as log:
    log.write(" ".join(args) + "\\n")
shutil.copy({tarball!r}, args[args.index("--pack-destination") + 1])
"""


def _tarball(path: Path, members: dict[str, bytes], extra: list[tarfile.TarInfo] = ()) -> Path:
    with tarfile.open(path, "w:gz") as archive:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
        for info in extra:
            archive.addfile(info)
    return path


@pytest.fixture
def fake_npm(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """``fake_npm(tarball)`` -> (path of an npm that 'packs' that tarball, path of its call log)."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))

    def make(tarball: Path) -> tuple[str, Path]:
        log = tmp_path / "npm.log"
        script = tmp_path / "npm"
        script.write_text(FAKE_NPM.format(python=sys.executable, log=str(log), tarball=str(tarball)))
        script.chmod(script.stat().st_mode | stat.S_IEXEC)
        return str(script), log

    return make


def _spec(tmp_path: Path, **extra: object) -> Path:
    path = tmp_path / "site.json"
    path.write_text(json.dumps({"name": "demo", "source": {"npm": "demo-app@1.2.3"}, "root": "app",
                                "success": "true", **extra}))
    return path


def test_the_cache_honours_webagent_cache_then_xdg(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "webagent"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir() == Path.home() / ".cache" / "webagent"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"


def test_fetch_unpacks_once_and_the_root_is_inside_the_package(fake_npm, tmp_path: Path) -> None:
    npm, log = fake_npm(_tarball(tmp_path / "demo-app-1.2.3.tgz", {
        "package/app/index.html": b"<p>hi</p>", "package/package.json": b"{}"}))
    path = _spec(tmp_path)
    spec = SiteSpec.read(path)
    assert provisioned(spec) is None and load_provisioned(path) is None
    with pytest.raises(SiteNotProvisionedError, match="webagent sites fetch"):
        SiteSpec.load(path)
    folder, fetched = provision(spec, npm=npm)
    assert fetched and folder == tmp_path / "cache" / "sites" / "demo" / "demo-app-1.2.3"
    assert (folder / "app" / "index.html").read_bytes() == b"<p>hi</p>"
    assert provision(spec, npm=npm) == (folder, False)  # the second time: nothing runs
    assert log.read_text().count("pack demo-app@1.2.3") == 1
    assert SiteSpec.load(path).root == folder / "app"
    assert [p.name for p in folder.parent.iterdir()] == ["demo-app-1.2.3"]  # no temporary folder left behind


def test_a_tarball_that_would_escape_the_folder_is_refused(fake_npm, tmp_path: Path) -> None:
    npm, _ = fake_npm(_tarball(tmp_path / "evil.tgz", {"package/ok.txt": b"", "package/../../escaped.txt": b"x"}))
    with pytest.raises(ProvisionError, match="outside the folder"):
        provision(SiteSpec.read(_spec(tmp_path)), npm=npm)
    assert not (tmp_path / "cache" / "escaped.txt").exists() and not (tmp_path / "escaped.txt").exists()
    assert provisioned(SiteSpec.read(_spec(tmp_path))) is None  # nothing half-unpacked in its place
    link = tarfile.TarInfo("package/link")
    link.type, link.linkname = tarfile.SYMTYPE, "/etc/passwd"
    with pytest.raises(ProvisionError, match="link or special file"):
        safe_extract(_tarball(tmp_path / "link.tgz", {}, [link]), tmp_path / "out")
    absolute = _tarball(tmp_path / "abs.tgz", {"/tmp/absolute.txt": b""})
    with pytest.raises(ProvisionError, match="outside the folder"):
        safe_extract(absolute, tmp_path / "out")


def test_the_integrity_is_checked_before_unpacking(fake_npm, tmp_path: Path) -> None:
    npm, _ = fake_npm(_tarball(tmp_path / "demo.tgz", {"package/app/index.html": b""}))
    spec = SiteSpec.read(_spec(tmp_path, source={"npm": "demo-app@1.2.3", "integrity": "sha512-AAAA"}))
    with pytest.raises(ProvisionError, match="integrity"):
        provision(spec, npm=npm)
    assert provisioned(spec) is None


def test_missing_npm_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    with pytest.raises(ProvisionError, match="npm is not installed"):
        provision(SiteSpec.read(_spec(tmp_path)), npm=str(tmp_path / "no-such-npm"))


def test_an_npm_spec_names_an_exact_version(tmp_path: Path) -> None:
    from webagent.tasks.site import SiteSpecError

    with pytest.raises(SiteSpecError, match="invalid site spec"):
        SiteSpec.read(_spec(tmp_path, source={"npm": "demo-app@latest; rm -rf /"}))


def test_sites_fetch_command(fake_npm, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from webagent.cli.main import app

    npm, _ = fake_npm(_tarball(tmp_path / "demo.tgz", {"package/app/index.html": b""}))
    monkeypatch.setenv("PATH", f"{Path(npm).parent}{os.pathsep}{os.environ['PATH']}")
    first = CliRunner().invoke(app, ["sites", "fetch", str(_spec(tmp_path))])
    again = CliRunner().invoke(app, ["sites", "fetch", str(_spec(tmp_path))])
    assert first.exit_code == 0 and "fetched into" in first.output, first.output
    assert again.exit_code == 0 and "already in" in again.output, again.output
