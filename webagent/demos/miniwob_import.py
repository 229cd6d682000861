"""Import raw MiniWoB++ recordings (``{utterance, states, reward, rawReward}``) as webagent Demos.

The task name comes from the recording's directory (``<collection>/<task>/<task>_<id>.json.gz``) or, failing
that, from its file name; the goal's fields from the recording's ``fields`` when present, else from
``miniwob.fields``' extractor for the task. Demos of every outcome are imported with their raw reward
recorded (``Demo.reward``); training code picks ``reward >= 1`` itself.

Recordings are untrusted input. Anything wrong with one file (bad JSON, a part of the wrong shape, a reward
that is not a finite number, a name that is not UTF-8) is a DemoLoadError naming that file, and the import
goes on with the others. An import never overwrites a file, and refuses an output folder that is, or lies
inside, its input folder.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from webagent import __version__
from webagent.core import PRESS_KEYS, Click, DoubleClick, Goal, Observation, Press, Type
from webagent.demos.errors import (
    DemoExistsError,
    DemoFileError,
    DemoLoadError,
    DemoSchemaError,
    EmptyDemoError,
    ImportTargetError,
    MalformedRecordingError,
    UnknownTaskError,
    display_path,
)
from webagent.demos.format import Demo, DemoAction, DemoStep, Provenance, Unresolved
from webagent.demos.io import MINIWOB_PREFIX as TASK_PREFIX
from webagent.demos.io import (
    LoadedDemos, SkippedPath, demo_from_json, load_demo_folder, read_json, save_new_demo, scan_demo_files,
    summarise_validation_error,
)
from webagent.demos.miniwob_events import (
    FORMATTED_INPUTS,
    Chunk,
    Snapshot,
    check_states,
    final_snapshot,
    key_label,
    parse_events,
)

RECORDER = f"miniwob-plusplus-recorder (imported by webagent {__version__})"
_REQUIRED_KEYS = ("utterance", "states")


def is_known_task(name: str) -> bool:
    """A MiniWoB++ task we can build a goal for (one with a field extractor in the miniwob package)."""
    from webagent.tasks.fields import field_extractor  # the tasks layer loads Playwright: only when asked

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
    if recorded is not None and not isinstance(recorded, dict):
        raise DemoSchemaError(path, f"'fields' should be an object, found {type(recorded).__name__}")
    if recorded is not None:
        bad = next((k for k, v in recorded.items() if isinstance(v, (dict, list)) or v is None), None)
        if bad is not None:
            raise DemoSchemaError(path, f"'fields'.{bad} should be a string, found {type(recorded[bad]).__name__}")
        fields = {str(k): str(v) for k, v in recorded.items()}
    else:
        from webagent.tasks.fields import field_extractor

        extractor = field_extractor(task)
        if extractor is None:
            raise UnknownTaskError(path, f"unknown MiniWoB++ task {task!r}")
        try:
            fields = {str(k): str(v) for k, v in extractor(utterance)}
        except ValueError as e:  # the utterance does not match the task's pattern
            raise DemoSchemaError(path, f"cannot read the goal fields of {task!r}: {e}") from None
    try:
        return Goal(utterance=utterance, fields=fields)
    except ValidationError as e:  # e.g. an empty utterance and no fields
        raise DemoSchemaError(path, f"no usable goal: {summarise_validation_error(e)}") from None


def reward_of(raw: dict[str, Any], path: Path) -> float | None:
    """``rawReward`` (the task's own score), else ``reward``; None when neither is recorded.

    A reward that is not a finite number is an error, not a missing reward: training counts a demo without a
    reward as a success, so a NaN must never pass as one."""
    for key in ("rawReward", "reward"):
        value = raw.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DemoSchemaError(path, f"{key!r} should be a number, found {type(value).__name__}")
        if not math.isfinite(value):
            raise DemoSchemaError(path, f"{key!r} is {value}, not a finite number")
        return float(value)
    return None


_KIND_NAMES = {"click": "click", "dblclick": "double-click", "type": "type"}


def chunk_to_action(chunk: Chunk) -> DemoAction:
    """A chunk becomes Click/DoubleClick/Type when its target is a leaf that accepts it, and a key of ``PRESS_KEYS``
    pressed without modifiers a Press on its target; otherwise an Unresolved step that says why (workflow induction
    can skip or resolve it with the lattice's shortcut rules)."""
    element = chunk.target_element
    if chunk.kind == "hotkey":
        if len(chunk.keys) == 1 and chunk.keys[0] in PRESS_KEYS and element is not None and not element.is_text:
            return Press(ref=element.ref, key=chunk.keys[0])
        return Unresolved(reason=f"hotkey {key_label(chunk.keys)}", ref=chunk.target)
    kind = _KIND_NAMES[chunk.kind]
    if element is None:
        return Unresolved(reason=f"{kind} target ref {chunk.target} not in the snapshot", ref=chunk.target)
    if not element.is_leaf:
        return Unresolved(reason=f"{kind} on non-leaf <{element.tag}>", ref=element.ref)
    if chunk.kind == "click":
        return Click(ref=element.ref)
    if chunk.kind == "dblclick":
        return DoubleClick(ref=element.ref)
    if not element.is_typeable:
        return Unresolved(reason=f"typing {chunk.text!r} into <{element.tag}>", ref=element.ref)
    return Type(ref=element.ref, text=chunk.text)


def _resolve_formatted_types(actions: list[DemoAction], states: list[Snapshot],
                             stepped: list[bool]) -> list[DemoAction]:
    """``states[i + 1]`` is the page after action i. Types on formatted inputs, and those whose keys stepped the
    value (``stepped[i]``), take the value shown there."""
    out: list[DemoAction] = []
    for i, action in enumerate(actions):
        element = states[i].element(action.ref) if isinstance(action, Type) else None
        from_page = element is not None and (element.tag in FORMATTED_INPUTS or stepped[i])
        if isinstance(action, Type) and from_page and i + 1 < len(states):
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
    """Raw recording (parsed JSON) -> Demo. ``path`` names the file in errors and in provenance.

    Every problem with the recording is a DemoLoadError naming ``path``."""
    if not isinstance(raw, dict) or any(k not in raw for k in _REQUIRED_KEYS):
        found = sorted(map(str, raw))[:6] if isinstance(raw, dict) else type(raw).__name__
        raise DemoSchemaError(path, f"not a raw MiniWoB++ recording (needs {', '.join(_REQUIRED_KEYS)}; found {found})")
    try:
        return _convert(raw, task, path)
    except MalformedRecordingError as e:
        raise DemoSchemaError(path, str(e)) from None
    except ValidationError as e:
        raise DemoSchemaError(path, summarise_validation_error(e)) from None
    except RecursionError:
        raise DemoSchemaError(path, "nested too deeply") from None
    except (AttributeError, KeyError, TypeError, ValueError, IndexError, OverflowError) as e:
        # The checks above are meant to catch every bad shape; this names any they miss as this file's
        # error instead of stopping an import of thousands of files on it.
        raise DemoSchemaError(path, f"unreadable recording ({type(e).__name__}: {e})") from None


def _convert(raw: dict[str, Any], task: str, path: Path) -> Demo:
    check_states(raw["states"])
    reward = reward_of(raw, path)
    goal = goal_for(raw, task, path)
    chunks = [c for c in parse_events(raw["states"]) if c.target is not None]  # no target: the instruction box
    if not chunks:
        raise EmptyDemoError(path, "no actions recorded (only scrolls, stray keys or clicks outside the task)")
    last = final_snapshot(raw["states"])
    snapshots = [c.snapshot for c in chunks] + ([last] if last is not None else [])
    actions = _resolve_formatted_types([chunk_to_action(c) for c in chunks], snapshots, [c.stepped for c in chunks])
    steps = tuple(
        DemoStep(observation=_observation(goal, chunk.snapshot, i), action=action)
        for i, (chunk, action) in enumerate(zip(chunks, actions))
    )
    return Demo(
        task=f"{TASK_PREFIX}{task}",
        goal=goal,
        steps=steps,
        final_observation=_observation(goal, last, len(steps)) if last is not None else None,
        reward=reward,
        provenance=Provenance(source=display_path(path), recorder=RECORDER),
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
    """What an import did: the files imported, the files that failed (each with its reason), and the paths
    under the input folder that were not read at all (folders named like demos, symlink loops...)."""

    imported: list[ImportedFile] = field(default_factory=list)
    errors: list[DemoLoadError] = field(default_factory=list)
    skipped: list[SkippedPath] = field(default_factory=list)

    @property
    def files(self) -> int:
        return len(self.imported) + len(self.errors)


def destination_for(path: Path, src_root: Path, dst: Path) -> Path:
    """Where the demo imported from ``path`` goes: the same relative path under ``dst``, as .json.gz."""
    relative = path.relative_to(src_root)
    return dst / relative.parent / (relative.name.removesuffix(".gz").removesuffix(".json") + ".json.gz")


def import_miniwob_files(files: Sequence[Path], src_root: Path, dst: Path | None) -> ImportReport:
    """Import each file; save it under ``dst`` at the same relative path (as .json.gz) unless ``dst`` is None.

    A destination that already exists is that file's error (DemoExistsError): two sources can map to one
    destination (``x.json`` and ``x.json.gz``), and an earlier import's output is never replaced."""
    report = ImportReport()
    for path in files:
        try:
            demo = import_miniwob_file(path)
            destination = destination_for(path, src_root, dst) if dst is not None else path
            if dst is not None:
                _save(demo, destination, path)
        except DemoLoadError as e:
            report.errors.append(e)
            continue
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


def _save(demo: Demo, destination: Path, source: Path) -> None:
    try:
        save_new_demo(demo, destination)
    except FileExistsError:
        raise DemoExistsError(source, f"{display_path(destination)} already exists (an import never overwrites a "
                                      "file)") from None
    except OSError as e:
        raise DemoFileError(source, f"cannot write {display_path(destination)} ({e.strerror or e})") from None


def check_import_target(src: Path, dst: Path) -> None:
    """Refuse an output folder that could overwrite the recordings: ``src`` itself, or a folder inside it (whose
    demos a later import would also read as recordings). Symlinks are resolved first."""
    if dst.exists() and not dst.is_dir():
        raise ImportTargetError(f"{display_path(dst)}: the output exists and is not a folder")
    real_src, real_dst = src.resolve(), dst.resolve()
    if real_dst == real_src:
        raise ImportTargetError(f"{display_path(dst)}: the output folder is the input folder; importing into it "
                                "would overwrite the raw recordings. Choose another output folder")
    if real_src in real_dst.parents:
        raise ImportTargetError(f"{display_path(dst)}: the output folder is inside the input folder "
                                f"{display_path(src)}; choose a folder outside it")


def import_miniwob_dir(src: str | Path, dst: str | Path | None) -> ImportReport:
    """Import every recording under ``src`` into ``dst`` (same layout); bad files are reported, not fatal.

    Raises DemoFileError when ``src`` is not a folder and ImportTargetError when ``dst`` could overwrite it."""
    src = Path(src)
    dst = Path(dst) if dst is not None else None
    scan = scan_demo_files(src)
    if dst is not None:
        check_import_target(src, dst)
    report = import_miniwob_files(scan.files, src, dst)
    report.skipped = scan.skipped
    return report


def is_raw_miniwob(data: object) -> bool:
    """A raw MiniWoB++ recording (its ``states``) rather than a webagent demo."""
    return isinstance(data, dict) and "states" in data and "schema_name" not in data


def load_demo_or_recording(path: Path) -> Demo:
    """A webagent demo file, or a raw MiniWoB++ recording imported on the fly (DemoLoadError with the reason)."""
    data = read_json(path)
    if is_raw_miniwob(data):
        return convert_recording(data, task_name_for(path), path)
    return demo_from_json(data, path)


def load_demos_or_recordings(directory: str | Path) -> LoadedDemos:
    """``load_demo_folder`` that also reads raw MiniWoB++ recordings, as training does."""
    return load_demo_folder(directory, load_demo_or_recording)
