"""Live training progress: a rich panel on a terminal, plain lines (about every few seconds) elsewhere."""

from __future__ import annotations

import logging
import time
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.markup import escape
from rich.table import Table

PLAIN_EVERY_S = 10.0


class _ToProgress(logging.Handler):
    """webagent's warnings (a browser restarted under a training run...) as lines of the progress display, so
    they show above the live panel instead of being torn by it."""

    def __init__(self, progress: Progress) -> None:
        super().__init__(logging.WARNING)
        self.progress = progress

    def emit(self, record: logging.LogRecord) -> None:
        self.progress.log(f"[yellow]{escape(self.progress.title)}: {escape(record.getMessage())}[/yellow]")


class Progress:
    def __init__(self, title: str, console: Console | None = None, enabled: bool = True) -> None:
        self.title = title
        self.console = console or Console(stderr=True)
        self.enabled = enabled
        self.fields: dict[str, Any] = {}
        self._live: Live | None = None
        self._last_line = 0.0
        self._handler: logging.Handler | None = None

    def __enter__(self) -> Progress:
        if self.enabled:
            self._handler = _ToProgress(self)
            logging.getLogger("webagent").addHandler(self._handler)
        if self.enabled and self.console.is_terminal:
            self._live = Live(self._table(), console=self.console, refresh_per_second=4, transient=False)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._handler is not None:
            logging.getLogger("webagent").removeHandler(self._handler)
            self._handler = None
        if self._live is not None:
            self._live.update(self._table())
            self._live.__exit__(*exc)
            self._live = None

    def _table(self) -> Table:
        table = Table(title=self.title, show_header=False, min_width=40)
        for key, value in self.fields.items():
            table.add_row(key, f"{value:.3f}" if isinstance(value, float) else str(value))
        return table

    def update(self, force_line: bool = False, **fields: Any) -> None:
        self.fields.update(fields)
        if not self.enabled:
            return
        if self._live is not None:
            self._live.update(self._table())
            return
        now = time.monotonic()
        if force_line or now - self._last_line >= PLAIN_EVERY_S:
            self._last_line = now
            shown = "  ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in self.fields.items())
            self.console.print(f"[{self.title}] {shown}", highlight=False, soft_wrap=True)

    def log(self, message: str) -> None:
        if self.enabled:
            self.console.print(message, highlight=False)
