"""Event parsing of raw MiniWoB++ recordings, on small recordings of our own making (no shared data needed)."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.demo_raw_builder import Recording
from webagent.cli.main import app
from webagent.core import Click, DoubleClick, Press, Type
from webagent.demos.errors import DemoSchemaError, EmptyDemoError, ImportTargetError, UnknownTaskError
from webagent.demos.format import Unresolved
from webagent.demos.io import load_demo
from webagent.demos.miniwob_dom import DUPLICATE_REF_BASE, convert_dom_tree, parse_color
from webagent.demos.miniwob_import import convert_recording, import_miniwob_dir, import_miniwob_file
from webagent.demos.summary import validate_dir
from webagent.training.demo_source import select_demos

FIXTURES = Path(__file__).parent / "fixtures" / "demos"
PATH = Path("login-user/login-user_test.json")


def actions(recording: Recording) -> list:
    return [s.action for s in convert_recording(recording.raw(), "login-user", PATH).steps]


def test_mousedown_mouseup_click_merge_into_one_click_on_the_mousedown_target() -> None:
    assert actions(Recording().click(7)) == [Click(ref=7)]


def test_label_forwarded_click_without_mouseup_is_ignored_but_final_press_counts() -> None:
    rec = Recording().click(7)
    rec.event("click", 4, x=1, y=1)  # synthetic click forwarded by a label: no mousedown/mouseup
    assert actions(rec) == [Click(ref=7)]
    # the episode ended on a mousedown (focus-text): that press is the action
    assert actions(Recording().click(4, mouseup=False, click_event=False)) == [Click(ref=4)]


def test_typing_with_backspace_merges_into_one_type_and_the_focusing_click_is_dropped() -> None:
    assert actions(Recording().click(4).type(4, "anx").backspace(4).type(4, "n")) == [Type(ref=4, text="ann")]


def test_ctrl_v_and_cmd_v_type_the_value_after_the_paste() -> None:
    assert actions(Recording().click(6).paste(6, "pw")) == [Type(ref=6, text="pw")]
    assert actions(Recording().type(6, "p").paste(6, "w", modifier=91)) == [Type(ref=6, text="pw")]


def test_ctrl_c_capslock_shift_tab_and_a_tab_before_typing_are_dropped() -> None:
    rec = Recording().type(4, "ann").key(4, 9).key(4, 67, modifier=17).key(4, 20).type(6, "pw")
    rec.key(6, 9, modifier=16).click(7)
    assert actions(rec) == [Type(ref=4, text="ann"), Type(ref=6, text="pw"), Click(ref=7)]


def test_enter_escape_tab_and_arrows_are_presses_on_their_target() -> None:
    rec = Recording().click(4).type(4, "ann").key(4, 13).key(4, 40).key(4, 38).key(4, 27).key(4, 9).click(7)
    assert actions(rec) == [Type(ref=4, text="ann"), Press(ref=4, key="Enter"), Press(ref=4, key="ArrowDown"),
                            Press(ref=4, key="ArrowUp"), Press(ref=4, key="Escape"), Press(ref=4, key="Tab"),
                            Click(ref=7)]
    # with a modifier a key is not a Press (a Press sends the key alone)
    assert actions(Recording().type(4, "ann").key(4, 13, modifier=17)) == [
        Type(ref=4, text="ann"), Unresolved(reason="hotkey Ctrl+Enter", ref=4)]


def test_enter_typed_with_a_keypress_is_a_press_and_typing_after_it_is_a_new_type() -> None:
    rec = Recording().type(4, "an")
    rec.event("keydown", 4, keyCode=13, charCode=0).event("keypress", 4, keyCode=13, charCode=13)
    rec.event("keyup", 4, keyCode=13, charCode=0)
    rec.type(4, "n")
    assert actions(rec) == [Type(ref=4, text="an"), Press(ref=4, key="Enter"), Type(ref=4, text="ann")]


def test_a_double_click_is_one_double_click_and_its_clicks_go() -> None:
    rec = Recording().click(7).click(2).click(7).click(7).event("dblclick", 7, x=10, y=10)
    assert actions(rec)[-2:] == [Unresolved(reason="click on non-leaf <div>", ref=2), DoubleClick(ref=7)]
    assert [type(a) for a in actions(rec)] == [Click, Unresolved, DoubleClick]
    # double-clicking a field to select its text, then typing: the Type alone, as with a focusing click
    rec = Recording().click(4).click(4).event("dblclick", 4, x=10, y=10).type(4, "ann")
    assert actions(rec) == [Type(ref=4, text="ann")]
    rec = Recording().click(2).click(2).event("dblclick", 2, x=10, y=10)
    assert actions(rec) == [Unresolved(reason="double-click on non-leaf <div>", ref=2)]


class TimeRecording(Recording):
    """The login page with its username field (ref 4) made an <input type=time>."""

    def _dom(self, target: int | None) -> dict:
        dom = super()._dom(target)
        dom["children"][0]["children"][1]["tag"] = "INPUT_time"
        return dom


def test_segment_keys_on_a_time_input_are_typing_that_takes_the_value_the_field_took() -> None:
    rec = TimeRecording().click(4)
    rec.key(4, 38, effect=lambda: rec._set(4, "01:00"))  # ArrowUp steps the hours
    rec.key(4, 9).key(4, 39)  # Tab, ArrowRight: to the minutes
    rec.key(4, 40, effect=lambda: rec._set(4, "01:59"))  # ArrowDown steps them
    rec.key(4, 13).click(7)  # Enter is a key of its own there too
    assert actions(rec) == [Type(ref=4, text="01:59"), Press(ref=4, key="Enter"), Click(ref=7)]


def test_clicks_with_no_target_are_dropped_and_other_hotkeys_stay_unresolved() -> None:
    rec = Recording().click(None).type(4, "ann").key(4, 65, modifier=17).click(7)
    got = actions(rec)
    assert got[0] == Type(ref=4, text="ann")
    assert got[1] == Unresolved(reason="hotkey Ctrl+A", ref=4)
    assert got[2] == Click(ref=7)


def test_non_leaf_target_is_unresolved_and_returning_to_a_field_continues_its_text() -> None:
    rec = Recording().type(4, "an").click(2).type(4, "n")
    got = actions(rec)
    assert got[1] == Unresolved(reason="click on non-leaf <div>", ref=2)
    assert got[2] == Type(ref=4, text="ann")  # our Type replaces the content: old text + new keys


def test_dom_conversion_flattens_tags_colours_text_and_checkbox_state() -> None:
    tree = {"tag": "BODY", "ref": 1, "left": 0, "top": 0, "width": 100, "height": 100, "bgColor": "rgb(255, 0, 0)",
            "fgColor": "rgba(0, 0, 255, 0.5)", "id": "", "classes": "a  b", "children": [
                {"tag": "INPUT_checkbox", "ref": 2, "left": 0, "top": 0, "width": 5, "height": 5, "value": True,
                 "text": "", "children": [], "recordingTarget": True},
                {"tag": "SPAN", "ref": 3, "left": 0, "top": 0, "width": 5, "height": 5, "children": [
                    {"tag": "t", "ref": -1, "left": 0, "top": 0, "width": 5, "height": 5, "text": "Hi", "children": []}]},
                {"tag": "DIV", "ref": 2, "left": 0, "top": 0, "width": 5, "height": 5, "text": "dup", "children": []},
            ]}
    elements, target = convert_dom_tree(tree)
    body, box, span, dup = elements
    assert (body.tag, body.depth, body.is_leaf, body.classes) == ("body", 1, False, ("a", "b"))
    assert body.bg_color == (1.0, 0.0, 0.0, 1.0) and body.fg_color == (0.0, 0.0, 1.0, 0.5)
    assert (box.tag, box.checked, box.value, box.parent, box.depth, target) == ("input_checkbox", True, None, 1, 2, 2)
    assert (span.text, span.is_leaf) == ("Hi", True)  # children that are all text pseudo-elements fold in
    assert dup.ref == DUPLICATE_REF_BASE + 21 and dup.text == "dup"
    assert parse_color("transparent", (0.0, 0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0, 0.0)


def test_goal_fields_come_from_the_extractor_and_reward_is_kept_for_failures() -> None:
    demo = convert_recording(Recording().click(7).raw(reward=-1.0), "login-user", PATH)
    assert demo.goal.fields == {"username": "ann", "password": "pw"}
    assert demo.reward == -1.0 and not demo.success
    assert demo.task == "miniwob:login-user" and demo.provenance.source == str(PATH)
    assert demo.final_observation is not None


def test_unknown_task_and_empty_recording_are_clear_errors(tmp_path: Path) -> None:
    bad = tmp_path / "no-such-task" / "no-such-task_1.json"
    bad.parent.mkdir()
    bad.write_text(json.dumps(Recording().click(7).raw()))
    with pytest.raises(UnknownTaskError, match="no-such-task"):
        import_miniwob_file(bad)
    with pytest.raises(EmptyDemoError, match="no actions"):
        convert_recording(Recording().click(None).raw(), "login-user", PATH)


def test_import_dir_writes_loadable_demos_and_reports_bad_files(tmp_path: Path) -> None:
    src = tmp_path / "src"
    (src / "login-user").mkdir(parents=True)
    (src / "login-user" / "login-user_good.json").write_text((FIXTURES / "login-user" / "login-user_handmade1.json").read_text())
    (src / "login-user" / "login-user_broken.json").write_text("{not json")
    report = import_miniwob_dir(src, tmp_path / "out")
    assert report.files == 2 and len(report.imported) == 1
    assert [e.path.name for e in report.errors] == ["login-user_broken.json"]
    demo = load_demo(report.imported[0].destination)
    assert [s.action for s in demo.steps] == [Type(ref=4, text="ann"), Type(ref=6, text="pw"), Click(ref=7)]


# --- hostile input: one bad file never stops an import -------------------------------------------------------

ROOT = Path(__file__).parents[1]


def webagent(*args: str | Path) -> tuple[int, str]:
    """Run the CLI as a user does; its output must be UTF-8 text whatever the file names (strict decoding)."""
    result = subprocess.run([sys.executable, "-m", "webagent.cli.main", *map(str, args)], capture_output=True,
                            timeout=120, cwd=ROOT)
    return result.returncode, (result.stdout + result.stderr).decode("utf-8")


def webagent_in_process(*args: str | Path) -> tuple[int, str]:
    """The CLI through typer's runner: the same commands, without starting a Python per call."""
    result = CliRunner().invoke(app, [str(a) for a in args])
    return result.exit_code, result.output


def good_raw() -> dict:
    return Recording().click(4).type(4, "ann").click(7).raw()


def _states_ints(raw: dict) -> None:
    raw["states"] = [1, 2]


def _action_string(raw: dict) -> None:
    raw["states"][1]["action"] = "mousedown"


def _ref_not_a_number(raw: dict) -> None:
    raw["states"][1]["dom"]["children"][0]["ref"] = "two"


def _node_without_tag(raw: dict) -> None:
    del raw["states"][1]["dom"]["children"][0]["children"][1]["tag"]


def _key_code_string(raw: dict) -> None:
    next(s for s in raw["states"] if s["action"] and s["action"]["type"] == "keydown")["action"]["keyCode"] = "A"


def _char_code_not_a_character(raw: dict) -> None:
    next(s for s in raw["states"] if s["action"] and s["action"]["type"] == "keypress")["action"]["charCode"] = 2**40


def _children_not_a_list(raw: dict) -> None:
    raw["states"][1]["dom"]["children"] = 5


def _box_not_finite(raw: dict) -> None:
    raw["states"][1]["dom"]["left"] = float("nan")


def _dom_nested_too_deep(raw: dict) -> None:
    node = raw["states"][1]["dom"]
    for ref in range(100, 400):
        child = {"tag": "DIV", "ref": ref, "children": []}
        node["children"] = [child]
        node = child


@pytest.mark.parametrize(("mutate", "reason"), [
    (_states_ints, "states[0] should be an object, found int"),
    (_action_string, "states[1].action should be an object or null, found str"),
    (_ref_not_a_number, "states[1].dom: DOM node <DIV>: 'ref' should be an integer, found str"),
    (_node_without_tag, "'tag' should be a string, found null"),
    (_key_code_string, "keyCode should be a character code, found 'A'"),
    (_char_code_not_a_character, "charCode should be a character code"),
    (_children_not_a_list, "DOM node ref 1: 'children' should be a list, found int"),
    (_box_not_finite, "'left' should be a finite number, found nan"),
    (_dom_nested_too_deep, "DOM nested deeper than"),
])
def test_a_recording_of_the_wrong_shape_is_a_named_error_and_the_rest_import(tmp_path: Path, mutate, reason: str) -> None:
    src = tmp_path / "src" / "login-user"
    src.mkdir(parents=True)
    (src / "login-user_good.json").write_text(json.dumps(good_raw()))
    bad = good_raw()
    mutate(bad)
    (src / "login-user_bad.json").write_text(json.dumps(bad))
    report = import_miniwob_dir(tmp_path / "src", tmp_path / "out")
    assert [f.source.name for f in report.imported] == ["login-user_good.json"]
    (error,) = report.errors
    assert isinstance(error, DemoSchemaError) and error.path == src / "login-user_bad.json"
    assert reason in error.reason and str(error).startswith(f"{src / 'login-user_bad.json'}: ")


def test_the_cli_import_goes_on_past_a_malformed_recording(tmp_path: Path) -> None:
    src = tmp_path / "src" / "login-user"
    src.mkdir(parents=True)
    bad = good_raw()
    _action_string(bad)
    (src / "login-user_1bad.json").write_text(json.dumps(bad))
    (src / "login-user_2good.json").write_text(json.dumps(good_raw()))
    code, out = webagent("demos", "import-miniwob", tmp_path / "src", tmp_path / "out")
    assert code == 0, out
    assert "imported 1 of 2 files" in out and "login-user_1bad.json: states[1].action should be an object" in out
    assert (tmp_path / "out" / "login-user" / "login-user_2good.json.gz").is_file()


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_a_reward_that_is_not_a_finite_number_is_an_error_never_a_success(tmp_path: Path, value: float) -> None:
    src = tmp_path / "src" / "login-user"
    src.mkdir(parents=True)
    raw = good_raw()
    raw["rawReward"] = value
    (src / "login-user_nan.json").write_text(json.dumps(raw))  # json writes the NaN / Infinity tokens
    (src / "login-user_good.json").write_text(json.dumps(good_raw()))
    report = import_miniwob_dir(tmp_path / "src", tmp_path / "out")
    assert [e.reason for e in report.errors] == [f"'rawReward' is {value}, not a finite number"]
    # training takes a demo without a reward for a success: the NaN one must not be among them
    selection = select_demos(src)
    assert [Path(f).name for f in selection.files] == ["login-user_good.json"]
    assert selection.skipped == [f"login-user_nan.json: 'rawReward' is {value}, not a finite number"]


def test_a_reward_of_the_wrong_type_is_an_error() -> None:
    for value in ("lots", True, [1]):
        with pytest.raises(DemoSchemaError, match="'rawReward' should be a number"):
            convert_recording({**good_raw(), "rawReward": value}, "login-user", PATH)


def test_file_names_that_are_not_utf8_are_imported_and_reported_printably(tmp_path: Path) -> None:
    src = os.fsencode(tmp_path / "src" / "login-user")
    os.makedirs(src)
    with open(src + b"/login-user_good\xff.json", "w") as f:
        f.write(json.dumps(good_raw()))
    with open(src + b"/login-user_broken\xfe.json", "w") as f:
        f.write("{not json")
    code, out = webagent("demos", "import-miniwob", tmp_path / "src", tmp_path / "out")
    assert code == 0, out
    assert "imported 1 of 2 files" in out
    assert "login-user_broken\\xfe.json: invalid JSON" in out  # the name's bytes, escaped
    written = os.fsencode(tmp_path / "out" / "login-user") + b"/login-user_good\xff.json.gz"
    assert os.path.isfile(written)  # the demo keeps the recording's name, bytes and all
    demo = load_demo(os.fsdecode(written))
    assert demo.provenance.source.endswith("login-user_good\\xff.json")
    code, out = webagent("demos", "validate", tmp_path / "out")
    assert code == 0 and "1 demos (1 successful)" in out, out


def test_an_import_into_its_own_folder_or_one_inside_it_is_refused(tmp_path: Path) -> None:
    src = tmp_path / "src" / "login-user"
    src.mkdir(parents=True)
    raw = src / "login-user_1.json.gz"
    raw.write_bytes(gzip.compress(json.dumps(good_raw()).encode()))
    before = raw.read_bytes()
    for dst in (tmp_path / "src", tmp_path / "src" / "login-user", tmp_path / "src" / "out"):
        code, out = webagent_in_process("demos", "import-miniwob", tmp_path / "src", dst)
        assert code != 0 and "error:" in out, out
        assert ("is the input folder" in out) or ("inside the input folder" in out), out
    with pytest.raises(ImportTargetError, match="is the input folder"):
        import_miniwob_dir(tmp_path / "src", tmp_path / "src")
    assert raw.read_bytes() == before  # the raw recording is untouched
    assert sorted(p.name for p in (tmp_path / "src").rglob("*")) == ["login-user", "login-user_1.json.gz"]


def test_an_import_never_overwrites_an_existing_file(tmp_path: Path) -> None:
    src = tmp_path / "src" / "login-user"
    src.mkdir(parents=True)
    (src / "login-user_1.json").write_text(json.dumps(good_raw()))
    (src / "login-user_1.json.gz").write_bytes(gzip.compress(json.dumps(good_raw()).encode()))  # same destination
    (src / "login-user_2.json").write_text(json.dumps(good_raw()))
    kept = tmp_path / "out" / "login-user" / "login-user_2.json.gz"
    kept.parent.mkdir(parents=True)
    kept.write_bytes(b"an earlier import's file")
    report = import_miniwob_dir(tmp_path / "src", tmp_path / "out")
    assert [f.source.name for f in report.imported] == ["login-user_1.json"]
    assert sorted(type(e).__name__ for e in report.errors) == ["DemoExistsError", "DemoExistsError"]
    assert {e.path.name for e in report.errors} == {"login-user_1.json.gz", "login-user_2.json"}
    assert all("already exists" in e.reason for e in report.errors)
    assert kept.read_bytes() == b"an earlier import's file"
    assert not [p for p in kept.parent.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_an_import_that_imports_nothing_exits_non_zero(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    code, out = webagent_in_process("demos", "import-miniwob", tmp_path / "empty", tmp_path / "out")
    assert code == 1 and "nothing imported" in out and "no .json / .json.gz files" in out, out
    (tmp_path / "bad" / "login-user").mkdir(parents=True)
    (tmp_path / "bad" / "login-user" / "login-user_1.json").write_text("[]")
    code, out = webagent_in_process("demos", "import-miniwob", tmp_path / "bad", tmp_path / "out")
    assert code == 1 and "nothing imported" in out and "all 1 files failed" in out, out
    code, out = webagent_in_process("demos", "import-miniwob", tmp_path / "missing", tmp_path / "out")
    assert code == 1 and "not a directory" in out and "Traceback" not in out, out


def test_folders_named_like_demos_and_symlink_loops_are_reported(tmp_path: Path) -> None:
    src = tmp_path / "src" / "login-user"
    src.mkdir(parents=True)
    (src / "login-user_1.json").write_text(json.dumps(good_raw()))
    (src / "login-user_2.json").mkdir()  # a folder, not a recording
    (src / "loop").symlink_to(src)  # a folder that contains itself
    (src / "self.json").symlink_to(src / "self.json")  # a link to itself
    report = import_miniwob_dir(tmp_path / "src", tmp_path / "out")
    assert len(report.imported) == 1 and not report.errors
    skipped = {s.path.name: s.reason for s in report.skipped}
    assert skipped.keys() == {"login-user_2.json", "loop", "self.json"}
    assert "a folder named like a demo file" in skipped["login-user_2.json"]
    assert "symlink loop" in skipped["loop"] and "symlink loop" in skipped["self.json"]
    code, out = webagent_in_process("demos", "import-miniwob", tmp_path / "src", tmp_path / "out2")
    assert code == 0 and "imported 1 of 1 files" in out and "3 paths skipped" in out, out
    assert out.count("WARNING skipped") == 3 and f"WARNING skipped {src / 'loop'}: symlink loop" in out


def test_demos_show_and_validate_read_raw_recordings_as_training_does(tmp_path: Path) -> None:
    """`webagent demos show DIR` on raw MiniWoB++ recordings (what `train --demos` and `workflows` take) imports
    them on the fly instead of calling each file an error; a broken file is still named with its reason."""
    folder = tmp_path / "login-user"
    folder.mkdir()
    (folder / "login-user_good.json").write_text((FIXTURES / "login-user" / "login-user_handmade1.json").read_text())
    (folder / "login-user_broken.json").write_text("{not json")
    shown = subprocess.run([sys.executable, "-m", "webagent.cli.main", "demos", "show", str(folder)],
                           capture_output=True, text=True, timeout=120)
    assert "task: miniwob:login-user" in shown.stdout and "1. " in shown.stdout, shown.stdout + shown.stderr
    assert "login-user_broken.json" in shown.stdout and "raw MiniWoB++ recording" not in shown.stdout
    report = validate_dir(folder)
    assert len(report.demos) == 1 and [e.path.name for e in report.errors] == ["login-user_broken.json"]
