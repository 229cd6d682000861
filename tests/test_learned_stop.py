"""The shipped webmail policy stops by itself: with no success check, a run forwards once and ends with
``policy_done`` instead of opening and sending more until its step limit (the README's Python example)."""

from __future__ import annotations

from pathlib import Path

import pytest

from webagent.browser import AsyncBrowserPage
from webagent.runtime import AsyncAgent
from webagent.tasks.server import StaticServer

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def webmail() -> StaticServer:
    return StaticServer(REPO / "examples" / "webmail")


def test_a_run_without_a_success_check_stops_after_the_task(run, page: AsyncBrowserPage, webmail: StaticServer) -> None:
    agent = AsyncAgent.load(REPO / "policies" / "webmail.json")
    assert agent.manifest.model.stop_head
    result = run(agent.run("Forward Bob's message to Alice", page, url=webmail.base_url + "index.html"))
    assert result.stop == "policy_done" and result.success is None
    assert [s.action.kind for s in result.steps] == ["click", "click", "type", "click"]
    sent = run(page.evaluate("() => webmail.sent"))
    assert len(sent) == 1 and sent[0]["kind"] == "forward" and sent[0]["to"] == "Alice"
    assert sent[0]["from_original"] == "Bob"


def test_the_learned_stop_can_be_turned_off(run, page: AsyncBrowserPage, webmail: StaticServer) -> None:
    agent = AsyncAgent.load(REPO / "policies" / "webmail.json")
    result = run(agent.run("Forward Bob's message to Alice", page, url=webmail.base_url + "index.html",
                            learned_stop=False, max_steps=6))
    assert result.stop != "policy_done" and len(result.steps) > 4
