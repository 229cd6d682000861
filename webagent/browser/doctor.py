"""A health check for ``webagent doctor``: is there a browser, does it open a page, are MiniWoB pages there?"""

from __future__ import annotations

import importlib.metadata
import importlib.util
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from webagent.browser.browser import AsyncBrowser
from webagent.browser.errors import BrowserError
from webagent.browser.install import find_browser


class DoctorReport(BaseModel):
    model_config = ConfigDict(frozen=True)
    browser_path: str | None = None
    browser_source: str | None = None
    chromium_version: str | None = None
    playwright_version: str | None = None
    can_open_page: bool = False
    miniwob_pages: int = 0
    problems: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.problems


def _miniwob_page_count() -> int:
    # Counted here without the tasks layer (browser sits below tasks): html/miniwob/*.html of the package.
    spec = importlib.util.find_spec("miniwob")
    if spec is None or not spec.submodule_search_locations:
        return 0
    return len(list((Path(list(spec.submodule_search_locations)[0]) / "html" / "miniwob").glob("*.html")))


async def diagnose(executable_path: str | None = None) -> DoctorReport:
    problems: list[str] = []
    fields: dict = {}
    try:
        fields["playwright_version"] = importlib.metadata.version("playwright")
    except importlib.metadata.PackageNotFoundError:
        problems.append("playwright is not installed: pip install playwright")
    try:
        install = find_browser(executable_path)
        fields.update(browser_path=install.executable_path, browser_source=install.source)
    except BrowserError as exc:
        problems.append(str(exc))
    if "browser_path" in fields and "playwright_version" in fields:
        try:
            async with await AsyncBrowser.launch(executable_path=fields["browser_path"]) as browser:
                fields["chromium_version"] = browser.version
                page = await browser.new_page()
                await page.goto("data:text/html,<button>ok</button>", timeout_s=15)
                fields["can_open_page"] = any(e.tag == "button" for e in await page.observe())
                await page.close()
        except BrowserError as exc:
            problems.append(f"could not open a page: {exc}")
    fields["miniwob_pages"] = _miniwob_page_count()
    if not fields["miniwob_pages"]:
        problems.append("no MiniWoB++ task pages found: pip install miniwob")
    return DoctorReport(**fields, problems=tuple(problems))
