"""The importer on real MiniWoB++ human recordings from the shared folder (skipped when it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from webagent.core import Click, Type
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
