"""The policy manifest: one JSON file that says everything a runtime needs to run an exported policy.

``policies/NAME.json`` names its ONNX network (``models/NAME.onnx``, a path relative to the manifest) with the
network's sha256 and what its outputs mean (the action kinds it chooses among, whether it has a stop head), the
goal kind it was trained for, the featurizer settings (so the runtime featurises exactly as training did), the
action limits, the learned workflows in the paper's notation, training provenance and validation metrics. This
module is numpy/pydantic only: the export layer writes manifests, the torch-free runtime reads them.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from webagent.core.errors import WebAgentError
from webagent.core.limits import DEFAULT_MAX_STEPS, MAX_SECONDS_LIMIT, MAX_STEPS_LIMIT
from webagent.core.files import atomic_write_text
from webagent.policies.action_coding import ACTION_KINDS, LEGACY_ACTION_KINDS
from webagent.policies.featurize import HISTORY_INPUT_NAMES, INPUT_NAMES, PAGE_INPUT_NAMES
from webagent.policies.featurizer_config import FeaturizerConfig
from webagent.policies.goal_profile import GoalProfile

MANIFEST_FORMAT = "webagent.policy"
# 2: DOMnet v2 takes tree_spans (document-ordered runs) instead of tree_groups; 3: model.action_kinds and
# model.stop_head (DOMnet 4). A version 2 manifest reads as version 3 with their defaults, which is what its
# network is: clicks and typing, no stop head.
MANIFEST_VERSION = 3
READABLE_VERSIONS = (2, 3)

GoalKind = Literal["structured", "language"]

# A manifest is a file anyone can hand the runtime, so reading it is bounded too. It holds settings and pi_w's
# scores: a few hundred KB for tens of demos. Far larger is not a manifest, and reading it whole would be the
# first thing an oversized file costs.
MAX_MANIFEST_BYTES = 16 << 20
# Our manifests nest about 8 deep (workflow scores: demos > vertices > edges > edge). json.loads recurses per
# level, so a deeply nested file would otherwise end in RecursionError instead of a ManifestError.
MAX_MANIFEST_DEPTH = 64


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
    action_kinds: tuple[str, ...] = Field(default=LEGACY_ACTION_KINDS, description="the columns of type_logp, the "
                                          "first ones of webagent.policies.action_coding.ACTION_KINDS")
    stop_head: bool = Field(default=False, description="the graph computes stop_logp: p(the goal is done)")

    @field_validator("action_kinds")
    @classmethod
    def _known_kinds(cls, kinds: tuple[str, ...]) -> tuple[str, ...]:
        # Kinds are only ever appended to ACTION_KINDS, so every network's are a prefix of this webagent's or come
        # from a newer one.
        if len(kinds) < 2 or kinds != ACTION_KINDS[: len(kinds)]:
            raise ValueError(f"{list(kinds)[:12]} are not the first of this webagent's action kinds "
                             f"{list(ACTION_KINDS)} (a network from a newer webagent?)")
        return kinds

    @model_validator(mode="after")
    def _stop_output(self) -> ModelFile:
        if self.stop_head != ("stop_logp" in self.output_names):
            raise ValueError(f"stop_head is {self.stop_head} but output_names "
                             f"{'lack' if self.stop_head else 'have'} stop_logp")
        return self


class ActionLimits(BaseModel):
    """Safety limits the runtime enforces by default (a caller may tighten or widen them per run)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    # strict: JSON's ``true`` is not a step count (lax validation would read it as 1)
    max_steps: int = Field(default=DEFAULT_MAX_STEPS, ge=1, le=MAX_STEPS_LIMIT, strict=True,
                           description="actions per run")
    max_seconds: float = Field(default=120.0, gt=0, le=MAX_SECONDS_LIMIT, description="wall-clock limit of one run")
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
    sites: tuple[str, ...] = Field(default=(), description="what the policy was trained for, for `webagent run` "
                                   "to pick it: URL patterns (* within a segment, ** across) and site:NAME specs")
    workflows: LearnedWorkflows | None = None
    goal_profile: GoalProfile | None = Field(default=None, description="the training goals, to refuse goals that "
                                             "do not fit them (none: only empty or control-character goals are)")
    provenance: dict[str, Any] = Field(default_factory=dict)
    metrics: dict[str, Any] = Field(default_factory=dict)
    created: str = Field(description="ISO 8601 time of export")
    webagent_version: str

    def model_path(self, manifest_path: str | os.PathLike[str]) -> Path:
        """Where the ONNX file lies for a manifest read from ``manifest_path``."""
        return (Path(manifest_path).parent / self.model.path).resolve()

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Written in the current format: a manifest read from version 2 holds every version 3 field already."""
        current = self.model_copy(update={"format_version": MANIFEST_VERSION})
        return atomic_write_text(path, current.model_dump_json(indent=2) + "\n")


def sha256_of(path: str | os.PathLike[str]) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_manifest(path: str | os.PathLike[str]) -> PolicyManifest:
    """Read and validate a manifest; ManifestError names the file and what is wrong with it.

    A manifest may come from anyone, so every way a file can be wrong ends in ManifestError: too large, not
    UTF-8 JSON, nested deeper than any manifest, numbers JSON cannot hold (NaN, infinities, integers of thousands
    of digits), or values of the wrong type (validated strictly: ``true`` is not a step count, ``"10"`` is not 10).
    """
    path = Path(path)
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_MANIFEST_BYTES + 1)
    except FileNotFoundError as error:
        raise ManifestError(path, "no such policy manifest") from error
    except OSError as error:
        raise ManifestError(path, f"not a readable file ({error})") from error
    if len(raw) > MAX_MANIFEST_BYTES:
        raise ManifestError(path, f"larger than {MAX_MANIFEST_BYTES >> 20} MiB, which no policy manifest is")
    try:
        text = raw.decode("utf-8")
        data = json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except RecursionError as error:
        raise ManifestError(path, f"not a policy manifest (JSON nested deeper than {MAX_MANIFEST_DEPTH} levels)") \
            from error
    except ValueError as error:  # JSONDecodeError, UnicodeDecodeError, non-finite or over-long numbers
        raise ManifestError(path, f"not a readable JSON file ({str(error)[:200]})") from error
    if _nesting(data) > MAX_MANIFEST_DEPTH:
        raise ManifestError(path, f"not a policy manifest (JSON nested deeper than {MAX_MANIFEST_DEPTH} levels)")
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        found = _short(data.get("format") if isinstance(data, dict) else None)
        raise ManifestError(path, f"not a {MANIFEST_FORMAT} manifest (format={found})")
    version = data.get("format_version")
    if type(version) is not int or version not in READABLE_VERSIONS:
        raise ManifestError(path, f"manifest format version {_short(version)}, this webagent reads "
                                  f"{' and '.join(map(str, READABLE_VERSIONS))} (an older webagent's network takes "
                                  "other inputs: retrain it; a newer one's may have outputs this one cannot read: "
                                  "upgrade webagent)")
    model = data.get("model")
    if version == 2 and isinstance(model, dict) and {"action_kinds", "stop_head"} & model.keys():
        raise ManifestError(path, "a format version 2 manifest has no model.action_kinds or model.stop_head "
                                  f"(they came with version {MANIFEST_VERSION})")
    try:
        # JSON mode, strict: JSON arrays still fill tuples, but no value is coerced into another type.
        manifest = PolicyManifest.model_validate_json(text, strict=True)
    except ValidationError as error:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in error.errors()[:5])
        raise ManifestError(path, f"invalid manifest ({problems})") from error
    # DOMnet 4 and older read no history, DOMnet 5 and 6 no order flags
    if manifest.model.input_names not in (INPUT_NAMES, HISTORY_INPUT_NAMES, PAGE_INPUT_NAMES):
        raise ManifestError(path, f"model inputs {list(manifest.model.input_names)} are not this webagent's "
                                  f"featurizer outputs {list(INPUT_NAMES)}")
    return manifest


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a manifest may hold")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:40]} is too large for a float")
    return value


def _nesting(value: Any) -> int:
    """How deeply ``value``'s lists and dicts nest (iteratively: the point is to refuse what recursion cannot)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            deepest = max(deepest, depth)
            if deepest > MAX_MANIFEST_DEPTH:
                break
            stack.extend((child, depth + 1) for child in (item.values() if isinstance(item, dict) else item))
    return deepest


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
