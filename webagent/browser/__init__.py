"""The browser layer: find and launch Chromium, observe pages with our DOM extraction, act with real input."""

from webagent.browser.browser import DEFAULT_VIEWPORT, Browser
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
from webagent.browser.page import BrowserPage
from webagent.browser.snapshot import MiniWoBStatus, PageSnapshot

__all__ = [
    "DEFAULT_VIEWPORT",
    "LAUNCH_ARGS",
    "Browser",
    "BrowserCrashedError",
    "BrowserError",
    "BrowserInstall",
    "BrowserNotFoundError",
    "BrowserPage",
    "BrowserTimeoutError",
    "DetachedElementError",
    "ElementCoveredError",
    "InvalidOriginError",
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
