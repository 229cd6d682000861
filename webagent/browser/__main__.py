"""``python -m webagent.browser``: print the Chromium webagent would drive, or say how to install one (exit 1)."""

import sys

from webagent.browser.errors import BrowserNotFoundError
from webagent.browser.install import find_browser

try:
    install = find_browser()
except BrowserNotFoundError as error:
    print(error, file=sys.stderr)
    sys.exit(1)
print(f"{install.executable_path} ({install.source})")
