"""Typed errors of the browser layer, so callers can tell a stale ref from a crashed browser."""

from webagent.core.errors import WebAgentError


class BrowserError(WebAgentError):
    """Base class of every browser-layer error (also used for unexpected Playwright failures)."""


class BrowserNotFoundError(BrowserError):
    """No Chromium executable could be found."""


class StaleRefError(BrowserError):
    """The ref is not on the page any more (a new episode, a re-rendered widget, or it never existed)."""


class DetachedElementError(StaleRefError):
    """The element observed under this ref has since been removed from the document."""


class NavigationError(BrowserError):
    """The page navigated away (a new document) between observing it and acting on it, or during the action."""


class PageCrashedError(BrowserError):
    """The page's renderer crashed or the page was closed under us."""


class BrowserCrashedError(BrowserError):
    """The browser process died or the connection to it was lost."""


class BrowserTimeoutError(BrowserError, TimeoutError):
    """A browser call did not finish within its timeout."""


class ElementCoveredError(StaleRefError):
    """No visible point of the element hit-tests to it: other elements cover all of it, so a click would land on
    them. A StaleRefError because, as with a vanished element, the observed target cannot be acted on now."""


class ObservationError(BrowserError):
    """The page answered an observation with something that is not one (its scripts tampered with our helper)."""


class InvalidOriginError(BrowserError, ValueError):
    """An origin given to allow (``--allow-origin``, ``allowed_origins``) that is not ``scheme://host[:port]``."""


class OriginLockedError(NavigationError):
    """The page is on an origin outside the ones this page is locked to, so no action may touch it."""
