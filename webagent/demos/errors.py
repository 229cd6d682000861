"""Errors raised while reading, importing, recording or replaying demonstrations.

Every error names the file it is about and the reason, so a directory of demos can be loaded with the
bad files reported one by one instead of failing as a whole.
"""

from __future__ import annotations

import os
from pathlib import Path

from webagent.core.errors import WebAgentError


def printable(text: str) -> str:
    """``text`` with every character that cannot be written as UTF-8 shown as a backslash escape.

    File names are bytes: one that is not UTF-8 comes back from the OS with lone surrogates
    (``surrogateescape``), which a UTF-8 terminal, a JSON file or a manifest refuses. Such a name is
    shown as ``bad\\xff.json``: still recognisable, and safe to print or store.
    """
    try:
        data = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:  # a surrogate that did not come from the OS (e.g. a JSON "\ud800" escape)
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return data.decode("utf-8", "backslashreplace")


def display_path(path: str | os.PathLike[str] | bytes) -> str:
    """A path as text that can always be printed or written to JSON (see ``printable``)."""
    return printable(os.fsdecode(path))


class DemoError(WebAgentError):
    """Base class for demonstration errors."""


class DemoLoadError(DemoError):
    """A demo file that could not be read. ``path`` is the file, ``reason`` says why in one line."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = Path(path)
        self.reason = printable(reason)
        super().__init__(f"{display_path(self.path)}: {self.reason}")


class DemoFileError(DemoLoadError):
    """The bytes are not a readable JSON document (truncated .gz, invalid JSON, missing file)."""


class DemoSchemaError(DemoLoadError):
    """Valid JSON, but not a demo of the expected schema (another format, or fields that fail validation)."""


class EmptyDemoError(DemoLoadError):
    """A demo with no actions: nothing to learn from."""


class UnknownTaskError(DemoLoadError):
    """A raw recording whose task name is not a known MiniWoB++ task (no field extractor for it)."""


class DemoExistsError(DemoLoadError):
    """The file an import would write already exists; imports never overwrite a file."""


class MalformedRecordingError(DemoError, ValueError):
    """Part of a raw MiniWoB++ recording has the wrong shape (``states[3].action`` a string, a DOM node with no
    tag...). Raised by the parsers, which do not know the file; the importer re-raises it as a DemoSchemaError
    that names the file."""


class ImportTargetError(DemoError, ValueError):
    """An import whose output folder could overwrite its input (the same folder, or one inside it)."""


class RecorderError(DemoError):
    """The recorder could not open the page or capture the user's actions."""


class ReplayError(DemoError):
    """A demo that cannot be replayed at all (no seed for a MiniWoB episode, unknown task...)."""
