"""Where the benchmarks read and write (the shared demos and published numbers, ``benchmarks/results/``), and
writing a benchmark's results markdown without losing the hand-written notes in it.

Each script under ``benchmarks/`` regenerates ``benchmarks/results/<name>.md`` from its measurements, but some of
those files also carry hand-written notes (what the numbers mean, runs summarised by hand). Rewriting the file
from scratch would delete them, so the notes sit below one marker line, ``MARKER``, and every script writes its
file through ``write_results_markdown``, which replaces only the part above it.
"""

from __future__ import annotations

import os
from pathlib import Path

from webagent.core.files import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SHARED = Path(os.environ.get("WEBAGENT_SHARED", ROOT.parent / "shared"))  # ../shared unless WEBAGENT_SHARED says
MINIWOB_DEMOS = SHARED / "demos" / "miniwob"
HUMAN_DEMOS = MINIWOB_DEMOS / "2017-10-16_second-turk"  # about 32 human demos per task: the suite's source
PUBLISHED = SHARED / "reference" / "published-results.json"

MARKER = "<!-- notes: hand-written below this line; benchmarks/*.py keep it when they rewrite the file -->"


def write_results_markdown(path: str | os.PathLike[str], generated: str) -> Path:
    """Write ``generated`` to ``path``, then everything the existing file holds from its ``MARKER`` line onward,
    byte for byte (nothing is kept when the file or the marker is absent, so then ``generated`` is the file).
    The write is atomic: a reader sees the old file or the new one, never half."""
    target = Path(path)
    old = target.read_text() if target.exists() else ""
    start = old.find(MARKER)
    if start >= 0:
        generated = generated.rstrip("\n") + "\n\n" + old[start:]
    return atomic_write_text(target, generated)
