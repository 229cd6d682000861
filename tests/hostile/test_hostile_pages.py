"""Pages that fight the agent, each run through the real runtime (``AsyncAgent.run``, the shipped webmail policy, a
small step limit): far too many elements, a page that garbles what our extraction returns, a DOM rebuilt every
10 ms, an endless alert() loop, a page that never loads, a page that navigates on every click, text full of rich
markup and terminal escape sequences.

Each run ends within a bounded time with a named stop reason or a named error, never another exception."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from io import StringIO

import pytest
from rich.console import Console

from tests.hostile.conftest import GOAL
from webagent.browser import AsyncBrowser, AsyncBrowserPage, BrowserTimeoutError, ObservationError, origin_of
from webagent.policies.featurizer_config import FeaturizationError
from webagent.runtime import RunResult

pytestmark = pytest.mark.browser



@pytest.fixture
def quick_page(run, browser: AsyncBrowser) -> Iterator[AsyncBrowserPage]:
    """A page whose calls time out after 1 s (a load gets a few of those), so a stuck page ends a run soon."""
    if not browser.is_connected():
        run(browser.restart())
    page = run(browser.new_page())  # making the page may take longer than 1 s on a loaded machine
    page.timeout_s = 1.0
    yield page
    run(page.close())


def _timed(run, coro) -> tuple[RunResult | Exception, float]:
    started = time.monotonic()
    try:
        outcome: RunResult | Exception = run(coro)
    except Exception as error:  # the test asserts which named error it is
        outcome = error
    return outcome, time.monotonic() - started


def test_twenty_thousand_elements_end_the_run_with_a_named_error(run, page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, page, url=home.url("many.html"), max_steps=3))
    assert isinstance(outcome, FeaturizationError) and "max_elements" in str(outcome), outcome
    assert seconds < 20


def test_a_page_that_garbles_what_the_extraction_helper_returns(run, page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, page, url=home.url("tamper.html"), max_steps=3))
    assert isinstance(outcome, ObservationError) and "not a list of 18 values" in str(outcome), outcome
    assert seconds < 10


def test_a_dom_rebuilt_every_10_ms(run, page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, page, url=home.url("rebuild.html"), max_steps=4))
    assert isinstance(outcome, RunResult), outcome
    # what the policy saw is gone before it acts: a stale ref, never a click on whatever replaced it
    assert outcome.stop in {"action_failed", "no_progress", "step_limit", "repeated_sequence"}, outcome
    if outcome.stop == "action_failed":
        assert "removed from the page" in outcome.reason or "stale" in outcome.reason
    assert seconds < 10


def test_an_endless_alert_loop(run, quick_page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, quick_page, url=home.url("alerts.html"), max_steps=3))
    assert isinstance(outcome, RunResult | BrowserTimeoutError), outcome
    if isinstance(outcome, RunResult):
        assert outcome.stop == "action_failed" and "no answer" in outcome.reason, outcome
    assert seconds < 10


def test_a_start_page_that_never_answers(run, quick_page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, quick_page, url=home.url("hang"), max_steps=3))
    assert isinstance(outcome, BrowserTimeoutError) and "/hang" in str(outcome), outcome
    assert seconds < 10


def test_a_link_to_a_page_that_never_answers(run, quick_page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, quick_page, url=home.url("start.html?to=/hang"), max_steps=3))
    # Chromium holds back every DevTools call to a frame while its navigation is pending, so the observation
    # after the click times out with the page's call timeout. (One that slipped in before the navigation began
    # sees the page it came from, which stays: the run then stops as on any page that does not change.)
    if isinstance(outcome, RunResult):
        assert outcome.stop in {"no_progress", "step_limit", "repeated_sequence"}, outcome
    else:
        assert isinstance(outcome, BrowserTimeoutError) and "observe" in str(outcome), outcome
    assert seconds < 10


def test_a_page_that_navigates_on_every_click(run, page, async_agent, home):
    outcome, seconds = _timed(run, async_agent.run(GOAL, page, url=home.url("every_click.html"), max_steps=4))
    assert isinstance(outcome, RunResult), outcome
    assert outcome.stop in {"no_progress", "step_limit", "repeated_sequence"}, outcome
    assert outcome.steps and all(origin_of(s.url) == home.origin for s in outcome.steps)
    assert seconds < 10


def test_markup_and_escape_sequences_in_page_text_are_printed_as_text(run, page, async_agent, home, tmp_path):
    out = StringIO()
    result = run(async_agent.run(GOAL, page, url=home.url("markup.html"), max_steps=2, log=tmp_path / "run.jsonl",
                            console=Console(file=out, width=400)))
    text = out.getvalue()
    assert result.steps and "[/dim] [/bold] [link=file:///etc/passwd]x[/link]" in text, text
    assert not any(ch in text for ch in "\x1b\x07\x08\u202e"), repr(text)  # no escape reaches the terminal
    assert "\\x1b[2J" in text  # ... but it is shown, as an escape
    lines = [json.loads(line) for line in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert "\x1b[2J" in lines[0]["target_text"]  # the JSON log keeps the text as it was (JSON escapes it)
