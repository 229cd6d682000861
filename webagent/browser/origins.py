"""Origins as browsers compare them, the origins a person allows, and the lock that keeps a page on them.

Shared by AsyncBrowserPage and the runtime's sync driver, so both block and report the same things."""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any
from urllib.parse import urlsplit

from playwright.async_api import Error as PlaywrightError

from webagent.browser.errors import InvalidOriginError

_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def origin_of(url: str) -> str:
    """``scheme://host[:port]`` of ``url``, normalised as browsers compare origins: lower case, IDNA host, no
    default port, no user info. Non-network URLs get their scheme alone (``about://``, ``data://``, ``file://``)."""
    parts = urlsplit(url.strip())
    scheme = parts.scheme.lower()
    if scheme == "blob":  # blob:https://host/uuid belongs to the origin that created it
        return origin_of(url.strip()[5:])
    try:
        host, port = parts.hostname or "", parts.port
    except ValueError:  # a port that is not a number: no origin a page can be on
        return f"{scheme}://"
    if not host.isascii():
        try:
            host = host.encode("idna").decode("ascii")
        except UnicodeError:
            pass
    if ":" in host:
        host = f"[{host}]"  # IPv6
    if port is not None and port != _DEFAULT_PORTS.get(scheme):
        return f"{scheme}://{host}:{port}"
    return f"{scheme}://{host}"


def parse_origin(value: object) -> str:
    """An origin a person allows (``--allow-origin``, ``allowed_origins``), normalised like ``origin_of``;
    InvalidOriginError unless it is exactly ``scheme://host[:port]``."""
    example = "give scheme://host[:port], e.g. http://localhost:8765"
    if not isinstance(value, str):
        raise InvalidOriginError(f"an origin is a string ({example}), not {type(value).__name__} {value!r}")
    text = value.strip()
    if "://" not in text:
        hint = f" (did you mean http://{text}?)" if text and " " not in text else ""
        raise InvalidOriginError(f"{value!r} is not an origin: {example}{hint}")
    parts = urlsplit(text)
    try:
        parts.port  # noqa: B018 - urlsplit checks the port only when asked for it
    except ValueError:
        raise InvalidOriginError(f"{value!r} is not an origin: its port is not a number from 0 to 65535; {example}"
                                 ) from None
    if not parts.scheme.isascii() or not parts.scheme.isalpha() or not parts.hostname:
        raise InvalidOriginError(f"{value!r} is not an origin: it needs a scheme and a host; {example}")
    if parts.username is not None or parts.password is not None:
        raise InvalidOriginError(f"{value!r} is not an origin: an origin has no user name or password; {example}")
    if parts.path not in ("", "/") or parts.query or parts.fragment or text.endswith(("?", "#")):
        raise InvalidOriginError(f"{value!r} is not an origin: an origin has no path, query or fragment "
                                 f"(allow {origin_of(text)!r}); {example}")
    return origin_of(text)


ERROR_PAGE_PREFIX = "chrome-error://"  # the document Chromium commits for a navigation that failed or was blocked


class OriginLock:
    """The origins a page may be on, and what it was stopped from doing. AsyncBrowserPage and the runtime's
    sync driver both put every navigation request of the page through ``allows_request`` and close the windows
    ``on_window`` refuses, so the rules are the same on every page path."""

    def __init__(self, allowed: Iterable[str]) -> None:
        self.allowed = frozenset(allowed)
        self.refused: list[str] = []
        self.blocked_page_url: str | None = None  # the last navigation of the page itself that was blocked
        # What Playwright's routing (off Chromium) needs to see: every URL that does not start with an allowed
        # origin, matched in Playwright's own process, so requests to those never wait for Python.
        self.elsewhere = re.compile("^(?!(?:" + "|".join(re.escape(o) for o in sorted(self.allowed))
                                    + r")(?:[/?#]|$))")

    def allows(self, url: str) -> bool:
        return origin_of(url) in self.allowed

    def allows_request(self, url: str, is_navigation: bool, where: str) -> bool:
        """Whether a request of the page may go ahead. ``where``: "page" (its top frame: a refusal ends the run)
        or "frame" (a frame inside it: blocked without a word, since pages embed other origins' frames, ads and
        videos, and the agent acts in none of them)."""
        if not is_navigation or self.allows(url):
            return True
        if where == "page":
            self.blocked_page_url = url
            self.refused.append(f"blocked a navigation to {url}")
        return False

    def on_window(self, url: str) -> bool:
        """Whether a window the page opened, now at ``url``, must be closed (it left the allowed origins)."""
        if url in ("", "about:blank"):
            return False  # not anywhere yet: it is judged again where it goes
        if url.startswith(ERROR_PAGE_PREFIX):
            return True  # its page failed to load: nothing there to keep
        if self.allows(url):
            return False
        self.refused.append(f"closed a new window at {url}")
        return True

    def page_url(self, url: str) -> str:
        """The page's URL as reported: where the browser shows its error page for a navigation blocked here, the
        URL it was stopped from loading (what Chromium calls the frame's unreachable URL)."""
        if url.startswith(ERROR_PAGE_PREFIX) and self.blocked_page_url is not None:
            return self.blocked_page_url
        return url


def request_place(request: Any) -> str:
    """"page" or "frame" for ``OriginLock.allows_request``, for a routed Playwright Request of either API."""
    try:
        return "page" if request.frame.parent_frame is None else "frame"
    except PlaywrightError:  # no frame to tell (a service worker's): the strict answer
        return "page"
