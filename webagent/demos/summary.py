"""Plain functions behind the ``webagent demos`` commands: they return data or text, the CLI prints it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from webagent.core import Click, DoubleClick, Hover, Press, Type
from webagent.demos.errors import DemoLoadError, display_path
from webagent.demos.format import Demo, Unresolved
from webagent.demos.io import SkippedPath
from webagent.demos.miniwob_import import ImportReport, import_miniwob_dir, load_demos_or_recordings


def describe_action(demo: Demo, index: int) -> str:
    """``Click <button> "Login"`` style text for step ``index``, naming the target as the demo saw it."""
    step = demo.steps[index]
    action = step.action
    element = step.observation.element(action.ref) if action.ref is not None else None
    where = f"<{element.tag}> {element.text[:30]!r}" if element is not None and element.text else (
        f"<{element.tag}>" if element is not None else f"ref {action.ref}")
    if isinstance(action, (Click, DoubleClick, Hover)):
        return f"{type(action).__name__} {where} (ref {action.ref})"
    if isinstance(action, Press):
        return f"Press {action.key} on {where} (ref {action.ref})"
    if isinstance(action, Type):
        return f"Type {action.text!r} into {where} (ref {action.ref})"
    return f"Unresolved: {action.reason}" + (f" on {where}" if action.ref is not None else "")


def summarise(demo: Demo) -> str:
    """Goal, numbered actions, and outcome, as readable lines."""
    outcome = "unknown outcome" if demo.reward is None else f"reward {demo.reward:g} ({'success' if demo.success else 'failure'})"
    lines = [f"task: {demo.task or '-'}", f"goal: {demo.goal}"]
    if demo.goal.fields:
        lines.append("fields: " + ", ".join(f"{k}={v!r}" for k, v in demo.goal.fields.items()))
    lines += [f"  {i + 1}. {describe_action(demo, i)}" for i in range(len(demo.steps))]
    lines.append(f"outcome: {outcome}; source: {demo.provenance.source or demo.provenance.recorder}")
    return "\n".join(lines)


@dataclass
class ValidationReport:
    """What a demo directory holds: good demos, bad files with reasons, paths not read, and per-task counts."""

    directory: Path
    demos: list[Demo] = field(default_factory=list)
    errors: list[DemoLoadError] = field(default_factory=list)
    skipped: list[SkippedPath] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors

    @property
    def successful(self) -> int:
        return sum(d.success for d in self.demos)

    @property
    def unresolved_steps(self) -> int:
        return sum(isinstance(s.action, Unresolved) for d in self.demos for s in d.steps)

    def by_task(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for demo in self.demos:
            counts[demo.task or "-"] = counts.get(demo.task or "-", 0) + 1
        return dict(sorted(counts.items()))

    def lines(self) -> list[str]:
        out = [f"{display_path(self.directory)}: {len(self.demos)} demos ({self.successful} successful), "
               f"{self.unresolved_steps} unresolved steps, {len(self.errors)} bad files"
               + (f", {len(self.skipped)} paths skipped" if self.skipped else "")]
        out += [f"  {task}: {n}" for task, n in self.by_task().items()]
        out += [f"  ERROR {e}" for e in self.errors]
        out += [f"  WARNING skipped {s}" for s in self.skipped]
        return out


def validate_dir(directory: str | Path) -> ValidationReport:
    """``webagent demos validate DIR`` (raw MiniWoB++ recordings are imported on the fly, as training does)."""
    loaded = load_demos_or_recordings(directory)
    return ValidationReport(Path(directory), loaded.demos, loaded.errors, loaded.skipped)


def show(directory: str | Path) -> list[str]:
    """``webagent demos show DIR``: every demo summarised, then the bad files, then the paths skipped (raw MiniWoB++
    recordings are imported on the fly, as training does)."""
    loaded = load_demos_or_recordings(directory)
    return ([summarise(d) for d in loaded.demos] + [f"ERROR {e}" for e in loaded.errors]
            + [f"WARNING skipped {s}" for s in loaded.skipped])


def import_miniwob(src: str | Path, dst: str | Path) -> ImportReport:
    """``webagent demos import-miniwob SRC DST``."""
    return import_miniwob_dir(src, dst)


def import_lines(report: ImportReport, dst: str | Path) -> list[str]:
    """The import's summary line, then one line per failed file and per path skipped."""
    counts = f"{len(report.errors)} failed" + (f", {len(report.skipped)} paths skipped" if report.skipped else "")
    out = [f"imported {len(report.imported)} of {report.files} files into {display_path(dst)} ({counts})"]
    out += [f"  ERROR {e}" for e in report.errors]
    out += [f"  WARNING skipped {s}" for s in report.skipped]
    return out
