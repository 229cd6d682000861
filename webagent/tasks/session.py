"""What the objects that run a task on a browser share (AsyncWebEnv, the demo recorder): the browser is theirs to
close only when they launched it, and ``async with`` closes them on the way out."""

from __future__ import annotations

from typing import Any, Self

from webagent.browser import AsyncBrowser


class BrowserSession:
    """Works on ``browser``, which it launched itself when ``owns_browser``. ``close()`` then closes the browser;
    a subclass closes what it opened on it first."""

    def __init__(self, browser: AsyncBrowser, owns_browser: bool) -> None:
        self.browser = browser
        self._owns_browser = owns_browser

    async def close(self) -> None:
        if self._owns_browser:
            await self.browser.close()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, *exc: Any) -> None:
        await self.close()
