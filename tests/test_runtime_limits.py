"""What the runtime promises about limits and goals, on the shipped webmail policy and its real app:
no completed action sequence is repeated, runs stop within their time and step limits, refused goals act on
nothing, and empty goals are errors everywhere."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from webagent.browser import AsyncBrowserPage
from webagent.runtime import Agent, AsyncAgent, GoalNotSupportedError
from webagent.core.limits import MAX_STEPS_LIMIT
from webagent.runtime.episode import RunOptions, repeated_block
from webagent.runtime.errors import GoalRefusedError
from webagent.tasks.server import StaticServer

REPO = Path(__file__).parents[1]
MAIL_STATE_JS = "() => ({sent: webmail.sent.length, deleted: webmail.deleted.length, starred: webmail.starred.length})"


@pytest.fixture(scope="module")
def webmail_url() -> str:
    return StaticServer(REPO / "examples" / "webmail").base_url + "index.html"


@pytest.fixture(scope="module")
def webmail() -> Agent:
    return Agent.load(REPO / "policies" / "webmail.json")


def test_repeated_block_rule() -> None:
    click = lambda text: ("Click", "span", text, "")  # noqa: E731
    forward = [click("Lunch"), click("Forward"), ("Type", "input_text", "to", "Alice"), click("Send")]
    assert repeated_block(forward, click("Lunch")) == 0  # starting over is not yet a repeat
    assert repeated_block(forward + [click("Lunch")], click("Forward")) == 2  # the second Forward is
    assert repeated_block([click("Next")] * 5, click("Next")) == 0  # paging on: max_repeats' business, per page
    assert repeated_block([click("a"), click("b")], click("c")) == 0


@pytest.mark.browser
def test_a_url_run_without_a_success_check_forwards_once(run, page: AsyncBrowserPage, webmail: Agent,
                                                         webmail_url: str) -> None:
    run(page.goto(webmail_url))
    # The loop guards on their own (the stop head off): the same four actions are never sent a second time.
    result = run(AsyncAgent(webmail.policy).run("Forward Bob's message to Alice", page, learned_stop=False))
    assert result.stop in ("repeated_sequence", "no_progress") and result.success is None
    assert [s.target_text for s in result.steps][:4] == ["Lunch on Friday?", "Forward", "to", "Send"]
    assert run(page.evaluate(MAIL_STATE_JS)) == {"sent": 1, "deleted": 0, "starred": 0}


@pytest.mark.browser
def test_runs_stop_at_their_time_limit(run, page: AsyncBrowserPage, webmail: Agent, webmail_url: str) -> None:
    run(page.goto(webmail_url))
    started = time.perf_counter()
    result = run(AsyncAgent(webmail.policy).run("Forward Bob's message to Alice", page, max_seconds=0.001))
    assert result.stop == "time_limit" and not result.steps
    assert time.perf_counter() - started < 5


def test_limits_are_bounded() -> None:
    for bad in ({"max_steps": 10**30}, {"max_steps": True}, {"max_steps": 0}, {"max_seconds": 0},
                {"max_seconds": 1e9}, {"max_seconds": float("nan")}, {"max_repeats": 0}):
        with pytest.raises(ValueError):
            RunOptions(**bad)
    assert RunOptions(max_steps=MAX_STEPS_LIMIT, max_seconds=60).max_steps == MAX_STEPS_LIMIT


@pytest.mark.browser
@pytest.mark.parametrize("goal", ["Forward Zed's message to Alice", "Delete the email from Inbox",
                                  "Book a flight to Paris", "<script>alert(1)</script>"])
def test_refused_goals_act_on_nothing(run, page: AsyncBrowserPage, webmail: Agent, webmail_url: str, goal: str) -> None:
    run(page.goto(webmail_url))
    events = "() => { window.__n = 0; for (const k of ['mousedown', 'keydown']) " \
             "document.addEventListener(k, () => window.__n++, true); }"
    run(page.evaluate(events))
    with pytest.raises(GoalRefusedError):
        run(AsyncAgent(webmail.policy).run(goal, page))
    assert run(page.evaluate("() => window.__n")) == 0
    assert run(page.evaluate(MAIL_STATE_JS)) == {"sent": 0, "deleted": 0, "starred": 0}


@pytest.mark.browser
def test_the_goal_check_can_be_turned_off(run, page: AsyncBrowserPage, webmail: Agent, webmail_url: str) -> None:
    """check_goal=False runs a goal the profile refuses (for measuring what the check costs); empty goals and
    control characters are refused all the same."""
    run(page.goto(webmail_url))
    result = run(AsyncAgent(webmail.policy).run("Kindly see to it that Bob's note reaches Alice", page, check_goal=False, max_steps=2))
    assert len(result.steps) == 2
    with pytest.raises(GoalRefusedError):
        run(AsyncAgent(webmail.policy).run("Kindly see to it that Bob's note reaches Alice", page, max_steps=2))
    with pytest.raises(GoalNotSupportedError):
        run(AsyncAgent(webmail.policy).run("Forward\x1b[2J Bob's message", page, check_goal=False))


def test_empty_goals_are_errors_in_python(webmail: Agent, webmail_url: str) -> None:
    for goal in ("", "   ", {}, {"to": " "}, "\x1b[2J"):
        with pytest.raises(GoalNotSupportedError):
            webmail.run(goal, url=webmail_url)


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "webagent.cli.main", *args], capture_output=True, text=True,
                          timeout=120, env=env, cwd=REPO)


@pytest.mark.browser
def test_cli_refuses_empty_and_unfit_goals() -> None:
    for goal in ("", "   "):
        done = _cli("run", goal)
        assert done.returncode == 2 and "goal is empty" in done.stderr
    done = _cli("run", "Book a flight to Paris")
    assert done.returncode == 2 and "refuses the goal" in done.stderr and "did " not in done.stdout
    done = _cli("run", "Kindly see to it that Bob's note reaches Alice", "--no-goal-check", "--max-steps", "2")
    assert "refuses" not in done.stderr and " did " in done.stdout
