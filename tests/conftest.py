"""Shared fixtures: one real Chromium per test session (launching costs ~0.5 s), a fresh page per test."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from webagent.browser import AsyncBrowser, BrowserNotFoundError, AsyncBrowserPage, find_browser
from webagent.browser.sync import shared_loop

PAGES_DIR = Path(__file__).parent / "pages"


def _chromium_available() -> bool:
    try:
        find_browser()
    except BrowserNotFoundError:
        return False
    return True


requires_chromium = pytest.mark.skipif(not _chromium_available(), reason="no Chromium installed")


@pytest.fixture(scope="session")
def run() -> Iterator:
    """``run(coro)``: run a coroutine on the session's event loop (the one the shared browser lives on).

    Tests stay plain functions (no pytest-asyncio needed) and every async object shares one loop.
    """
    runner = shared_loop()
    yield runner.run


@pytest.fixture(scope="session")
def browser(run) -> Iterator[AsyncBrowser]:
    if not _chromium_available():
        pytest.skip("no Chromium installed")
    instance = run(AsyncBrowser.launch())
    yield instance
    run(instance.close())


@pytest.fixture
def page(run, browser: AsyncBrowser) -> Iterator[AsyncBrowserPage]:
    """A fresh isolated page on the shared browser (restarted first if an earlier test killed it)."""
    if not browser.is_connected():
        run(browser.restart())
    p = run(browser.new_page())
    yield p
    run(p.close())


def page_url(name: str) -> str:
    """file:// URL of a local fixture page in tests/pages/."""
    return (PAGES_DIR / name).resolve().as_uri()




@pytest.fixture(scope="session")
def local_url():
    """``local_url("extraction.html")``: the file:// URL of a fixture page in tests/pages/."""
    return page_url
