"""What a user reads to see why a policy fails: each failed test episode as a record (goal, actions and their
targets, reward, why it ended), and one line saying where failures cluster (after how many actions, which kind
of action last, on which element). Both evaluation paths write them: the runtime's (an exported policy) and
training's (a network in torch)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from webagent.core.actions import Action, Terminate
from webagent.core.files import atomic_write_text
from webagent.core.observation import Observation

TARGET_TEXT_CHARS = 80


def target_of(action: Action, obs: Observation) -> tuple[str, str]:
    """The tag and text (else value, else id) of the element ``action`` acts on in ``obs``; ("", "") for none."""
    element = None if isinstance(action, Terminate) else obs.element(action.ref)
    if element is None:
        return "", ""
    return element.tag, (element.text or element.value or element.id)[:TARGET_TEXT_CHARS]


class FailedEpisode(BaseModel):
    """One failed episode, as ``--failures DIR`` keeps it (``seed-N/failure.json``)."""

    model_config = ConfigDict(frozen=True)

    seed: int
    goal: str
    actions: tuple[str, ...]
    targets: tuple[str, ...]  # "<button> 'Submit'" per action, "" where it has no element
    reward: float | None  # None: the runtime's runs report success, not a reward
    reason: str


def describe_target(tag: str, text: str) -> str:
    return f"<{tag}> {text!r}" if tag else ""


def where_failures_cluster(failures: Sequence[FailedEpisode], episodes: int) -> str:
    """One line: how many failed, and the commonest length, last action kind and last target among them."""
    if not failures:
        return f"no failures in {episodes} episodes"

    def commonest(values: list[str], shown: str) -> str:
        value, count = Counter(values).most_common(1)[0]
        return f"{shown.format(value)} ({count} of {len(failures)})"

    lengths = [str(len(f.actions)) for f in failures]
    kinds = [f.actions[-1].split("(", 1)[0] if f.actions else "none" for f in failures]
    targets = [f.targets[-1] if f.targets and f.targets[-1] else "no element" for f in failures]
    reasons = [f.reason.split(":", 1)[0][:60] or "unknown" for f in failures]
    return (f"{len(failures)} of {episodes} failed; most end after {commonest(lengths, '{} actions')}, the last "
            f"one {commonest(kinds, '{}')} on {commonest(targets, '{}')}; ended by {commonest(reasons, '{}')}")


def failure_folder(root: Path, seed: int) -> Path:
    return root / f"seed-{seed}"


def keep_failure(root: Path, record: FailedEpisode) -> Path:
    """Write ``record`` as ``seed-N/failure.json`` under ``root`` (beside what the run left there: its
    screenshots, its step log or its episode)."""
    folder = failure_folder(root, record.seed)
    folder.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(folder / "failure.json", record.model_dump_json(indent=1))
