"""The browser layer: find and launch Chromium, observe pages with our DOM extraction, act with real input."""

from webagent.browser.browser import DEFAULT_VIEWPORT, AsyncBrowser
from webagent.browser.errors import (
    BrowserCrashedError,
    BrowserError,
    BrowserNotFoundError,
    BrowserTimeoutError,
    DetachedElementError,
    ElementCoveredError,
    InvalidOriginError,
    NavigationError,
    ObservationError,
    OriginLockedError,
    PageCrashedError,
    StaleRefError,
)
from webagent.browser.install import LAUNCH_ARGS, BrowserInstall, find_browser
from webagent.browser.origins import origin_of, parse_origin
from webagent.browser.page import AsyncBrowserPage
from webagent.browser.snapshot import MiniWoBStatus, PageSnapshot
from webagent.browser.sync import Browser, BrowserPage

__all__ = [
    "AsyncBrowser",
    "AsyncBrowserPage",
    "Browser",
    "BrowserCrashedError",
    "BrowserError",
    "BrowserInstall",
    "BrowserNotFoundError",
    "BrowserPage",
    "BrowserTimeoutError",
    "DEFAULT_VIEWPORT",
    "DetachedElementError",
    "ElementCoveredError",
    "InvalidOriginError",
    "LAUNCH_ARGS",
    "MiniWoBStatus",
    "NavigationError",
    "ObservationError",
    "OriginLockedError",
    "PageCrashedError",
    "PageSnapshot",
    "StaleRefError",
    "find_browser",
    "origin_of",
    "parse_origin",
]
