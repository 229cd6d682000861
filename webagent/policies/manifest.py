"""The policy manifest: one JSON file that says everything a runtime needs to run an exported policy.

``policies/NAME.json`` names its ONNX network (``models/NAME.onnx``, a path relative to the manifest) with the
network's sha256, the goal kind it was trained for, the featurizer settings (so the runtime featurises exactly as
training did), the action limits, the learned workflows in the paper's notation, training provenance and
validation metrics. This module is numpy/pydantic only: the export layer writes manifests, the torch-free runtime
reads them.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_text
from webagent.policies.featurize import INPUT_NAMES
from webagent.policies.featurizer_config import FeaturizerConfig

MANIFEST_FORMAT = "webagent.policy"
MANIFEST_VERSION = 2  # 2: DOMnet v2 takes tree_spans (document-ordered runs) instead of tree_groups

GoalKind = Literal["structured", "language"]


class ManifestError(WebAgentError):
    """A policy manifest that cannot be read or is invalid: names the file and the reason."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path, self.reason = Path(path), reason
        super().__init__(f"{self.path}: {reason}")


class ModelFile(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    path: str = Field(description="the ONNX file, relative to the manifest's folder")
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    opset: int
    input_names: tuple[str, ...] = INPUT_NAMES
    output_names: tuple[str, ...]


class ActionLimits(BaseModel):
    """Safety limits the runtime enforces by default (a caller may tighten or widen them per run)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_steps: int = Field(default=10, ge=1, description="actions per run")
    allowed_origins: tuple[str, ...] = Field(
        default=(), description="origins besides the start page's that a run may visit; empty = same origin only"
    )


class LearnedWorkflows(BaseModel):
    """pi_w as it was at export: every demo's best workflow and top lattice edges, in the paper's notation."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    rendered: str
    n_demos: int = Field(ge=0)
    scores: dict[str, Any] | None = Field(default=None, description="WorkflowPolicy.scores_json(), if given")


class PolicyManifest(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["webagent.policy"] = MANIFEST_FORMAT
    format_version: int = MANIFEST_VERSION
    name: str = Field(min_length=1)
    model: ModelFile
    goal_kind: GoalKind
    featurizer: FeaturizerConfig
    limits: ActionLimits = ActionLimits()
    workflows: LearnedWorkflows | None = None
    provenance: dict[str, Any] = Field(default_factory=dict)
    metrics: dict[str, Any] = Field(default_factory=dict)
    created: str = Field(description="ISO 8601 time of export")
    webagent_version: str

    def model_path(self, manifest_path: str | os.PathLike[str]) -> Path:
        """Where the ONNX file lies for a manifest read from ``manifest_path``."""
        return (Path(manifest_path).parent / self.model.path).resolve()

    def save(self, path: str | os.PathLike[str]) -> Path:
        return atomic_write_text(path, self.model_dump_json(indent=2) + "\n")


def sha256_of(path: str | os.PathLike[str]) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_manifest(path: str | os.PathLike[str]) -> PolicyManifest:
    """Read and validate a manifest; ManifestError names the file and what is wrong with it."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as error:
        raise ManifestError(path, "no such policy manifest") from error
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ManifestError(path, f"not a readable JSON file ({error})") from error
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise ManifestError(path, f"not a {MANIFEST_FORMAT} manifest (format={data.get('format') if isinstance(data, dict) else None!r})")
    if data.get("format_version") != MANIFEST_VERSION:
        raise ManifestError(path, f"manifest format version {data.get('format_version')}, this webagent reads "
                                  f"{MANIFEST_VERSION} (an older webagent's network takes other inputs: retrain it)")
    try:
        manifest = PolicyManifest.model_validate(data)
    except ValidationError as error:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in error.errors()[:5])
        raise ManifestError(path, f"invalid manifest ({problems})") from error
    if manifest.model.input_names != INPUT_NAMES:
        raise ManifestError(path, f"model inputs {list(manifest.model.input_names)} are not this webagent's "
                                  f"featurizer outputs {list(INPUT_NAMES)}")
    return manifest
