"""Shared by the hostile-page tests: a local server that records every request, and the shipped webmail policy."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.hostile.servers import RecordingServer
from webagent.runtime import Agent, AsyncAgent

REPO = Path(__file__).parents[2]
POLICY = REPO / "policies" / "webmail.json"
GOAL = "Forward Bob's message to Alice"


@pytest.fixture(scope="module")
def home() -> Iterator[RecordingServer]:
    server = RecordingServer()
    yield server
    server.close()


@pytest.fixture(scope="module")
def agent() -> Agent:
    return Agent.load(POLICY)


@pytest.fixture(scope="module")
def async_agent(agent: Agent) -> AsyncAgent:
    return AsyncAgent(agent.policy)
