"""Event parsing of raw MiniWoB++ recordings, on small recordings of our own making (no shared data needed)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.demo_raw_builder import Recording
from webagent.core import Click, Type
from webagent.demos.errors import EmptyDemoError, UnknownTaskError
from webagent.demos.format import Unresolved
from webagent.demos.io import load_demo
from webagent.demos.miniwob_dom import DUPLICATE_REF_BASE, convert_dom_tree, parse_color
from webagent.demos.miniwob_import import convert_recording, import_miniwob_dir, import_miniwob_file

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


def test_tab_ctrl_c_capslock_and_dblclick_are_dropped() -> None:
    rec = Recording().type(4, "ann").key(4, 9).key(4, 67, modifier=17).key(4, 20)
    rec.click(7).event("dblclick", 7, x=1, y=1)
    assert actions(rec) == [Type(ref=4, text="ann"), Click(ref=7)]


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
