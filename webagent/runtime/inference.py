"""An exported DOMnet in ONNX Runtime: verify the file, then observation -> featurize -> infer -> greedy action,
and p(the goal is done) from the stop head when the network has one.

Uses exactly the training featurizer (``webagent.policies.featurize`` and its modules, numpy only) with the
settings stored in the manifest, so the network sees the arrays it was trained on. No torch anywhere on this path.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort

from webagent.core.actions import Action
from webagent.core.dom import DOMElement
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.policies.action_coding import STOP_THRESHOLD, decode_action, stop_probability
from webagent.policies.featurize import DECODE_OUTPUTS, Features, Featurizer, collate
from webagent.policies.featurizer_config import FeaturizationError
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.manifest import PolicyManifest, load_manifest
from webagent.runtime.errors import ManifestError, ModelIntegrityError, ModelLoadError, ModelMissingError


@dataclass(frozen=True)
class Decision:
    action: Action  # the greedy action (decoded even when ``stop``: a log can say what was not done)
    features: Features
    featurize_s: float
    infer_s: float  # ONNX Runtime plus decoding the outputs into an action
    stop_p: float | None = None  # p(the goal is done on this page); None for a network without a stop head
    stop: bool = False  # the learned stop is on and stop_p > STOP_THRESHOLD: end the run before acting


# ONNX's protobuf limit is 2 GiB and a DOMnet is a few MB: far above this is no policy, and the file is read whole
# (hashed and handed to ONNX Runtime as the same bytes, so it cannot change between the check and the load).
MAX_MODEL_BYTES = 1 << 30
# Which featurizer setting sets the id range of each input the network looks up in an embedding table. The graph's
# table must have exactly that many rows: more ids than rows fail in ONNX Runtime mid-run, fewer silently hash
# words into other rows than the network was trained on.
EMBEDDING_SETTINGS: dict[str, str] = {
    "text_pieces": "text_buckets", "value_pieces": "text_buckets", "unit_key_pieces": "text_buckets",
    "unit_value_pieces": "text_buckets", "tag_ids": "tag_buckets", "class_ids": "class_buckets",
}
_ORT_TYPES = {np.dtype(np.int64): "tensor(int64)", np.dtype(np.float32): "tensor(float)", np.dtype(np.bool_): "tensor(bool)"}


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
        # What the graph's outputs mean: the columns of type_logp, and whether it says when the goal is done.
        # Manifests of DOMnet 3 and older networks leave both out: click / type, no stop head.
        self.action_kinds = manifest.model.action_kinds
        self.has_stop = manifest.model.stop_head

    def output_names(self, language: bool) -> tuple[str, ...]:
        """What deciding on a page fetches: what decoding reads, and the stop head's output when there is one."""
        return DECODE_OUTPUTS[language] + (("stop_logp",) if self.has_stop else ())

    @classmethod
    def load(cls, manifest_path: str | os.PathLike[str], threads: int = 1) -> OnnxPolicy:
        """The policy a manifest describes, refused (ManifestError, or a PolicyFileError naming the model file)
        unless the graph is the one the manifest vouches for and takes what its featurizer settings produce: the
        same embedding table sizes, input widths and outputs, and one probe page runs through it."""
        manifest_path = Path(manifest_path)
        manifest = load_manifest(manifest_path)
        try:
            model_path = manifest.model_path(manifest_path)
            found = model_path.is_file()
        except (OSError, ValueError) as error:  # a name too long, or with a NUL, for this file system
            raise ManifestError(manifest_path, f"model.path {manifest.model.path[:80]!r} cannot name a file "
                                               f"({error.__class__.__name__}: {str(error)[:80]})") from error
        if not found:
            raise ModelMissingError(model_path, f"model file named by {manifest_path} does not exist")
        try:
            with model_path.open("rb") as handle:  # bounded: /proc and device files can report size 0
                graph = handle.read(MAX_MODEL_BYTES + 1)
        except OSError as error:
            raise ModelLoadError(model_path, f"cannot read it ({error})") from error
        if len(graph) > MAX_MODEL_BYTES:
            raise ModelLoadError(model_path, f"larger than {MAX_MODEL_BYTES >> 30} GiB, which no DOMnet is")
        digest = hashlib.sha256(graph).hexdigest()
        if digest != manifest.model.sha256:
            raise ModelIntegrityError(
                model_path, f"sha256 {digest[:12]}... does not match {manifest.model.sha256[:12]}... in {manifest_path}"
            )
        try:
            session = ort.InferenceSession(graph, session_options(threads), providers=["CPUExecutionProvider"])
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
        unlisted = [name for name in manifest.model.output_names if name not in outputs]
        if unlisted:
            raise ModelLoadError(model_path, f"{manifest_path} lists outputs {unlisted} the graph does not have "
                                             f"(it has {sorted(outputs)})")
        _check_embedding_tables(graph, manifest, manifest_path, model_path)
        try:
            policy = cls(manifest, manifest_path, session, match_width)
        except FeaturizationError as error:  # the featurizer the policy was trained with cannot run here
            raise ModelLoadError(manifest_path, str(error)) from error
        policy._probe(model_path)
        return policy

    def _probe(self, model_path: Path) -> None:
        """Featurise a small page with the manifest's settings and run it through the graph, so that a graph
        that does not take those arrays fails here, naming the input, and not on a user's page mid-run."""
        page = _probe_page(self.manifest.goal_kind == "language")
        try:
            features = self.featurizer.featurize(page)
        except FeaturizationError:  # caps below the probe's size: the arrays keep their widths when truncated
            config = self.featurizer.config.model_copy(update={"on_overflow": "truncate"})
            features = Featurizer(config).featurize(page)
        feeds = self._feeds(features)
        for graph_input in self.session.get_inputs():
            array = feeds[graph_input.name]
            fixed = [(axis, size) for axis, size in enumerate(graph_input.shape) if isinstance(size, int)]
            if len(graph_input.shape) != array.ndim or any(array.shape[axis] != size for axis, size in fixed):
                raise ModelLoadError(model_path, f"graph input {graph_input.name} has shape {graph_input.shape}, "
                                                 f"and {self.manifest_path}'s featurizer gives {list(array.shape)}")
            wanted = _ORT_TYPES.get(array.dtype)
            if wanted is not None and graph_input.type != wanted:
                raise ModelLoadError(model_path, f"graph input {graph_input.name} is {graph_input.type}, and the "
                                                 f"featurizer gives {wanted}")
        names = list(self.output_names(features.is_language))
        quiet = ort.RunOptions()
        quiet.log_severity_level = 4  # the failure is reported as a ModelLoadError; ORT's own log line adds noise
        try:
            values = self.session.run(names, feeds, quiet)
        except Exception as error:  # ONNX Runtime's exception types are not exported
            raise ModelLoadError(model_path, "the graph fails on a probe page featurised with the settings in "
                                             f"{self.manifest_path} ({str(error).splitlines()[0][:200]})") from error
        outputs = {name: value[0] for name, value in zip(names, values, strict=True)}
        kinds = outputs["type_logp"].shape[-1]
        if kinds != len(self.action_kinds):
            raise ModelLoadError(model_path, f"the graph scores {kinds} action kinds and {self.manifest_path} names "
                                             f"{len(self.action_kinds)} {list(self.action_kinds)}")
        if self.has_stop and outputs["stop_logp"].shape != (2,):
            raise ModelLoadError(model_path, f"the graph's stop_logp gives {list(outputs['stop_logp'].shape)} per "
                                             "page, not [2]")
        decode_action(outputs, features, kinds=self.action_kinds)

    def _feeds(self, features: Features) -> dict[str, np.ndarray]:
        batch = collate([features])
        feeds = {name: batch[name] for name in self.manifest.model.input_names}
        feeds["match"] = feeds["match"][..., : self.match_width]
        return feeds

    def infer(self, features: Features, outputs: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """Network outputs for one page, without the batch axis (all the graph has unless ``outputs`` names some)."""
        names = list(outputs or self.manifest.model.output_names)
        values = self.session.run(names, self._feeds(features))
        return {name: value[0] for name, value in zip(names, values, strict=True)}

    def decide(self, obs: Observation, learned_stop: bool = True) -> Decision:
        """The greedy action for ``obs``, whether the policy judges the goal done there (never when
        ``learned_stop`` is off or the network has no stop head), and how long featurising and inference took."""
        start = time.perf_counter()
        features = self.featurizer.featurize(obs)
        featurized = time.perf_counter()
        outputs = self.infer(features, self.output_names(features.is_language))
        action, _ = decode_action(outputs, features, kinds=self.action_kinds)
        stop_p = stop_probability(outputs, acted=bool(obs.history))
        stop = learned_stop and stop_p is not None and stop_p > STOP_THRESHOLD
        return Decision(action, features, featurized - start, time.perf_counter() - featurized, stop_p, stop)


def _probe_page(language: bool) -> Observation:
    """A login form: text, an input to type into and a button, with a goal of the policy's kind."""
    goal = Goal(utterance="Enter bob as the username and press Submit",
                fields={} if language else {"username": "bob"})
    elements = (
        DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=160, height=160),
        DOMElement(ref=2, parent=1, tag="div", id="form", classes=("form",), is_leaf=False, depth=2, width=160,
                   height=80),
        DOMElement(ref=3, parent=2, tag="label", text="Username", depth=3, top=10, width=60, height=16),
        DOMElement(ref=4, parent=2, tag="input_text", id="username", depth=3, left=65, top=10, width=80, height=16),
        DOMElement(ref=5, parent=2, tag="button", text="Submit", classes=("btn",), depth=3, top=40, width=50,
                   height=20),
    )
    return Observation(goal=goal, elements=elements, url="about:blank")


# ------------------------------------------------------------------------------------------------ the graph's tables
# ONNX Runtime lists a graph's inputs and outputs but not its initializers, and the ``onnx`` package is a training
# extra, so the few facts checked here are read from the ONNX protobuf directly (ModelProto.graph: its nodes and
# initializers; field numbers from onnx.proto, which only ever adds fields).


def _check_embedding_tables(graph: bytes, manifest: PolicyManifest, manifest_path: Path, model_path: Path) -> None:
    """Each id input's embedding table must have exactly as many rows as the featurizer setting that hashes it."""
    try:
        tables = _embedding_rows(graph)
    except (ValueError, IndexError) as error:  # ORT parsed it, so this is a graph we cannot read, not noise
        raise ModelLoadError(model_path, f"cannot read the graph's embedding tables ({error})") from error
    for name, setting in EMBEDDING_SETTINGS.items():
        rows = tables.get(name, set())
        expected = getattr(manifest.featurizer, setting)
        if not rows:
            raise ModelLoadError(model_path, f"the graph looks {name} up in no stored table, so its size cannot be "
                                             f"checked against featurizer.{setting}: not a DOMnet webagent exported")
        if rows != {expected}:
            shown = str(expected) if len(str(expected)) <= 20 else str(expected)[:17] + "..."
            raise ModelLoadError(model_path, f"{manifest_path} says featurizer.{setting} = {shown}, but the graph's "
                                             f"embedding table for {name} has {' / '.join(map(str, sorted(rows)))} "
                                             "rows: the manifest does not describe this network")


def _embedding_rows(graph: bytes) -> dict[str, set[int]]:
    """Graph input name -> the row counts of the stored tables that a Gather node indexes with that input."""
    tensors: dict[str, tuple[int, ...]] = {}  # initializers and Constant nodes: name -> dims
    gathers: list[tuple[str, str]] = []  # (table, indices)
    model = memoryview(graph)
    for number, value in _fields(model):
        if number != 7 or not isinstance(value, memoryview):  # ModelProto.graph
            continue
        for g_number, g_value in _fields(value):
            if g_number == 5 and isinstance(g_value, memoryview):  # GraphProto.initializer (TensorProto)
                name, dims = _tensor(g_value)
                tensors[name] = dims
            elif g_number == 1 and isinstance(g_value, memoryview):  # GraphProto.node
                op, node_inputs, node_outputs, constant = _node(g_value)
                if op == "Gather" and len(node_inputs) >= 2:
                    gathers.append((node_inputs[0], node_inputs[1]))
                elif op == "Constant" and constant is not None and node_outputs:
                    tensors[node_outputs[0]] = constant
    rows: dict[str, set[int]] = {}
    for table, indices in gathers:
        dims = tensors.get(table)
        if dims:
            rows.setdefault(indices, set()).add(dims[0])
    return rows


def _tensor(message: memoryview) -> tuple[str, tuple[int, ...]]:
    name, dims = "", []
    for number, value in _fields(message):
        if number == 1:  # TensorProto.dims: repeated int64, packed or not
            dims.extend(_packed_varints(value) if isinstance(value, memoryview) else [value])
        elif number == 8 and isinstance(value, memoryview):
            name = bytes(value).decode("utf-8", "replace")
    return name, tuple(dims)


def _node(message: memoryview) -> tuple[str, list[str], list[str], tuple[int, ...] | None]:
    op, inputs, outputs, constant = "", [], [], None
    for number, value in _fields(message):
        if not isinstance(value, memoryview):
            continue
        if number == 1:  # NodeProto.input
            inputs.append(bytes(value).decode("utf-8", "replace"))
        elif number == 2:  # NodeProto.output
            outputs.append(bytes(value).decode("utf-8", "replace"))
        elif number == 4:  # NodeProto.op_type
            op = bytes(value).decode("utf-8", "replace")
        elif number == 5:  # NodeProto.attribute: a Constant's tensor is AttributeProto.t (field 5)
            for a_number, a_value in _fields(value):
                if a_number == 5 and isinstance(a_value, memoryview):
                    constant = _tensor(a_value)[1]
    return op, inputs, outputs, constant


def _fields(message: memoryview) -> Iterator[tuple[int, int | memoryview]]:
    """(field number, value) of each field of one protobuf message; length-delimited values as views (no copy)."""
    pos, end = 0, len(message)
    while pos < end:
        key, pos = _varint(message, pos)
        number, wire = key >> 3, key & 7
        value: int | memoryview
        if wire == 0:
            value, pos = _varint(message, pos)
        elif wire == 2:
            length, pos = _varint(message, pos)
            value, pos = message[pos:pos + length], pos + length
        elif wire in (1, 5):  # fixed 64 / 32 bits: nothing read here uses them
            value, pos = 0, pos + (8 if wire == 1 else 4)
        else:
            raise ValueError(f"protobuf wire type {wire} at byte {pos}")
        if pos > end:
            raise ValueError("a protobuf field runs past the end of its message")
        yield number, value


def _packed_varints(data: memoryview) -> list[int]:
    values, pos = [], 0
    while pos < len(data):
        value, pos = _varint(data, pos)
        values.append(value)
    return values


def _varint(data: memoryview, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if byte < 0x80:
            return result, pos
        shift += 7
        if shift > 63:
            raise ValueError(f"protobuf varint longer than 10 bytes at byte {pos}")
