"""Saving and loading demos; every kind of bad file is reported with its name and reason."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import requires_chromium
from tests.demo_raw_builder import Recording
from webagent.demos.errors import DemoFileError, DemoSchemaError, EmptyDemoError, UnknownTaskError
from webagent.demos.format import Demo
from webagent.demos.io import load_demo, load_demo_dir, read_json, save_demo
from webagent.demos.miniwob_import import convert_recording
from webagent.demos.summary import validate_dir
from webagent.training.demo_source import select_demos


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


# --- hostile input ----------------------------------------------------------------------------------------------

ROOT = Path(__file__).parents[1]


def _write(path: bytes, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)


def test_file_names_that_are_not_utf8_load_and_are_named_printably(demo: Demo, tmp_path: Path) -> None:
    folder = os.fsencode(tmp_path)
    _write(folder + b"/good\xff.json", demo.model_dump_json())
    _write(folder + b"/bad\xfe.json", "{")
    demos, errors = load_demo_dir(tmp_path)
    assert demos == [demo]
    (error,) = errors
    assert error.path == Path(os.fsdecode(folder + b"/bad\xfe.json"))  # the real name, to open or delete it
    assert str(error) == f"{tmp_path}/bad\\xfe.json: {error.reason}"
    assert "\n".join(validate_dir(tmp_path).lines()).encode("utf-8")


def test_the_training_loader_keeps_names_that_are_not_utf8_storable(tmp_path: Path) -> None:
    folder = os.fsencode(tmp_path)
    _write(folder + b"/login-user_1\xff.json", json.dumps(Recording().click(4).type(4, "ann").click(7).raw()))
    _write(folder + b"/login-user_2\xfe.json", "{")
    selection = select_demos(tmp_path)
    # the run's manifest stores these as JSON; the terminal prints them
    assert json.dumps({"demos": selection.files, "skipped": selection.skipped}, ensure_ascii=False).encode("utf-8")
    assert selection.files == [f"{tmp_path}/login-user_1\\xff.json"]
    assert selection.skipped[0].startswith("login-user_2\\xfe.json: invalid JSON")
    assert selection.demos[0].model_dump_json()


def test_a_demo_with_a_nan_reward_is_an_error_not_a_success(demo: Demo, tmp_path: Path) -> None:
    data = json.loads(demo.model_dump_json())
    (tmp_path / "nan.json").write_text(json.dumps({**data, "reward": float("nan")}))  # the NaN token
    (tmp_path / "good.json").write_text(demo.model_dump_json())
    demos, errors = load_demo_dir(tmp_path)
    assert demos == [demo]
    assert [e.path.name for e in errors] == ["nan.json"] and "reward: Input should be a finite number" in errors[0].reason
    assert [Path(f).name for f in select_demos(tmp_path).files] == ["good.json"]


def test_json_too_deep_lone_surrogates_and_unreadable_paths_are_named_errors(tmp_path: Path) -> None:
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (tmp_path / "surrogate.json").write_text('{"utterance": "\\ud800"}')
    (tmp_path / "emoji.json").write_text('{"utterance": "\\ud83d\\ude00"}')  # a proper pair: a character
    with pytest.raises(DemoFileError, match="nested too deeply"):
        read_json(tmp_path / "deep.json")
    with pytest.raises(DemoFileError, match="lone UTF-16 surrogate"):
        read_json(tmp_path / "surrogate.json")
    assert read_json(tmp_path / "emoji.json") == {"utterance": "\U0001F600"}
    with pytest.raises(DemoFileError, match="cannot read"):
        read_json(tmp_path)  # a folder


def test_validate_reports_skipped_folders_and_symlink_loops(demo: Demo, tmp_path: Path) -> None:
    save_demo(demo, tmp_path / "good.json")
    (tmp_path / "folder.json").mkdir()
    save_demo(demo, tmp_path / "folder.json" / "inside.json")  # still read: only the folder's name is odd
    (tmp_path / "loop").symlink_to(tmp_path)
    (tmp_path / "dangling.json").symlink_to(tmp_path / "missing.json")
    report = validate_dir(tmp_path)
    assert len(report.demos) == 2 and report.ok
    assert sorted(s.path.name for s in report.skipped) == ["dangling.json", "folder.json", "loop"]
    result = subprocess.run([sys.executable, "-m", "webagent.cli.main", "demos", "validate", str(tmp_path)],
                            capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 demos (2 successful), 0 unresolved steps, 0 bad files, 3 paths skipped" in result.stdout
    assert f"WARNING skipped {tmp_path / 'loop'}: symlink loop" in result.stdout
    assert f"WARNING skipped {tmp_path / 'dangling.json'}: broken symlink" in result.stdout


@pytest.mark.slow
@pytest.mark.browser
@requires_chromium
def test_train_writes_its_manifest_when_a_demo_name_is_not_utf8(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    demos = os.fsencode(tmp_path / "login-user")
    os.makedirs(demos)
    _write(demos + b"/login-user_1\xff.json", json.dumps(Recording().click(4).type(4, "ann").click(7).raw()))
    result = subprocess.run([sys.executable, "-m", "webagent.cli.main", "train", "--demos", os.fsdecode(demos),
                             "--episodes", "2", "--workers", "1", "--test-episodes", "1", "--out", str(tmp_path / "run")],
                            capture_output=True, timeout=300, cwd=ROOT)
    out = (result.stdout + result.stderr).decode("utf-8")
    assert result.returncode == 0, out
    manifest = json.loads((tmp_path / "run" / "policies" / "login-user.json").read_text())
    assert manifest["provenance"]["demos"] == [f"{tmp_path}/login-user/login-user_1\\xff.json"]
