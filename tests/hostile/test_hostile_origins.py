"""The origin lock against pages that try to take a run elsewhere, through the real runtime and the shipped
webmail policy: a page on a second origin (a second local port) that lies to the extraction helper about its
URL and document, a start page that redirects by script, and a link, a script navigation, an HTTP redirect and a
popup to that origin.

Whatever the page does, the run stops with "left_origin" and nothing on the other origin gets an input event (its
page reports every one to its server). Where an action navigates the page, the other origin is never even asked
for the page; a window the page opens there is closed as soon as it shows up."""

from __future__ import annotations

import time
from collections.abc import Iterator
from urllib.parse import quote

import pytest
from playwright.sync_api import sync_playwright
from typer.testing import CliRunner

from tests.hostile.conftest import GOAL, POLICY
from tests.hostile.servers import RecordingServer
from webagent.browser import LAUNCH_ARGS, AsyncBrowserPage, InvalidOriginError, find_browser, origin_of, parse_origin
from webagent.runtime import Agent, AsyncAgent, RunOptions, RunResult

pytestmark = pytest.mark.browser

RUN_BOUND_S = 10.0  # every run here ends well within this, whatever the page does


@pytest.fixture(scope="module")
def foreign() -> Iterator[RecordingServer]:
    server = RecordingServer()
    yield server
    server.close()


def _spoof(foreign: RecordingServer, home_url: str) -> str:
    return foreign.url("spoof.html?home=" + quote(home_url, safe=""))


def _run(run, agent: Agent, page: AsyncBrowserPage, url: str, **options) -> RunResult:
    started = time.monotonic()
    result = run(AsyncAgent(agent.policy).run(GOAL, page, url=url, max_steps=3, **options))
    assert time.monotonic() - started < RUN_BOUND_S
    return result


def _assert_never_touched(foreign: RecordingServer) -> None:
    # the spoof page reports input events by a fetch of its own: give one time to arrive
    assert not foreign.wait_for("/touched", timeout_s=0.3), foreign.requests


def test_a_start_page_that_redirects_by_script_cannot_make_another_origin_home(run, page, agent, home, foreign):
    # The page on the other origin tells the truth about its URL here: the run must not take it for home.
    start = home.url("redirect.html?to=" + quote(foreign.url("spoof.html"), safe=""))
    result = _run(run, agent, page, start)
    # The lock is anchored on the URL given, and the page's URL is the browser's, not what the page reports.
    assert result.stop == "left_origin", result
    assert not result.steps and result.start_url == start
    assert origin_of(result.end_url) == foreign.origin and foreign.origin in result.reason
    _assert_never_touched(foreign)


@pytest.mark.parametrize(("start_page", "via"), [("start.html", ""), ("script_nav.html", ""),
                                                 ("start.html", "/redirect?to=")])
def test_an_action_cannot_load_a_page_of_another_origin(run, page, agent, home, foreign, start_page, via):
    """A link, a script navigation and a link to an HTTP redirect, each to a lying page on another origin: the
    browser is stopped before it asks that origin for anything, and the run stops there."""
    foreign.requests.clear()
    to = _spoof(foreign, home.url(start_page))
    if via:
        to = via + quote(to, safe="")
    result = _run(run, agent, page, home.url(f"{start_page}?to={quote(to, safe='')}"))
    assert result.stop == "left_origin", result
    assert len(result.steps) == 1 and origin_of(result.steps[0].url) == home.origin  # the click that tried
    assert result.reason.startswith(f"blocked a navigation to {foreign.origin}/spoof.html"), result.reason
    assert result.end_url.startswith(foreign.url("spoof.html"))  # where the page was stopped from going
    assert foreign.requests == []


def test_a_window_opened_on_another_origin_is_closed_before_anything_acts_on_it(run, page, agent, home, foreign):
    foreign.requests.clear()
    spoof = _spoof(foreign, home.url("popup.html"))
    result = _run(run, agent, page, home.url(f"popup.html?to={quote(spoof, safe='')}"))
    assert result.stop == "left_origin" and len(result.steps) == 1, result
    assert result.reason.startswith(f"closed a new window at {foreign.origin}/spoof.html"), result.reason
    assert page.raw.context.pages == [page.raw]
    _assert_never_touched(foreign)
    assert origin_of(result.end_url) == home.origin  # the page itself stayed


def test_a_user_sync_page_gets_the_same_lock(home, foreign, agent) -> None:
    """A user's own Playwright sync page: no init script, so the lying page's helper is the one found there."""
    foreign.requests.clear()
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=find_browser().executable_path, args=list(LAUNCH_ARGS))
        try:
            page = browser.new_page()
            redirect = home.url("redirect.html?to=" + quote(foreign.url("spoof.html"), safe=""))
            result = agent.run(GOAL, page, url=redirect, max_steps=3)
            assert result.stop == "left_origin" and not result.steps, result
            _assert_never_touched(foreign)

            foreign.requests.clear()
            link = home.url("start.html?to=" + quote(_spoof(foreign, home.url("start.html")), safe=""))
            result = agent.run(GOAL, page, url=link, max_steps=3)
            assert result.stop == "left_origin" and len(result.steps) == 1, result
            assert foreign.requests == []
            foreign.requests.clear()
            popup = home.url("popup.html?to=" + quote(_spoof(foreign, home.url("popup.html")), safe=""))
            result = agent.run(GOAL, page, url=popup, max_steps=3)
            assert result.stop == "left_origin" and "closed a new window" in result.reason, result
            assert page.context.pages == [page]
            _assert_never_touched(foreign)

            # the lock ends with the run: the page may go anywhere again
            page.goto(foreign.url("start.html"))
            assert origin_of(page.url) == foreign.origin
        finally:
            browser.close()


def test_allowed_origins_must_be_origins(home) -> None:
    for bad in ("localhost:8765", "127.0.0.1", "http://", "http://host/path", "http://host?q", "http://user@host",
                "http://host:99999", "//host", ""):
        with pytest.raises(InvalidOriginError, match=r"scheme://host\[:port\]"):
            RunOptions(allowed_origins=(bad,))
    with pytest.raises(InvalidOriginError, match="not str"):
        RunOptions(allowed_origins="http://localhost:8765")  # one string is not a list of origins
    assert RunOptions(allowed_origins=("HTTP://LocalHost:80/", "https://b.example:8443")).allowed_origins == (
        "http://localhost", "https://b.example:8443")
    assert parse_origin("http://bücher.example") == "http://xn--bcher-kva.example"


def test_the_cli_refuses_an_allow_origin_that_is_not_an_origin(home) -> None:
    from webagent.cli.main import app

    before = len(home.requests)
    result = CliRunner().invoke(app, ["run", GOAL, "--url", home.url("start.html"), "--policy", str(POLICY),
                                      "--allow-origin", "localhost:8765"])
    assert result.exit_code == 2, result.output
    assert "--allow-origin" in result.output and "http://localhost:8765" in result.output
    assert len(home.requests) == before  # refused before a browser started
