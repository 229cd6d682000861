"""Step logs of a run: a readable line per step on the console (rich, plain when not a terminal) and an
optional JSON-lines file (one object per step, then one for the result)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO

from rich.console import Console

from webagent.core.text import markup_safe
from webagent.runtime.result import RunResult, StepRecord


class StepLog:
    def __init__(self, console: Console | None = None, jsonl: Path | None = None) -> None:
        self.console = console
        self.jsonl = jsonl
        self._file: IO[str] | None = None
        if jsonl is not None:
            jsonl.parent.mkdir(parents=True, exist_ok=True)
            self._file = jsonl.open("w", encoding="utf-8")

    def step(self, record: StepRecord) -> None:
        if self.console is not None:
            t = record.timings
            verb = "would do" if not record.acted else "did"
            self.console.print(
                f"[bold]{record.index:>3}[/bold] {verb} {markup_safe(record.describe())}  "
                f"[dim]observe {t.observe_ms:.1f} "
                f"featurize {t.featurize_ms:.1f} infer {t.infer_ms:.1f} act {t.act_ms:.1f} ms[/dim]",
                markup=True, highlight=False, soft_wrap=True,
            )
        if self._file is not None:
            self._file.write(json.dumps({"event": "step", **record.model_dump(mode="json")}) + "\n")
            self._file.flush()

    def end(self, result: RunResult) -> None:
        if self.console is not None:
            mark = {True: "[green]success[/green]", False: "[red]failed[/red]", None: "[yellow]stopped[/yellow]"}
            why = "" if result.stop == "success" else f" ({result.stop})"  # "success ... (success)" says it twice
            self.console.print(f"{mark[result.success]} after {len(result.steps)} steps{why}: "
                               f"{markup_safe(result.reason)}",
                               markup=True, highlight=False, soft_wrap=True)
        if self._file is not None:
            summary = result.model_dump(mode="json", exclude={"steps"})
            self._file.write(json.dumps({"event": "result", **summary}) + "\n")
            self._file.close()
            self._file = None
