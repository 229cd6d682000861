"""Where `webagent run` looks for policies (./policies, $WEBAGENT_POLICY_PATH, the user folder, the packaged
ones), what `webagent policies` shows of it, and that the default run finds the packaged webmail policy and app
from any folder."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from webagent.cli.main import app
from webagent.runtime.selection import (
    POLICY_PATH_ENV,
    SHIPPED_POLICIES,
    SOURCE_CWD,
    SOURCE_ENV,
    SOURCE_PACKAGED,
    SOURCE_USER,
    PolicySelectionError,
    discover_policies,
    installed_policies,
    search_folders,
    select_policy,
    user_policy_folder,
)


def _manifest(folder: Path, name: str, sites: list[str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"format": "webagent.policy", "name": name, "sites": sites}), encoding="utf-8")
    return path


@pytest.fixture
def layout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, Path]:
    """A current folder, two $WEBAGENT_POLICY_PATH folders and a user folder, each with a ``mail`` manifest but
    the second path folder."""
    folders = {"cwd": tmp_path / "work" / "policies", "env1": tmp_path / "env1", "env2": tmp_path / "env2",
               "user": tmp_path / "xdg" / "webagent" / "policies"}
    for key in ("cwd", "env1", "user"):
        _manifest(folders[key], "mail", ["site:mailsite"])
    _manifest(folders["env2"], "other", ["http://127.0.0.1:*/other.html"])
    monkeypatch.chdir(folders["cwd"].parent)
    monkeypatch.setenv(POLICY_PATH_ENV, os.pathsep.join([str(folders["env1"]), str(folders["env2"])]))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    return folders


def test_folders_are_searched_in_the_documented_order(layout: dict[str, Path]) -> None:
    found = [(f.source, f.path) for f in search_folders()]
    assert found == [(SOURCE_CWD, Path.cwd() / "policies"), (SOURCE_ENV, layout["env1"]), (SOURCE_ENV, layout["env2"]),
                     (SOURCE_USER, layout["user"]), (SOURCE_PACKAGED, SHIPPED_POLICIES)]


def test_the_first_manifest_of_a_name_wins(layout: dict[str, Path]) -> None:
    mail = [c for c in discover_policies() if c.name == "mail"]
    assert [c.source for c in mail] == [SOURCE_CWD, SOURCE_ENV, SOURCE_USER]
    assert select_policy(site="mailsite") == layout["cwd"] / "mail.json"
    (layout["cwd"] / "mail.json").unlink()
    assert select_policy(site="mailsite") == layout["env1"] / "mail.json"
    (layout["env1"] / "mail.json").unlink()
    assert select_policy(site="mailsite") == layout["user"] / "mail.json"
    assert {c.name for c in installed_policies()} >= {"mail", "other", "webmail"}  # the packaged ones too


def test_two_names_declaring_one_site_is_still_an_error(layout: dict[str, Path]) -> None:
    _manifest(layout["user"], "mail2", ["site:mailsite"])
    with pytest.raises(PolicySelectionError, match="several policies declare site 'mailsite': mail .*mail2"):
        select_policy(site="mailsite")


def test_a_folder_named_twice_keeps_its_first_place(layout: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(POLICY_PATH_ENV, os.pathsep.join([str(layout["user"]), str(SHIPPED_POLICIES)]))
    assert [f.source for f in search_folders()] == [SOURCE_CWD, SOURCE_ENV, SOURCE_ENV]


def test_the_user_folder_follows_xdg(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert user_policy_folder() == tmp_path / "webagent" / "policies"
    monkeypatch.setenv("XDG_DATA_HOME", "relative/dir")  # the XDG spec: relative values are ignored
    assert user_policy_folder() == Path.home() / ".local" / "share" / "webagent" / "policies"
    monkeypatch.delenv("XDG_DATA_HOME")
    assert user_policy_folder() == Path.home() / ".local" / "share" / "webagent" / "policies"


def test_policies_command_lists_sources_and_shadowing(layout: dict[str, Path]) -> None:
    done = CliRunner().invoke(app, ["policies", "--json"])
    assert done.exit_code == 0, done.output
    report = json.loads(done.output)
    assert [f["source"] for f in report["folders"]] == [SOURCE_CWD, SOURCE_ENV, SOURCE_ENV, SOURCE_USER,
                                                        SOURCE_PACKAGED]
    mail = [p for p in report["policies"] if p["name"] == "mail"]
    assert [(p["source"], p["shadowed_by"]) for p in mail] == [
        (SOURCE_CWD, None), (SOURCE_ENV, str(layout["cwd"] / "mail.json")),
        (SOURCE_USER, str(layout["cwd"] / "mail.json"))]
    webmail = next(p for p in report["policies"] if p["name"] == "webmail")
    assert webmail["source"] == SOURCE_PACKAGED and "site:webmail" in webmail["sites"]
    table = CliRunner().invoke(app, ["policies"])
    assert table.exit_code == 0 and "5 policies (2 shadowed)" in table.output and "site:mailsite" in table.output
    assert f"searched {SOURCE_USER}: {layout['user']}" in table.output


def test_policies_help_explains_the_search_order() -> None:
    text = " ".join(CliRunner().invoke(app, ["policies", "--help"], terminal_width=200).output.split())
    for part in ("./policies", "WEBAGENT_POLICY_PATH", "XDG_DATA_HOME", "~/.local/share/webagent/policies",
                 "packaged", "first manifest of a name wins"):
        assert part in text


def test_the_default_run_finds_the_packaged_webmail_policy_and_app_from_any_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from webagent.cli.run_cmd import choose_policy, default_policy, default_site

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(POLICY_PATH_ENV, raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    site = default_site()
    assert (site.parent / "index.html").is_file() and (site.parent / "app.js").is_file()
    assert choose_policy(None, f"site:{site}", None) == SHIPPED_POLICIES / "webmail.json"
    assert default_policy("miniwob:email-inbox-forward-nl") == SHIPPED_POLICIES / "miniwob-email-inbox-forward-nl.json"
