"""The runtime's two page paths act alike on a real page: the async driver on a AsyncBrowserPage and the sync driver on
a user's Playwright sync Page send the same input events and answer a refused action, or one on a page that was
closed under them, with the same error."""

from __future__ import annotations

import pytest

from webagent.browser import LAUNCH_ARGS, BrowserNotFoundError, find_browser
from webagent.core import Click, Press, Type
from webagent.runtime.drivers import AsyncDriver, Driver
from webagent.runtime.episode import Act, ActFailed, Evaluate, Observe

pytestmark = pytest.mark.browser

LOG_JS = "() => window.keyLog.splice(0)"
TEXT = "Hi there, it's 5 o'clock!"


def _requests(snapshot):
    """What both paths are asked to do once the page is observed: type, press Enter, click off, and act on a ref
    that is not on the page; then read the page's log of the key and input events it got."""
    ids = {e.id: e for e in snapshot.elements if e.id}
    return [Act(Type(ref=ids["a"].ref, text=TEXT)), Act(Press(ref=ids["a"].ref, key="Enter")),
            Act(Click(ref=ids["b"].ref)), Act(Press(ref=ids["b"].ref, key="Tab")), Act(Click(ref=9999)),
            Evaluate(LOG_JS)]


def _answers(handle, close_page) -> list:
    snapshot = handle(Observe())
    answers = [handle(request) for request in _requests(snapshot)]
    close_page()
    answers.append(handle(Act(Click(ref=snapshot.elements[0].ref))))
    return [type(a.error).__name__ if isinstance(a, ActFailed) else a for a in answers]


def test_the_sync_and_async_drivers_send_the_same_events(run, page, local_url):
    from playwright.sync_api import sync_playwright

    run(page.goto(local_url("keys.html")))
    driver = AsyncDriver(page)
    async_answers = _answers(lambda request: run(driver.handle(request)), lambda: run(page.raw.close()))
    run(driver.close())

    try:
        executable = find_browser().executable_path
    except BrowserNotFoundError:
        pytest.skip("no Chromium installed")
    with sync_playwright() as p:  # a user's sync Page, driven on this thread (the shared loop has its own)
        browser = p.chromium.launch(executable_path=executable, args=list(LAUNCH_ARGS))
        try:
            user_page = browser.new_page()
            sync_driver = Driver(user_page)
            sync_driver.goto(local_url("keys.html"))
            sync_answers = _answers(sync_driver.handle, user_page.close)
            sync_driver.close()
        finally:
            browser.close()

    *acted, failed, log, closed = async_answers
    assert acted == [None, None, None, None] and failed == "StaleRefError" and closed == "PageCrashedError"
    assert f"input {TEXT}" in log and "keydown Enter Enter 13 true" in log and "keydown Tab Tab 9 true" in log
    assert sync_answers == async_answers
