"""Errors raised while reading, importing, recording or replaying demonstrations.

Every error names the file it is about and the reason, so a directory of demos can be loaded with the
bad files reported one by one instead of failing as a whole.
"""

from __future__ import annotations

from pathlib import Path

from webagent.core.errors import WebAgentError


class DemoError(WebAgentError):
    """Base class for demonstration errors."""


class DemoLoadError(DemoError):
    """A demo file that could not be read. ``path`` is the file, ``reason`` says why in one line."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class DemoFileError(DemoLoadError):
    """The bytes are not a readable JSON document (truncated .gz, invalid JSON, missing file)."""


class DemoSchemaError(DemoLoadError):
    """Valid JSON, but not a demo of the expected schema (another format, or fields that fail validation)."""


class EmptyDemoError(DemoLoadError):
    """A demo with no actions: nothing to learn from."""


class UnknownTaskError(DemoLoadError):
    """A raw recording whose task name is not a known MiniWoB++ task (no field extractor for it)."""


class RecorderError(DemoError):
    """The recorder could not open the page or capture the user's actions."""


class ReplayError(DemoError):
    """A demo that cannot be replayed at all (no seed for a MiniWoB episode, unknown task...)."""
