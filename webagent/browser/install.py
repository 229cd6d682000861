"""Finding a Chromium to drive, and the flags that keep it off the network."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from webagent.browser.errors import BrowserNotFoundError

# Closed-network flags: no GPU, no background updates or sync, no first-run UI. --no-sandbox because tests
# and training often run as root in containers, where Chromium's sandbox cannot start.
LAUNCH_ARGS: tuple[str, ...] = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)

ENV_VAR = "WEBAGENT_CHROMIUM"
SYSTEM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

INSTALL_HINT = (
    "No Chromium found. Install one with `apt-get install chromium` (Debian/Ubuntu) or "
    "`playwright install chromium`, or point the environment variable WEBAGENT_CHROMIUM at a Chromium executable."
)


class BrowserInstall(BaseModel):
    model_config = ConfigDict(frozen=True)
    executable_path: str
    source: str  # "argument", "env", "playwright" or "system"


def _playwright_chromium() -> str | None:
    """The executable of Playwright's own downloaded Chromium, if it is really there.

    Looked up on disk (Playwright's browser cache) instead of starting Playwright's driver, so this works inside
    a running event loop and costs nothing.
    """
    root = Path(os.environ.get("PLAYWRIGHT_BROWSERS_PATH") or Path.home() / ".cache" / "ms-playwright")
    patterns = ("chromium-*/chrome-linux*/chrome", "chromium-*/chrome-mac*/Chromium.app/Contents/MacOS/Chromium",
                "chromium-*/chrome-win*/chrome.exe")
    for pattern in patterns:
        for candidate in sorted(root.glob(pattern), reverse=True):  # newest revision first
            if candidate.is_file():
                return str(candidate)
    return None


def _check(path: str, source: str) -> BrowserInstall:
    if not Path(path).is_file() or not os.access(path, os.X_OK):
        raise BrowserNotFoundError(f"{path} (from {source}) is not an executable file. {INSTALL_HINT}")
    return BrowserInstall(executable_path=path, source=source)


def find_browser(executable_path: str | None = None) -> BrowserInstall:
    """Locate Chromium: explicit argument, $WEBAGENT_CHROMIUM, Playwright's download, then the system PATH."""
    if executable_path:
        return _check(executable_path, "argument")
    if os.environ.get(ENV_VAR):
        return _check(os.environ[ENV_VAR], "env")
    # Cheap PATH lookup before starting Playwright's driver would be faster, but the documented order matters:
    # a Playwright-managed Chromium is the version Playwright was tested against.
    path = _playwright_chromium()
    if path:
        return BrowserInstall(executable_path=path, source="playwright")
    for name in SYSTEM_NAMES:
        found = shutil.which(name)
        if found:
            return BrowserInstall(executable_path=found, source="system")
    raise BrowserNotFoundError(INSTALL_HINT)
