"""An exported DOMnet in ONNX Runtime: verify the file, then observation -> featurize -> infer -> greedy action.

Uses exactly the training featurizer (``webagent.policies.featurize`` and its modules, numpy only) with the
settings stored in the manifest, so the network sees the arrays it was trained on. No torch anywhere on this path.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort

from webagent.core.actions import Action
from webagent.core.observation import Observation
from webagent.policies.action_coding import decode_action
from webagent.policies.featurize import DECODE_OUTPUTS, Features, Featurizer, collate
from webagent.policies.featurizer_config import FeaturizationError
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.manifest import PolicyManifest, load_manifest, sha256_of
from webagent.runtime.errors import ModelIntegrityError, ModelLoadError, ModelMissingError


@dataclass(frozen=True)
class Decision:
    action: Action
    features: Features
    featurize_s: float
    infer_s: float  # ONNX Runtime plus decoding the outputs into an action


def session_options(threads: int) -> ort.SessionOptions:
    """One thread by default: a step is a small graph where thread hand-offs cost more than they save, and the
    machine running the browser has few cores to spare."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.log_severity_level = 3  # quiet: ORT warns on benign symbolic-shape merges
    return options


class OnnxPolicy:
    """``OnnxPolicy.load(manifest)``: checks existence, sha256 and loadability before returning."""

    def __init__(self, manifest: PolicyManifest, manifest_path: Path, session: ort.InferenceSession,
                 match_width: int) -> None:
        self.manifest, self.manifest_path, self.session = manifest, manifest_path, session
        # Goal-match channels are only ever appended, so a graph exported by an older webagent takes a prefix of
        # ours (DOMnet 2: three). Its featurizer then skips what the graph cannot read, WordNet included.
        self.match_width = match_width
        config = manifest.featurizer
        if self.match_width <= MATCH_CHANNELS.index("similar_to_unit"):
            config = config.model_copy(update={"synonyms": "none"})
        self.featurizer = Featurizer(config)

    @classmethod
    def load(cls, manifest_path: str | os.PathLike[str], threads: int = 1) -> OnnxPolicy:
        manifest_path = Path(manifest_path)
        manifest = load_manifest(manifest_path)
        model_path = manifest.model_path(manifest_path)
        if not model_path.is_file():
            raise ModelMissingError(model_path, f"model file named by {manifest_path} does not exist")
        digest = sha256_of(model_path)
        if digest != manifest.model.sha256:
            raise ModelIntegrityError(
                model_path, f"sha256 {digest[:12]}... does not match {manifest.model.sha256[:12]}... in {manifest_path}"
            )
        try:
            session = ort.InferenceSession(str(model_path), session_options(threads), providers=["CPUExecutionProvider"])
        except Exception as error:  # onnxruntime raises its own unexported exception types
            raise ModelLoadError(model_path, f"ONNX Runtime cannot load it ({str(error).splitlines()[0][:200]})") from error
        inputs = tuple(i.name for i in session.get_inputs())
        outputs = {o.name for o in session.get_outputs()}
        if inputs != manifest.model.input_names:
            raise ModelLoadError(model_path, f"graph inputs {inputs} are not a DOMnet's")
        match_width = next(i.shape[-1] for i in session.get_inputs() if i.name == "match")
        if not isinstance(match_width, int) or match_width > len(MATCH_CHANNELS):
            raise ModelLoadError(model_path, f"the graph takes {match_width} goal-match channels and this webagent "
                                             f"computes {len(MATCH_CHANNELS)} {MATCH_CHANNELS}: it was exported "
                                             "by a newer webagent; upgrade webagent to run it")
        missing = [name for name in DECODE_OUTPUTS[manifest.goal_kind == "language"] if name not in outputs]
        if missing:
            raise ModelLoadError(model_path, f"the graph lacks {missing}, which a policy for {manifest.goal_kind} "
                                             f"goals decodes (it has {sorted(outputs)})")
        try:
            return cls(manifest, manifest_path, session, match_width)
        except FeaturizationError as error:  # the featurizer the policy was trained with cannot run here
            raise ModelLoadError(manifest_path, str(error)) from error

    def infer(self, features: Features, outputs: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """Network outputs for one page, without the batch axis (all the graph has unless ``outputs`` names some)."""
        batch = collate([features])
        names = list(outputs or self.manifest.model.output_names)
        feeds = {name: batch[name] for name in self.manifest.model.input_names}
        feeds["match"] = feeds["match"][..., : self.match_width]
        values = self.session.run(names, feeds)
        return {name: value[0] for name, value in zip(names, values, strict=True)}

    def decide(self, obs: Observation) -> Decision:
        """The greedy action for ``obs`` and how long featurising and inference took."""
        start = time.perf_counter()
        features = self.featurizer.featurize(obs)
        featurized = time.perf_counter()
        outputs = self.infer(features, DECODE_OUTPUTS[features.is_language])
        action, _ = decode_action(outputs, features)
        return Decision(action, features, featurized - start, time.perf_counter() - featurized)
