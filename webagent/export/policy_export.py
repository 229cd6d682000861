"""``export_policy``: a trained pi_n (and optionally pi_w) -> models/NAME.onnx + policies/NAME.json."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_bytes
from webagent.core.observation import Observation
from webagent.export.onnx_export import check_parity, onnx_bytes
from webagent.policies.action_coding import ACTION_KINDS
from webagent.policies.domnet import ONNX_OPSET
from webagent.policies.featurize import DECODE_OUTPUTS, INPUT_NAMES
from webagent.policies.goal_profile import GoalProfile
from webagent.policies.manifest import (
    ActionLimits,
    GoalKind,
    LearnedWorkflows,
    ModelFile,
    PolicyManifest,
    sha256_of,
)
from webagent.policies.neural_policy import NeuralPolicy
from webagent.workflows.policy import WorkflowPolicy
from webagent.workflows.render import render_workflows

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class PolicyNameError(WebAgentError, ValueError):
    """A policy name that cannot be a file name (it becomes models/NAME.onnx and policies/NAME.json)."""


def infer_goal_kind(workflows: WorkflowPolicy | None) -> GoalKind:
    """Structured when the demos' goals had fields (what MiniWoB's field extractors give), else language."""
    if workflows is not None and not any(lattice.goal.fields for lattice in workflows.lattices):
        return "language"
    return "structured"


def export_policy(
    policy: NeuralPolicy,
    name: str,
    *,
    models_dir: Path,
    policies_dir: Path,
    workflows: WorkflowPolicy | None = None,
    provenance: dict[str, Any] | None = None,
    metrics: dict[str, Any] | None = None,
    goal_kind: GoalKind | None = None,
    limits: ActionLimits | None = None,
    goal_profile: GoalProfile | None = None,
    sites: Sequence[str] = (),
    observations: Sequence[Observation] = (),
) -> Path:
    """Write ``models_dir/NAME.onnx`` (checked against torch; only the outputs the runtime reads for the goal
    kind: what decoding an action reads, and the stop head) and ``policies_dir/NAME.json``; return the manifest
    path. The manifest names the model by a path relative to itself, so the two folders can move together.
    ``observations``: real pages of the task (a run's demos and replayed episodes) that the ONNX-vs-torch check
    runs on besides its synthetic ones. A failed check raises ExportError and writes neither file."""
    if not _NAME.match(name):
        raise PolicyNameError(f"policy name {name!r}: use letters, digits, '.', '_' or '-' (it becomes a file name)")
    goal_kind = goal_kind or infer_goal_kind(workflows)
    outputs = DECODE_OUTPUTS[goal_kind == "language"] + ("stop_logp",)  # what the runtime reads; no more
    graph = onnx_bytes(policy.model, outputs)
    parity = check_parity(policy.model, graph, observations)
    model_path = atomic_write_bytes(Path(models_dir) / f"{name}.onnx", graph)
    manifest_path = Path(policies_dir) / f"{name}.json"
    manifest = PolicyManifest(
        name=name,
        model=ModelFile(
            path=Path(os.path.relpath(model_path.resolve(), manifest_path.parent.resolve())).as_posix(),
            sha256=sha256_of(model_path), opset=ONNX_OPSET, input_names=INPUT_NAMES, output_names=outputs,
            action_kinds=ACTION_KINDS, stop_head=True,
        ),
        goal_kind=goal_kind,
        featurizer=policy.featurizer.config,
        limits=limits or ActionLimits(),
        sites=tuple(sites),
        goal_profile=goal_profile,
        workflows=None if workflows is None else LearnedWorkflows(
            rendered=render_workflows(workflows), n_demos=len(workflows.lattices), scores=workflows.scores_json(),
        ),
        provenance={**(provenance or {}), "network": policy.model.config.model_dump(), "parity": str(parity)},
        metrics=metrics or {},
        created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        webagent_version=_version(),
    )
    return manifest.save(manifest_path)


def _version() -> str:
    from webagent import __version__

    return __version__
