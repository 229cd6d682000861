"""Finding and killing the OS processes of one Chromium instance (Linux /proc), so restarts leak nothing.

Each AsyncBrowser launches Chromium with a unique ``--webagent-instance=<id>`` switch (Chromium ignores unknown
switches) so its main process can be found; Playwright starts Chromium as a process-group leader, so every
helper process (zygote, renderers, utility) shares the main process's pid as its process group id.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

PROC = Path("/proc")
MARKER_SWITCH = "--webagent-instance="


def _read_stat(pid_dir: Path) -> tuple[str, int] | None:
    """(state, pgid) of a process, or None if it is gone."""
    try:
        stat = (pid_dir / "stat").read_text()
    except OSError:
        return None
    # The command name (field 2) is in parentheses and may contain spaces: split after the last ')'.
    fields = stat[stat.rindex(")") + 2:].split()
    return fields[0], int(fields[2])


def find_main_pid(marker: str) -> int | None:
    """The pid of the browser process launched with ``MARKER_SWITCH + marker`` (not its helpers)."""
    needle = (MARKER_SWITCH + marker).encode()
    for pid_dir in PROC.iterdir():
        if not pid_dir.name.isdigit():
            continue
        try:
            args = (pid_dir / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if needle in args and not any(a.startswith(b"--type=") for a in args):
            return int(pid_dir.name)
    return None


def group_pids(pgid: int) -> list[int]:
    """Live (non-zombie) processes in process group ``pgid``."""
    out = []
    for pid_dir in PROC.iterdir():
        if pid_dir.name.isdigit():
            stat = _read_stat(pid_dir)
            if stat is not None and stat[1] == pgid and stat[0] != "Z":
                out.append(int(pid_dir.name))
    return out


def kill_group(pgid: int) -> None:
    """SIGKILL every process of the group; a no-op when it is already gone."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
