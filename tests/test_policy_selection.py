"""Picking the installed policy whose manifest declares the page (``webagent run`` without --policy)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from webagent.runtime.selection import (
    POLICY_PATH_ENV,
    PolicySelectionError,
    declares,
    installed_policies,
    select_policy,
)


def _manifest(folder: Path, name: str, sites: list[str]) -> Path:
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"format": "webagent.policy", "name": name, "sites": sites}), encoding="utf-8")
    return path


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    _manifest(tmp_path, "todo", ["http://127.0.0.1:*/examples/*/index.html", "site:todomvc"])
    _manifest(tmp_path, "mail", ["http://127.0.0.1:*/index.html", "site:webmail"])
    _manifest(tmp_path, "plain", [])
    (tmp_path / "broken.json").write_text("{not json", encoding="utf-8")
    (tmp_path / "other.json").write_text('{"format": "something else"}', encoding="utf-8")
    return tmp_path


def test_url_patterns_pick_one_policy(folder: Path) -> None:
    candidates = installed_policies([folder])
    assert sorted(c.name for c in candidates) == ["mail", "plain", "todo"]  # unreadable files are passed over
    assert select_policy("http://127.0.0.1:8001/examples/react/index.html", candidates=candidates).stem == "todo"
    assert select_policy("http://127.0.0.1:8001/index.html?seed=3#x", candidates=candidates).stem == "mail"
    assert select_policy(site="todomvc", candidates=candidates).stem == "todo"


def test_star_stays_within_one_segment(folder: Path) -> None:
    todo = next(c for c in installed_policies([folder]) if c.name == "todo")
    assert declares(todo, "http://127.0.0.1:9/examples/vue/index.html")
    assert not declares(todo, "http://127.0.0.1:9/examples/a/b/index.html")
    assert not declares(todo, "http://127.0.0.1.evil.test:9/examples/vue/index.html")
    assert not declares(todo, "http://127.0.0.1:9/examples/vue/index.html.evil")


def test_no_match_and_several_matches_name_the_candidates(folder: Path) -> None:
    candidates = installed_policies([folder])
    with pytest.raises(PolicySelectionError, match="no installed policy declares https://example.org/.*todo:"):
        select_policy("https://example.org/", candidates=candidates)
    _manifest(folder, "todo2", ["http://127.0.0.1:**"])
    with pytest.raises(PolicySelectionError, match="several policies declare .*todo .*todo2"):
        select_policy("http://127.0.0.1:8001/examples/react/index.html", candidates=installed_policies([folder]))


def test_policy_path_env_adds_folders(folder: Path, monkeypatch: pytest.MonkeyPatch, tmp_path_factory) -> None:
    monkeypatch.setenv(POLICY_PATH_ENV, str(folder))
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    names = {c.name for c in installed_policies()}
    assert {"todo", "mail", "plain"} <= names


def test_run_without_policy_names_the_candidates(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`webagent run GOAL --url URL` with no --policy: a page no installed policy declares is a usage error that
    lists what is installed, before any browser starts."""
    from typer.testing import CliRunner

    from webagent.cli.main import app

    monkeypatch.setenv(POLICY_PATH_ENV, str(folder))
    done = CliRunner().invoke(app, ["run", "Delete 'buy milk'", "--url", "https://example.org/app/"])
    assert done.exit_code == 2
    text = " ".join(word for word in done.output.split() if word != "│")  # the error box's borders
    assert "no installed policy declares https://example.org/app/" in text
    assert "todo:" in text
