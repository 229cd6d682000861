"""Training checkpoints: one torch file per save, written atomically, loadable with ``weights_only=True``.

pi_w's scores and the replay buffer are stored in their own file formats (``WorkflowPolicy.save_scores``,
``ReplayBuffer.save``) as bytes inside the checkpoint, so their validation on load is reused as is.
"""

from __future__ import annotations

import io
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_bytes
from webagent.core.observation import Observation
from webagent.workflows.buffer import ReplayBuffer

CHECKPOINT_FORMAT = "webagent.training-checkpoint"
CHECKPOINT_VERSION = 2  # 2: DOMnet 4 weights (every action kind, a stop head), which version 1's do not fit
CHECKPOINT_FILE = "checkpoint.pt"  # in a run folder: the last checkpoint, what resuming continues from


class CheckpointError(WebAgentError):
    """A training checkpoint that cannot be read or does not belong to this run."""


def save_checkpoint(path: Path, state: dict[str, Any]) -> Path:
    buffer = io.BytesIO()
    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **state}, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, EOFError, ValueError, pickle.UnpicklingError) as error:
        raise CheckpointError(f"{path}: not a readable checkpoint ({error})") from error
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a {CHECKPOINT_FORMAT} file")
    if state.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path}: version {state.get('version')}, this webagent reads {CHECKPOINT_VERSION} "
                              "(a run of another webagent, whose network this one cannot continue: start a new run)")
    return state


def require_checkpoint(run_dir: Path) -> Path:
    """The checkpoint resuming ``run_dir`` continues from. Without one there is nothing to resume: starting over
    instead would replace the folder's record of the earlier run, so this refuses before anything is touched."""
    path = Path(run_dir) / CHECKPOINT_FILE
    if not path.is_file():
        why = "no such folder" if not path.parent.is_dir() else "a run writes one every checkpoint_every steps"
        raise CheckpointError(f"{path}: no checkpoint to resume from ({why}); nothing in {path.parent} was "
                              "changed. To start over there, train without resuming (that replaces its "
                              "metrics.jsonl), or give another run folder")
    return path


def checkpoint_observations(run_dir: Path) -> list[Observation]:
    """The pages of the episodes in the replay buffer of ``run_dir``'s checkpoint: real observations of the task,
    for checking an export against. Empty when the run has no readable checkpoint (the check then uses only its
    synthetic pages)."""
    path = Path(run_dir) / CHECKPOINT_FILE
    if not path.is_file():
        return []
    try:
        buffer = from_file_bytes(ReplayBuffer.load, load_checkpoint(path)["buffer"], ".json.gz")
    except (WebAgentError, KeyError, TypeError):
        return []
    return [step.observation for episode in buffer.episodes() for step in episode.steps]


def file_bytes(save: Callable[[Path], object], suffix: str) -> bytes:
    """What ``save(path)`` writes, as bytes."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"data{suffix}"
        save(path)
        return path.read_bytes()


def from_file_bytes(load: Callable[[Path], Any], data: bytes, suffix: str) -> Any:
    """``load(path)`` of a file holding ``data``."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"data{suffix}"
        path.write_bytes(data)
        return load(path)


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    return {"numpy": rng.bit_generator.state, "torch": torch.get_rng_state()}


def restore_rng(rng: np.random.Generator, state: dict[str, Any]) -> None:
    rng.bit_generator.state = state["numpy"]
    torch.set_rng_state(state["torch"])
