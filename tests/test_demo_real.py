"""The importer on real MiniWoB++ human recordings from the shared folder (skipped when it is absent)."""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path

import pytest

from webagent.core import Click, DoubleClick, Press, Type
from webagent.demos.io import demo_files
from webagent.demos.miniwob_import import import_miniwob_file

SHARED = Path(os.environ.get("WEBAGENT_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
SECOND_TURK = SHARED / "demos" / "miniwob" / "2017-10-16_second-turk"

pytestmark = pytest.mark.skipif(not SECOND_TURK.is_dir(), reason=f"shared demos not found at {SECOND_TURK}")


@pytest.mark.parametrize("task", ["login-user", "click-checkboxes", "enter-time", "use-autocomplete-nodelay"])
def test_successful_demos_agree_with_their_own_snapshots(task: str) -> None:
    files = demo_files(SECOND_TURK / task)[:8]
    assert files
    for path in files:
        demo = import_miniwob_file(path)
        states = demo.states()
        for i, step in enumerate(demo.steps):
            if isinstance(step.action, Click):
                target = step.observation.element(step.action.ref)
                assert target is not None and target.is_leaf, f"{path} step {i}"
            elif isinstance(step.action, Type) and demo.reward and demo.reward >= 1:
                assert states[i + 1].element(step.action.ref).value == step.action.text, f"{path} step {i}"


def test_login_user_types_the_goal_fields() -> None:
    demo = import_miniwob_file(demo_files(SECOND_TURK / "login-user")[0])
    typed = {s.action.text for s in demo.steps if isinstance(s.action, Type)}
    assert typed == {demo.goal.fields["username"], demo.goal.fields["password"]}


def _raw_events(path: Path, kind: str, key_code: int | None = None) -> int:
    """How many ``kind`` events (with ``key_code``) a raw recording logged (each once, before its handlers ran)."""
    states = json.loads(gzip.open(path).read())["states"]
    return sum(1 for s in states if (a := s.get("action")) and a.get("type") == kind and a.get("timing") == 1
               and (key_code is None or a.get("keyCode") == key_code))


def test_enter_after_typing_is_a_press_on_the_field_typed_into() -> None:
    path = SECOND_TURK / "email-inbox-forward-nl" / "email-inbox-forward-nl_3EF8EXOTT2PF6KJBZYYJBMGSWGW1JN_d2.json.gz"
    assert _raw_events(path, "keydown", 13) == 1
    actions = [s.action for s in import_miniwob_file(path).steps]
    enter = next(i for i, a in enumerate(actions) if isinstance(a, Press))
    assert actions[enter] == Press(ref=actions[enter - 1].ref, key="Enter")
    assert isinstance(actions[enter - 1], Type) and actions[enter - 1].text == "Ethelin"


def test_a_double_click_on_the_spinner_is_one_double_click() -> None:
    path = SECOND_TURK / "use-spinner" / "use-spinner_37WLF8U1WQK5OQQQNPAC7X7MJ7N6KI_d3.json.gz"
    assert _raw_events(path, "dblclick") == 1 and _raw_events(path, "click") == 4
    demo = import_miniwob_file(path)
    assert [type(s.action) for s in demo.steps] == [DoubleClick, Click, Click]
    up = demo.steps[0].observation.element(demo.steps[0].action.ref)
    assert up is not None and up.is_leaf and demo.steps[1].action.ref == up.ref  # then one more click on it
