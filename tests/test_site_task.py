"""Site tasks from a JSON spec, on our example webmail app in real Chromium."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.solvers import SOLVERS
from webagent.core import Click, Goal
from webagent.tasks import AsyncWebEnv, rollout
from webagent.tasks.site import SiteSpec, SiteSpecError

WEBMAIL = Path(__file__).parents[1] / "examples" / "webmail" / "task.json"
SPEC = f"site:{WEBMAIL}"


@pytest.fixture
def env(run, browser):
    instance = run(AsyncWebEnv.create(SPEC, browser=browser, max_steps=8))
    yield instance
    run(instance.close())


def test_seeded_goals_repeat_and_carry_fields(run, env) -> None:
    first, _ = run(env.reset(5, {"split": "train"}))
    again, _ = run(env.reset(5, {"split": "train"}))
    other, _ = run(env.reset(6, {"split": "train"}))
    assert first.goal == again.goal
    assert first.goal.fields["task"] in {"forward", "reply", "delete", "star"}
    assert first.goal.utterance and "by" in first.goal.fields
    assert (first.goal, [e.text for e in first.elements]) != (other.goal, [e.text for e in other.elements])


def test_scripted_user_succeeds_on_seeded_inboxes(run, env) -> None:
    solver = SOLVERS["site:webmail"]
    episodes = [run(rollout(env, solver, seed=seed, split="test", rng=np.random.default_rng(seed))) for seed in range(6)]
    assert [e.reward for e in episodes] == [1.0] * 6, [e.reason for e in episodes]


def test_wrong_action_ends_the_episode_with_failure(run, env) -> None:
    obs, _ = run(env.reset(None))  # the default inbox: Bob, Carol, Dan, Eve, Grace
    by = obs.goal.fields["by"]
    other = next(e for e in obs.leaves() if "sender" in e.classes and e.text != by)
    obs, *_ = run(env.step(Click(ref=other.ref)))
    delete = next(e for e in obs.leaves() if e.id == "delete")
    _, reward, terminated, _, info = run(env.step(Click(ref=delete.ref)))
    assert (reward, terminated) == (-1.0, True)
    assert info["reason"] == f"deleted {other.text}'s message (not the goal)"


def test_a_users_language_goal_gets_its_fields_from_the_site(run, browser) -> None:
    goal = Goal(utterance="Forward Bob's message to Alice")
    env = run(AsyncWebEnv.create(SPEC, browser=browser, goal=goal))
    try:
        obs, _ = run(env.reset(None))
        assert obs.goal.fields == {"task": "forward", "by": "Bob", "to": "Alice"}
        episode = run(rollout(env, SOLVERS["site:webmail"], rng=np.random.default_rng(0)))
        assert episode.success
        assert run(env.page.evaluate("() => webmail.describe()")) == "forwarded Bob's message to Alice"
    finally:
        run(env.close())


def test_bad_specs_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(SiteSpecError, match="no such site spec"):
        SiteSpec.load(tmp_path / "missing.json")
    bad = tmp_path / "task.json"
    bad.write_text(json.dumps({"name": "x", "root": ".", "success": "true", "colour": "red"}))
    with pytest.raises(SiteSpecError, match="invalid site spec"):
        SiteSpec.load(bad)
    bad.write_text(json.dumps({"name": "x", "root": "nowhere", "success": "true"}))
    with pytest.raises(SiteSpecError, match="is not a folder"):
        SiteSpec.load(bad)
