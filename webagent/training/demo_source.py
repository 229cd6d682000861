"""The demos a training run starts from: a folder of webagent demos, or raw MiniWoB++ recordings imported on the fly.

A file is raw when its JSON has ``states`` and no ``schema_name``. Only successful demos are used (reward > 0,
or no reward recorded, as with demos a person just recorded); files are taken in sorted order up to ``limit``.
A reward that is not a finite number is the file's error, never a success. File names are reported with
``display_path``, so a name that is not UTF-8 can still be printed and stored in the run's manifest.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from webagent.core.errors import WebAgentError
from webagent.demos.errors import DemoLoadError, display_path
from webagent.demos.format import Demo
from webagent.demos.io import scan_demo_files
from webagent.demos.miniwob_import import load_demo_or_recording


class TrainingDemosError(WebAgentError, ValueError):
    """No usable demos, or demos of several tasks in one folder."""


@dataclass
class DemoSelection:
    demos: list[Demo]
    files: list[str]  # the files the demos came from, in order (as display_path writes them)
    skipped: list[str] = field(default_factory=list)  # "file: reason", and paths under the folder not read
    left_out: int = 0  # demo files not read because ``limit`` was reached

    @property
    def task(self) -> str | None:
        """The task the demos were recorded on (all must agree)."""
        tasks = {d.task for d in self.demos if d.task}
        if len(tasks) > 1:
            raise TrainingDemosError(f"the demos come from several tasks ({', '.join(sorted(tasks))}): pass --task")
        return next(iter(tasks), None)


def unsuccessful(demo: Demo, min_reward: float = 0.0) -> bool:
    """A demo whose recorded reward says it failed: not above 0, or below ``min_reward`` (none recorded: kept)."""
    return demo.reward is not None and (demo.reward <= 0 or demo.reward < min_reward)


def select_demos(directory: str | Path, limit: int | None = None, min_reward: float = 0.0) -> DemoSelection:
    """The first ``limit`` successful demos under ``directory`` (sorted by file name; reward > 0 and >= ``min_reward``,
    or no reward recorded); bad files are skipped with their reason. Raises TrainingDemosError when none is usable."""
    selection = DemoSelection([], [])
    scan = scan_demo_files(directory)
    selection.skipped += [str(skipped) for skipped in scan.skipped]
    files = scan.files
    for index, path in enumerate(files):
        if limit is not None and len(selection.demos) >= limit:
            selection.left_out = len(files) - index
            break
        try:
            demo = load_demo_or_recording(path)
        except DemoLoadError as error:
            selection.skipped.append(f"{display_path(path.name)}: {error.reason}")
            continue
        if unsuccessful(demo, min_reward):
            selection.skipped.append(f"{display_path(path.name)}: unsuccessful demo (reward {demo.reward})")
            continue
        selection.demos.append(demo)
        selection.files.append(display_path(path))
    if not selection.demos:
        detail = "; ".join(selection.skipped[:3]) or "no .json / .json.gz files"
        raise TrainingDemosError(f"{display_path(directory)}: no usable demos ({detail})")
    return selection
