"""Writing a benchmark's results markdown without losing the hand-written notes in it.

Each script under ``benchmarks/`` regenerates ``benchmarks/results/<name>.md`` from its measurements, but some of
those files also carry hand-written notes (what the numbers mean, runs summarised by hand). Rewriting the file
from scratch would delete them, so the notes sit below one marker line, ``MARKER``, and every script writes its
file through ``write_results_markdown``, which replaces only the part above it.
"""

from __future__ import annotations

import os
from pathlib import Path

from webagent.core.files import atomic_write_text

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
