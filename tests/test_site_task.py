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


# A site with a link off it: the link's host never resolves (.invalid), so offline or not the browser lands on
# its error page (chrome-error://) if it gets that far. The seed says whether the goal is to leave or to stay.
LINKY_HTML = """<!doctype html><html><body>
<a id="away" href="http://unreachable.invalid/">Somewhere else</a> <button id="stay">Stay here</button>
<script>
const seed = Number(new URLSearchParams(location.search).get('seed') || 0);
const target = seed % 2 ? 'stay' : 'away';
window.site = {pressed: false, goal: () => ({utterance: 'Click ' + target, fields: {target, note: null}})};
document.getElementById('stay').onclick = () => { window.site.pressed = true; };
</script></body></html>"""


@pytest.fixture
def linky(tmp_path: Path) -> str:
    (tmp_path / "index.html").write_text(LINKY_HTML)
    (tmp_path / "task.json").write_text(json.dumps({
        "name": "linky", "root": ".", "seeded_url": "index.html?seed={seed}", "goal": "site.goal()",
        "success": "site.pressed", "max_steps": 3}))
    return f"site:{tmp_path / 'task.json'}"


def _click_target(goal: Goal, obs) -> Click:  # noqa: ANN001
    return Click(ref=next(e for e in obs.elements if e.id == goal.fields["target"]).ref)


def test_a_null_goal_field_is_left_out_not_made_the_string_none(run, browser, linky: str) -> None:
    env = run(AsyncWebEnv.create(linky, browser=browser))
    try:
        obs, _ = run(env.reset(1))
        assert obs.goal.fields == {"target": "stay"}
    finally:
        run(env.close())


def test_leaving_the_site_fails_the_episode_and_training_goes_on(run, browser, linky: str) -> None:
    from tests.solvers import Solver
    from webagent.tasks import EnvPool

    env = run(AsyncWebEnv.create(linky, browser=browser))
    try:
        obs, _ = run(env.reset(0))
        _, reward, terminated, truncated, info = run(env.step(_click_target(obs.goal, obs)))
        assert (reward, terminated, truncated) == (-1.0, True, False)
        assert info["reason"].startswith("left the site"), info["reason"]
    finally:
        run(env.close())
    pool = run(EnvPool.create(linky, n_pages=1, browser=browser, max_steps=3))
    try:  # a training-style loop: episodes that leave and episodes that succeed, one after another on one page
        episodes = run(pool.run(Solver(_click_target), seeds=[0, 1, 2, 3, 4, 5]))
    finally:
        run(pool.close())
    assert [e.reward for e in episodes] == [-1.0, 1.0] * 3, [e.reason for e in episodes]
    assert all(e.reason.startswith("left the site") for e in episodes[::2])


def test_recorder_opens_a_site_task(run, browser) -> None:
    from webagent.demos.recorder import Recorder

    recorder = run(Recorder.open(SPEC, browser=browser, headless=True))
    try:
        goal = run(recorder.start(3))
        assert goal.fields["task"] in {"forward", "reply", "delete", "star"}
    finally:
        run(recorder.close())


def test_pages_of_a_family_from_a_glob_and_picked_by_name(tmp_path: Path) -> None:
    from webagent.tasks.site import split_site_ref

    for name in ("alpha", "beta", "gamma"):
        (tmp_path / "apps" / name).mkdir(parents=True)
        (tmp_path / "apps" / name / "index.html").write_text(f"<p>{name}</p>")
    (tmp_path / "apps" / "notes").mkdir()  # no index.html: not a page
    path = tmp_path / "family.json"
    path.write_text(json.dumps({"name": "family", "pages": {"glob": "apps/*/index.html"},
                                "excluded_pages": {"gamma": "broken here"}, "success": "true"}))
    spec = SiteSpec.load(path)
    assert spec.pages == {"alpha": "apps/alpha/index.html", "beta": "apps/beta/index.html"}
    assert spec.page_names() == ["alpha", "beta"] and spec.page_names(["beta"]) == ["beta"]
    with pytest.raises(SiteSpecError, match="no page 'gamma'"):
        spec.page_names(["gamma"])
    assert split_site_ref(f"site:{path}#alpha, beta") == (str(path), ["alpha", "beta"])
    assert split_site_ref(f"site:{path}") == (str(path), None)
    path.write_text(json.dumps({"name": "family", "pages": {"glob": "apps/*/*.html"}, "success": "true"}))
    with pytest.raises(SiteSpecError, match="exactly one path segment"):
        SiteSpec.load(path)
