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

CHECKPOINT_FORMAT = "webagent.training-checkpoint"
CHECKPOINT_VERSION = 1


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
        raise CheckpointError(f"{path}: version {state.get('version')}, this webagent reads {CHECKPOINT_VERSION}")
    return state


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
