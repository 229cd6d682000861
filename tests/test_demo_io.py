"""Saving and loading demos; every kind of bad file is reported with its name and reason."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from tests.demo_raw_builder import Recording
from webagent.demos.errors import DemoFileError, DemoSchemaError, EmptyDemoError, UnknownTaskError
from webagent.demos.format import Demo
from webagent.demos.io import load_demo, load_demo_dir, save_demo
from webagent.demos.miniwob_import import convert_recording


@pytest.fixture
def demo() -> Demo:
    raw = Recording().click(4).type(4, "ann").click(7).raw()
    return convert_recording(raw, "login-user", Path("login-user/x.json"))


@pytest.mark.parametrize("name", ["d.json", "d.json.gz"])
def test_save_then_load_round_trips(demo: Demo, tmp_path: Path, name: str) -> None:
    path = save_demo(demo, tmp_path / "sub" / name)
    assert load_demo(path) == demo
    assert list((tmp_path / "sub").iterdir()) == [path]  # no temporary files left behind
    if name.endswith(".gz"):
        assert gzip.decompress(path.read_bytes()).startswith(b"{")


def test_bad_files_are_named_with_reasons_and_the_others_still_load(demo: Demo, tmp_path: Path) -> None:
    save_demo(demo, tmp_path / "good.json.gz")
    whole = gzip.compress(demo.model_dump_json().encode())
    (tmp_path / "truncated.json.gz").write_bytes(whole[: len(whole) // 2])
    (tmp_path / "invalid.json").write_text('{"schema_name": "webagent.demo",')
    (tmp_path / "raw.json").write_text(json.dumps(Recording().click(7).raw()))
    data = json.loads(demo.model_dump_json())
    (tmp_path / "empty.json").write_text(json.dumps({**data, "steps": []}))
    (tmp_path / "unknown.json").write_text(json.dumps({**data, "task": "miniwob:no-such-task"}))
    (tmp_path / "invalid_fields.json").write_text(json.dumps({**data, "reward": "lots", "goal": {}}))

    demos, errors = load_demo_dir(tmp_path)
    assert demos == [demo]
    by_name = {e.path.name: e for e in errors}
    assert sorted(by_name) == sorted(["truncated.json.gz", "invalid.json", "raw.json", "empty.json", "unknown.json",
                                      "invalid_fields.json"])
    assert isinstance(by_name["truncated.json.gz"], DemoFileError) and "truncated" in by_name["truncated.json.gz"].reason
    assert isinstance(by_name["invalid.json"], DemoFileError) and "invalid JSON" in by_name["invalid.json"].reason
    assert isinstance(by_name["raw.json"], DemoSchemaError) and "import_miniwob" in by_name["raw.json"].reason
    assert isinstance(by_name["empty.json"], EmptyDemoError)
    assert isinstance(by_name["unknown.json"], UnknownTaskError) and "no-such-task" in str(by_name["unknown.json"])
    summary = by_name["invalid_fields.json"].reason
    assert isinstance(by_name["invalid_fields.json"], DemoSchemaError) and "validation error" in summary
    assert "reward" in summary and "goal" in summary
    assert all(str(tmp_path) in str(e) for e in errors)  # every message names its file


def test_missing_directory_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DemoFileError, match="not a directory"):
        load_demo_dir(tmp_path / "nope")
