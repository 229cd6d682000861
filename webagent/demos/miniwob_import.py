"""Import raw MiniWoB++ recordings (``{utterance, states, reward, rawReward}``) as webagent Demos.

The task name comes from the recording's directory (``<collection>/<task>/<task>_<id>.json.gz``) or, failing
that, from its file name; the goal's fields from the recording's ``fields`` when present, else from
``miniwob.fields``' extractor for the task. Demos of every outcome are imported with their raw reward
recorded (``Demo.reward``); training code picks ``reward >= 1`` itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from webagent import __version__
from webagent.core import Click, Goal, Observation, Type
from webagent.demos.errors import DemoLoadError, DemoSchemaError, EmptyDemoError, UnknownTaskError
from webagent.demos.format import Demo, DemoAction, DemoStep, Provenance, Unresolved
from webagent.demos.io import MINIWOB_PREFIX as TASK_PREFIX
from webagent.demos.io import demo_files, read_json, save_demo
from webagent.demos.miniwob_events import Chunk, Snapshot, final_snapshot, key_label, parse_events
from webagent.tasks.fields import field_extractor

RECORDER = f"miniwob-plusplus-recorder (imported by webagent {__version__})"
_REQUIRED_KEYS = ("utterance", "states")


def is_known_task(name: str) -> bool:
    """A MiniWoB++ task we can build a goal for (one with a field extractor in the miniwob package)."""
    return field_extractor(name) is not None


def task_name_for(path: Path) -> str:
    """The task a recording belongs to: its directory's name, else its file name up to the first '_'."""
    candidates = [path.parent.name, path.name.split("_", 1)[0].removesuffix(".gz").removesuffix(".json")]
    for name in candidates:
        if is_known_task(name):
            return name
    raise UnknownTaskError(path, f"unknown MiniWoB++ task (tried {', '.join(repr(c) for c in candidates)})")


def goal_for(raw: dict[str, Any], task: str, path: Path) -> Goal:
    utterance = raw["utterance"]
    if not isinstance(utterance, str):
        raise DemoSchemaError(path, f"'utterance' should be a string, found {type(utterance).__name__}")
    recorded = raw.get("fields")
    if isinstance(recorded, dict):
        fields = {str(k): str(v) for k, v in recorded.items()}
    else:
        extractor = field_extractor(task)
        if extractor is None:
            raise UnknownTaskError(path, f"unknown MiniWoB++ task {task!r}")
        try:
            fields = {str(k): str(v) for k, v in extractor(utterance)}
        except ValueError as e:  # the utterance does not match the task's pattern
            raise DemoSchemaError(path, f"cannot read the goal fields of {task!r}: {e}") from None
    return Goal(utterance=utterance, fields=fields)


def chunk_to_action(chunk: Chunk) -> DemoAction:
    """A chunk becomes Click/Type when its target is a leaf that accepts it; otherwise an Unresolved step
    that says why (workflow induction can skip or resolve it with the lattice's shortcut rules)."""
    element = chunk.target_element
    if chunk.kind == "hotkey":
        return Unresolved(reason=f"hotkey {key_label(chunk.keys)}", ref=chunk.target)
    if element is None:
        return Unresolved(reason=f"{chunk.kind} target ref {chunk.target} not in the snapshot", ref=chunk.target)
    if not element.is_leaf:
        return Unresolved(reason=f"{chunk.kind} on non-leaf <{element.tag}>", ref=element.ref)
    if chunk.kind == "click":
        return Click(ref=element.ref)
    if not element.is_typeable:
        return Unresolved(reason=f"typing {chunk.text!r} into <{element.tag}>", ref=element.ref)
    return Type(ref=element.ref, text=chunk.text)


# Inputs whose value the browser formats: keystrokes ("1038pm") do not spell the value ("22:38"), so the
# Type's text is the value the field took, which is also what the browser layer can set again.
FORMATTED_INPUTS = frozenset({"input_date", "input_time", "input_datetime-local", "input_month", "input_week"})


def _resolve_formatted_types(actions: list[DemoAction], states: list[Snapshot]) -> list[DemoAction]:
    """``states[i + 1]`` is the page after action i. Types on formatted inputs take the value shown there."""
    out: list[DemoAction] = []
    for i, action in enumerate(actions):
        element = states[i].element(action.ref) if isinstance(action, Type) else None
        if isinstance(action, Type) and element is not None and element.tag in FORMATTED_INPUTS and i + 1 < len(states):
            after = states[i + 1].element(action.ref)
            if after is not None and after.value:
                action = Type(ref=action.ref, text=after.value)
            else:
                action = Unresolved(reason=f"typing {action.text!r} left <{element.tag}> empty", ref=action.ref)
        out.append(action)
    return out


def _observation(goal: Goal, snapshot: Snapshot, step: int) -> Observation:
    return Observation(goal=goal, elements=snapshot.elements, step=step)


def convert_recording(raw: Any, task: str, path: Path) -> Demo:
    """Raw recording (parsed JSON) -> Demo. ``path`` names the file in errors and in provenance."""
    if not isinstance(raw, dict) or any(k not in raw for k in _REQUIRED_KEYS):
        found = sorted(raw)[:6] if isinstance(raw, dict) else type(raw).__name__
        raise DemoSchemaError(path, f"not a raw MiniWoB++ recording (needs {', '.join(_REQUIRED_KEYS)}; found {found})")
    if not isinstance(raw["states"], list):
        raise DemoSchemaError(path, "'states' should be a list")
    goal = goal_for(raw, task, path)
    chunks = [c for c in parse_events(raw["states"]) if c.target is not None]  # no target: the instruction box
    if not chunks:
        raise EmptyDemoError(path, "no actions recorded (only scrolls, stray keys or clicks outside the task)")
    last = final_snapshot(raw["states"])
    snapshots = [c.snapshot for c in chunks] + ([last] if last is not None else [])
    actions = _resolve_formatted_types([chunk_to_action(c) for c in chunks], snapshots)
    steps = tuple(
        DemoStep(observation=_observation(goal, chunk.snapshot, i), action=action)
        for i, (chunk, action) in enumerate(zip(chunks, actions))
    )
    raw_reward = raw.get("rawReward", raw.get("reward"))
    return Demo(
        task=f"{TASK_PREFIX}{task}",
        goal=goal,
        steps=steps,
        final_observation=_observation(goal, last, len(steps)) if last is not None else None,
        reward=float(raw_reward) if isinstance(raw_reward, (int, float)) else None,
        provenance=Provenance(source=str(path), recorder=RECORDER),
    )


def import_miniwob_file(path: str | Path, task: str | None = None) -> Demo:
    path = Path(path)
    task = task or task_name_for(path)
    if not is_known_task(task):
        raise UnknownTaskError(path, f"unknown MiniWoB++ task {task!r}")
    return convert_recording(read_json(path), task, path)


@dataclass(frozen=True)
class ImportedFile:
    source: Path
    destination: Path
    task: str
    reward: float | None
    steps: int
    unresolved: int


@dataclass
class ImportReport:
    imported: list[ImportedFile] = field(default_factory=list)
    errors: list[DemoLoadError] = field(default_factory=list)

    @property
    def files(self) -> int:
        return len(self.imported) + len(self.errors)


def import_miniwob_files(files: Sequence[Path], src_root: Path, dst: Path | None) -> ImportReport:
    """Import each file; save it under ``dst`` at the same relative path (as .json.gz) unless ``dst`` is None."""
    report = ImportReport()
    for path in files:
        try:
            demo = import_miniwob_file(path)
        except DemoLoadError as e:
            report.errors.append(e)
            continue
        relative = path.relative_to(src_root)
        destination = dst / relative.parent / (relative.name.removesuffix(".gz").removesuffix(".json") + ".json.gz") if dst else path
        if dst is not None:
            save_demo(demo, destination)
        report.imported.append(
            ImportedFile(
                source=path,
                destination=destination,
                task=(demo.task or "").removeprefix(TASK_PREFIX),
                reward=demo.reward,
                steps=len(demo.steps),
                unresolved=sum(isinstance(s.action, Unresolved) for s in demo.steps),
            )
        )
    return report


def import_miniwob_dir(src: str | Path, dst: str | Path | None) -> ImportReport:
    """Import every recording under ``src`` into ``dst`` (same layout); bad files are reported, not fatal."""
    src = Path(src)
    return import_miniwob_files(demo_files(src), src, Path(dst) if dst is not None else None)
