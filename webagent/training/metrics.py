"""The run's record: one JSON line per control step or evaluation, and a learning-curve PNG drawn from it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from webagent.core.files import atomic_write_bytes, atomic_write_text


class MetricsLog:
    """Append-only JSONL; ``truncate_after(step)`` drops what an interrupted run wrote after its last checkpoint."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, record: dict[str, Any]) -> None:
        with self.path.open("a", encoding="utf-8") as handle:
            handle.write(json.dumps(record) + "\n")

    def read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        return [json.loads(line) for line in self.path.read_text(encoding="utf-8").splitlines() if line.strip()]

    def truncate_after(self, step: int) -> None:
        kept = [r for r in self.read() if r.get("step", 0) <= step]
        atomic_write_text(self.path, "".join(json.dumps(r) + "\n" for r in kept))


def plot_curve(records: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Validation success and exploration success against training episodes."""
    import io

    import matplotlib

    matplotlib.use("Agg")  # files only: no display on servers and CI
    import matplotlib.pyplot as plt

    evals = [r for r in records if r.get("kind") == "eval"]
    steps = [r for r in records if r.get("kind") == "step"]
    figure, axis = plt.subplots(figsize=(6, 3.5), dpi=100)
    if steps:
        axis.plot([r["episodes"] for r in steps], [r["explore_success"] for r in steps], color="0.7", lw=1,
                  label="exploration success (per step)")
    if evals:
        axis.plot([r["episodes"] for r in evals], [r["success_rate"] for r in evals], "o-", color="C0", lw=2,
                  label="validation success (test seeds)")
    axis.set_xlabel("training episodes")
    axis.set_ylabel("success rate")
    axis.set_ylim(-0.02, 1.02)
    axis.set_title(title, fontsize=10)
    axis.grid(alpha=0.3)
    axis.legend(loc="lower right", fontsize=8)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())
