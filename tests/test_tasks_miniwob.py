"""MiniWoB tasks through our env: scripted solvers reach +1, goals carry fields/utterances, seeds reproduce."""

from __future__ import annotations

import pytest

from tests.solvers import SOLVERS
from webagent.tasks import AsyncWebEnv, list_miniwob_tasks, rollout

pytestmark = pytest.mark.browser

SEEDS = range(5)


@pytest.mark.parametrize("task", ["login-user", "click-checkboxes", "enter-text", "click-dialog",
                                  "email-inbox-forward-nl"])
def test_scripted_solver_succeeds(run, browser, task):
    env = run(AsyncWebEnv.create(f"miniwob:{task}", browser=browser))
    try:
        episodes = [run(rollout(env, SOLVERS[task], seed=seed, split="train")) for seed in SEEDS]
    finally:
        run(env.close())
    assert [e.reward for e in episodes] == [1.0] * len(SEEDS), [e.reason for e in episodes]
    assert all(e.steps and e.steps[0].observation.goal == e.goal for e in episodes)


def test_task_list_has_pages_and_flight_wrappers():
    tasks = list_miniwob_tasks()
    assert len(tasks) > 120 and "click-button" in tasks and "flight.AA" in tasks


def test_goals_fields_utterances_seeds_and_splits(run, browser):
    env = run(AsyncWebEnv.create("miniwob:email-inbox-forward-nl", browser=browser))
    structured = run(AsyncWebEnv.create("miniwob:login-user", browser=browser))
    try:
        # structured task: fields from miniwob's extractor, and the same seed gives the same goal
        goal_a = run(structured.reset(seed=11))[0].goal
        goal_b = run(structured.reset(seed=12))[0].goal
        assert set(goal_a.fields) == {"username", "password"} and goal_a.fields["username"] in goal_a.utterance
        assert run(structured.reset(seed=11))[0].goal == goal_a != goal_b
        # NL task: train mode gives fields from the page, test mode the utterance only (a held-out template)
        train = run(env.reset(seed=3, options={"split": "train"}))[0].goal
        test = run(env.reset(seed=3, options={"split": "test"}))[0].goal
        assert set(train.fields) == {"by", "to"} and test.fields == {}
        assert test.utterance and test.utterance != train.utterance
        assert train.fields["by"] in test.utterance and train.fields["to"] in test.utterance
        assert run(env.reset(seed=3, options={"split": "test"}))[0].goal == test
    finally:
        run(env.close())
        run(structured.close())


def test_a_flight_wrappers_instruction_table_is_not_part_of_the_page(run, browser):
    """flight.Alaska-auto shows its goal as a table beside the site's iframe; MiniWoB's getDOMInfo (what the human
    demos hold) is the iframe's, so the observation leaves the table out, while the site's form is all there."""
    env = run(AsyncWebEnv.create("miniwob:flight.Alaska-auto", browser=browser))
    try:
        obs = run(env.reset(seed=5))[0]
    finally:
        run(env.close())
    ids = {e.id for e in obs.elements}
    assert {"geo-from", "geo-to", "departure-date"} <= ids
    assert not {"query-wrap", "query-pretty", "reward-reason"} & ids
    assert not any(e.tag in ("td", "th") and e.text == obs.goal.fields["Departure City"] for e in obs.elements)
