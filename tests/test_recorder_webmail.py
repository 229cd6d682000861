"""The webmail demos recorded by examples/webmail/record_demos.py: valid files, goals the page drew, typed text
equal to the goal's fields, and one replayed on the real app to the recorded reward."""

from __future__ import annotations

from pathlib import Path

import pytest

from webagent.core import Type
from webagent.demos import load_demo_dir
from webagent.demos.replay import StepStatus, replay

WEBMAIL = Path(__file__).parents[1] / "examples" / "webmail"
TYPED_FIELD = {"forward": "to", "reply": "message"}


def test_recorded_webmail_demos_are_valid():
    demos, errors = load_demo_dir(WEBMAIL / "demos")
    assert not errors
    tasks = [d.goal.fields["task"] for d in demos]
    assert tasks.count("forward") >= 10 and tasks.count("reply") >= 3
    assert tasks.count("delete") >= 2 and tasks.count("star") >= 2
    for demo in demos:
        assert demo.success and demo.provenance.seed is not None
        assert demo.task == "site:examples/webmail/task.json"
        typed = [s.action.text for s in demo.steps if isinstance(s.action, Type)]
        field = TYPED_FIELD.get(demo.goal.fields["task"])
        assert typed == ([demo.goal.fields[field]] if field else [])


@pytest.mark.browser
def test_a_webmail_demo_replays_on_the_app(run, browser):
    demos, _ = load_demo_dir(WEBMAIL / "demos")
    demo = next(d for d in demos if d.goal.fields["task"] == "forward")
    url = (WEBMAIL / "index.html").resolve().as_uri() + f"?seed={demo.provenance.seed}&split=train"
    result = run(replay(demo, browser=browser, url=url, success="webmail.check(webmail.goal('forward'))"))
    assert [s.status for s in result.steps] == [StepStatus.OK] * len(demo.steps)
    assert result.reward == 1.0 and result.reproduced


@pytest.mark.browser
def test_webmail_demos_replay_through_their_site_task(run, browser, monkeypatch):
    monkeypatch.chdir(WEBMAIL.parents[1])  # the demos name their task relative to the repository root
    demos, _ = load_demo_dir(WEBMAIL / "demos")
    for kind in ("reply", "star"):
        demo = next(d for d in demos if d.goal.fields["task"] == kind)
        result = run(replay(demo, browser=browser))
        assert result.goal_matches and result.reproduced and result.reward == 1.0, result.lines()
