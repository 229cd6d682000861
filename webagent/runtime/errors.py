"""Typed errors of the runtime: every one is raised before the agent touches a page."""

from __future__ import annotations

import os
from pathlib import Path

from webagent.core.errors import WebAgentError
from webagent.policies.manifest import ManifestError


class PolicyFileError(WebAgentError):
    """The policy's model file cannot be used: names the file and the reason."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path, self.reason = Path(path), reason
        super().__init__(f"{self.path}: {reason}")


class ModelMissingError(PolicyFileError, FileNotFoundError):
    """The manifest names an ONNX file that does not exist."""


class ModelIntegrityError(PolicyFileError):
    """The ONNX file's sha256 differs from the manifest's (a different or tampered model)."""


class ModelLoadError(PolicyFileError):
    """ONNX Runtime cannot load the file (corrupt, truncated, or not the network the manifest describes)."""


class GoalNotSupportedError(WebAgentError, ValueError):
    """A goal this policy cannot pursue: empty, the wrong kind with no way to convert it, too many tokens."""


class GoalRefusedError(GoalNotSupportedError):
    """A goal unlike the goals the policy was trained on (its phrasing, its fields, or what it names is not on
    the page): the agent refuses it before its first action."""


class UnsafeActionError(WebAgentError):
    """The policy chose an action the runtime refuses (typing text that is not part of the goal)."""


__all__ = [
    "GoalNotSupportedError", "GoalRefusedError", "ManifestError", "ModelIntegrityError", "ModelLoadError", "ModelMissingError",
    "PolicyFileError", "UnsafeActionError",
]
