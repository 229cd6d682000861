"""The runtime: run an exported policy (policies/NAME.json + models/NAME.onnx) with onnxruntime, numpy and
Playwright only. Importing it never imports torch."""

from webagent.policies.manifest import ManifestError, PolicyManifest, load_manifest
from webagent.runtime.agent import Agent, AsyncAgent, RunSetupError
from webagent.runtime.episode import RunOptions
from webagent.runtime.errors import (
    GoalNotSupportedError,
    ModelIntegrityError,
    ModelLoadError,
    ModelMissingError,
    PolicyFileError,
    UnsafeActionError,
)
from webagent.runtime.result import RunResult, StepRecord, StepTimings

__all__ = [
    "Agent", "AsyncAgent", "GoalNotSupportedError", "ManifestError", "ModelIntegrityError", "ModelLoadError", "ModelMissingError",
    "PolicyFileError", "PolicyManifest", "RunOptions", "RunResult", "RunSetupError", "StepRecord", "StepTimings",
    "UnsafeActionError", "load_manifest",
]
