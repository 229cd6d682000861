"""AsyncWebEnv step semantics, EnvPool concurrency and the Gymnasium-style sync WebEnv."""

from __future__ import annotations

import time

import pytest

from tests.solvers import SOLVERS
from webagent.core import Click, InvalidActionError, Terminate, Type
from webagent.tasks import AsyncWebEnv, EnvPool, EnvStateError, rollout
from webagent.tasks.env import TRUNCATED_REWARD

pytestmark = pytest.mark.browser


def test_step_semantics(run, browser):
    env = run(AsyncWebEnv.create("miniwob:click-button", browser=browser, max_steps=2))
    try:
        obs, info = run(env.reset(seed=0))
        assert info["max_time_s"] == 10.0
        with pytest.raises(InvalidActionError):
            run(env.step(Click(ref=12345)))
        with pytest.raises(InvalidActionError):
            run(env.step(Type(ref=obs.leaves()[0].ref, text="x")))
        wrong = next(e for e in obs.elements if e.tag == "button" and e.text != obs.goal.fields["target"])
        # a wrong click ends the episode with the page's raw -1
        _, reward, terminated, truncated, info = run(env.step(Click(ref=wrong.ref)))
        assert (reward, terminated, truncated) == (-1.0, True, False)
        with pytest.raises(EnvStateError):
            run(env.step(Click(ref=wrong.ref)))
        # Terminate before the task is done: -1, terminated
        run(env.reset(seed=0))
        _, reward, terminated, _, info = run(env.step(Terminate()))
        assert (reward, terminated) == (-1.0, True) and "before" in info["reason"]
        # truncation after max_steps actions that do not finish the task
        obs, _ = run(env.reset(seed=0))
        body_text = next(e for e in obs.elements if e.id == "area")
        for step in range(2):
            _, reward, terminated, truncated, _ = run(env.step(Click(ref=body_text.ref)))
        assert (reward, terminated, truncated) == (TRUNCATED_REWARD, False, True)  # what rollout() records
    finally:
        run(env.close())


def test_pool_runs_episodes_concurrently(run, browser):
    pool = run(EnvPool.create("miniwob:click-checkboxes", n_pages=3, browser=browser))
    seen = []
    try:
        episodes = run(pool.run(SOLVERS["click-checkboxes"], seeds=list(range(6)), on_episode=seen.append))
    finally:
        run(pool.close())
    assert [e.seed for e in episodes] == list(range(6)) and len(seen) == 6
    assert all(e.reward == 1.0 for e in episodes)
    assert browser.is_connected()  # the pool does not close a browser it was given


def test_sync_gym_env():
    from webagent.tasks import WebEnv

    env = WebEnv("miniwob:click-button")
    try:
        obs, info = env.reset(seed=4)
        target = next(e for e in obs.elements if e.tag == "button" and e.text == obs.goal.fields["target"])
        _, reward, terminated, truncated, _ = env.step(Click(ref=target.ref))
        assert (reward, terminated, truncated) == (1.0, True, False)
    finally:
        env.close()


def test_a_target_that_vanishes_ends_the_episode_as_a_failure(run, browser, local_url):
    """rollout() records an action the page made impossible as the episode's failure instead of raising."""
    class ArmThenClickVictim:
        def act(self, obs):
            by_id = {e.id: e for e in obs.elements}
            if obs.step == 0:
                return Click(ref=by_id["arm"].ref)
            time.sleep(2.0)  # meanwhile the page removes the victim the observation still shows
            return Click(ref=by_id["victim"].ref)

    env = run(AsyncWebEnv.create(local_url("vanishing.html"), browser=browser, max_steps=3, success="false"))
    try:
        episode = run(rollout(env, ArmThenClickVictim()))
    finally:
        run(env.close())
    assert episode.reward == -1.0 and len(episode.steps) == 2
    assert episode.reason.startswith("action failed:") and "removed" in episode.reason
