"""Replaying recorded demos on real Chromium: a seeded MiniWoB episode comes back with the same reward; a
modified page is reported step by step (refs re-resolved when only they changed, divergence where the element
is gone)."""

from __future__ import annotations

import pytest

from tests.test_recorder import FORM_SUCCESS, click_checkboxes, login_user, record_form, record_miniwob
from webagent.demos import ReplayError, Unresolved, save_demo
from webagent.demos.replay import ReplayConfig, StepStatus, replay, replay_file

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def login_demo(run, browser):
    return run(record_miniwob(browser, "login-user", 3, login_user))[0]


@pytest.fixture(scope="module")
def form_demo(run, browser, local_url):
    return run(record_form(browser, local_url("form_signup.html")))[0]


@pytest.mark.parametrize(("task", "seed", "script"), [("login-user", 3, login_user),
                                                      ("click-checkboxes", 5, click_checkboxes)])
def test_seeded_miniwob_episode_replays_to_the_same_reward(run, browser, task, seed, script):
    demo, _ = run(record_miniwob(browser, task, seed, script))
    result = run(replay(demo, browser=browser))
    assert result.goal_matches
    assert [s.status for s in result.steps] == [StepStatus.OK] * len(demo.steps)
    assert [s.executed for s in result.steps] == [s.action for s in demo.steps]
    assert result.reward == demo.reward == 1.0 and result.reproduced


def test_another_seed_is_a_different_episode(run, browser, login_demo):
    demo = login_demo
    other = demo.model_copy(update={"provenance": demo.provenance.model_copy(update={"seed": 4})})
    result = run(replay(other, browser=browser))
    assert not result.goal_matches
    assert result.reward == -1.0 and not result.reproduced  # the old credentials, typed into the new problem


def test_static_page_replays_and_reports_refs_that_moved(run, browser, local_url, form_demo, tmp_path):
    url, demo = local_url("form_signup.html"), form_demo
    path = save_demo(demo, tmp_path / "form.json.gz")
    same = run(replay_file(path, browser=browser, success=FORM_SUCCESS))
    expected = [StepStatus.SKIPPED if isinstance(s.action, Unresolved) else StepStatus.OK for s in demo.steps]
    assert [s.status for s in same.steps] == expected and same.reward == 1.0 and same.reproduced

    # A banner before the form shifts every ref: each target is found again by tag, text and id.
    moved = run(replay(demo, browser=browser, url=url + "?variant=extra", success=FORM_SUCCESS))
    acted = [s for s in moved.steps if s.status is not StepStatus.SKIPPED]
    assert {s.status for s in acted} == {StepStatus.RE_RESOLVED}
    assert all(s.executed.ref == s.recorded.ref + 1 for s in acted)
    assert moved.reward == 1.0 and moved.diverged_at is None


def test_modified_page_diverges_at_the_right_step(run, browser, local_url, form_demo):
    url, demo = local_url("form_signup.html"), form_demo
    create = next(i for i, s in enumerate(demo.steps) if s.observation.element(s.action.ref).text == "Create account")
    result = run(replay(demo, browser=browser, url=url + "?variant=renamed", success=FORM_SUCCESS,
                        config=ReplayConfig(settle_timeout_s=0.2)))
    assert result.diverged_at == create == len(demo.steps) - 1
    step = result.steps[create]
    assert step.executed is None and "Register" in step.reason and "Create account" in step.reason
    assert all(s.status in (StepStatus.OK, StepStatus.SKIPPED) for s in result.steps[:create])
    assert result.reward == -1.0 and not result.reproduced


def test_unreplayable_demos_raise_replay_error(run, browser, login_demo):
    demo = login_demo
    unseeded = demo.model_copy(update={"provenance": demo.provenance.model_copy(update={"seed": None})})
    with pytest.raises(ReplayError, match="seed"):
        run(replay(unseeded, browser=browser))
    with pytest.raises(ReplayError, match="neither miniwob"):
        run(replay(demo.model_copy(update={"task": "webmail/index.html"}), browser=browser))
