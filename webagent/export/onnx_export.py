"""DOMnet -> ONNX: trace the network with dynamic element / goal-unit / piece axes, then prove the file acts as
the torch network acts (ONNX Runtime vs torch on pages of sizes the trace never saw, and on real observations
where the caller has some) before anyone relies on it."""

from __future__ import annotations

import io
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_bytes
from webagent.core.observation import Observation
from webagent.export.example import example_pages, synthetic_page
from webagent.policies.action_coding import STOP, STOP_THRESHOLD, TYPE, ActionIndex, decode_action
from webagent.policies.domnet import DYNAMIC_AXES, ONNX_OPSET, OUTPUT_NAMES, DOMnet, to_tensors
from webagent.policies.featurize import DECODE_OUTPUTS, INPUT_NAMES, Features, Featurizer, collate
from webagent.policies.featurizer_config import FeaturizationError

# The parity check compares what decides actions: the probabilities (the outputs are log-probabilities, so their
# exp), the greedy action and the stop decision. Raw log-probabilities are the wrong scale: float32 rounds each
# value to about FLOAT32_EPS of its magnitude, so a trained network whose unlikely actions score -3000 differs by
# 1e-3 there between two correct implementations, while those actions' probabilities are 0 in both.
PROB_ATOL = 1e-4  # largest |p_onnx - p_torch| allowed on a page whose log-probabilities are all small
FLOAT32_EPS = float(np.finfo(np.float32).eps)
# Allowed probability error per unit of log-probability magnitude, in float32 roundings: each operation of the
# forward may round differently in the two engines, and the error in a log-softmax grows with its logits.
FLOAT32_ROUNDINGS = 32
# Real observations checked per export, evenly spaced over those given (each is one forward in each engine).
MAX_PARITY_OBSERVATIONS = 64


def parity_tolerance(scale: float) -> float:
    """The largest probability difference float32 rounding explains on a page whose largest finite
    |log-probability| is ``scale``."""
    return PROB_ATOL + FLOAT32_ROUNDINGS * FLOAT32_EPS * max(1.0, scale)


@dataclass(frozen=True)
class ParityReport:
    """What ``check_parity`` compared and how close the two engines came."""

    pages: int  # pages compared (the synthetic ones alone and batched, then each real observation)
    observations: int  # of which real observations
    worst: float  # largest |p_onnx - p_torch| over every log-probability output
    worst_allowed: float  # the tolerance on the page where worst / tolerance was largest
    ties: int  # pages where the greedy actions (or stop decisions) differ only between near-equally likely choices

    def __str__(self) -> str:
        return (f"ONNX matches torch on {self.pages} pages ({self.observations} real observations): probabilities "
                f"within {self.worst:.1e} (allowed {self.worst_allowed:.1e}), the same greedy action on each"
                + (f" ({self.ties} near ties)" if self.ties else ""))


class ExportError(WebAgentError):
    """An export that failed or whose ONNX graph does not reproduce the torch network."""


class _SelectedOutputs(torch.nn.Module):
    """DOMnet returning only ``names``: the tracer drops every node the other outputs alone needed."""

    def __init__(self, model: DOMnet, names: tuple[str, ...]) -> None:
        super().__init__()
        self.model, self.names = model, names

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.model(*inputs)
        return tuple(getattr(out, name) for name in self.names)


def _check_outputs(outputs: tuple[str, ...]) -> tuple[str, ...]:
    unknown = [name for name in outputs if name not in OUTPUT_NAMES]
    if unknown or not outputs:
        raise ExportError(f"outputs {list(outputs)}: choose among DOMnet's {list(OUTPUT_NAMES)}")
    return tuple(name for name in OUTPUT_NAMES if name in outputs)  # graph order = DOMnetOutput order


def onnx_bytes(model: DOMnet, outputs: tuple[str, ...] = OUTPUT_NAMES) -> bytes:
    """The serialised graph computing ``outputs`` (default: all). Traced with the legacy exporter
    (``dynamo=False``): the dynamo exporter needs onnxscript, takes ~25 s here, and its graph measured only ~5%
    faster in ONNX Runtime."""
    outputs = _check_outputs(outputs)
    featurizer = Featurizer(model.featurizer_config)
    example = to_tensors(collate([featurizer.featurize(o) for o in example_pages()]))
    buffer = io.BytesIO()
    was_training = model.training
    model.eval()
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the legacy exporter's deprecation and tracer notices
            torch.onnx.export(
                _SelectedOutputs(model, outputs), tuple(example[n] for n in INPUT_NAMES), buffer,
                input_names=list(INPUT_NAMES), output_names=list(outputs),
                dynamic_axes={n: axes for n, axes in DYNAMIC_AXES.items() if n in INPUT_NAMES or n in outputs},
                opset_version=ONNX_OPSET, dynamo=False,
            )  # fmt: skip
    except Exception as error:  # the exporter raises many unrelated types; name the step that failed
        raise ExportError(f"torch.onnx.export of DOMnet failed: {error}") from error
    finally:
        model.train(was_training)
    return buffer.getvalue()


def check_parity(model: DOMnet, graph: bytes, observations: Sequence[Observation] = ()) -> ParityReport:
    """Run the graph in ONNX Runtime and torch on pages the trace did not see (synthetic ones of other element
    and unit counts, batch 1 and 2) and on up to MAX_PARITY_OBSERVATIONS of ``observations``. Raise ExportError,
    saying what differed on which page, when: a shape or the set of impossible actions differs, either engine
    gives NaN, a probability differs by more than ``parity_tolerance``, or the greedy action or the stop decision
    differs other than between two choices whose probabilities are within that tolerance."""
    import onnxruntime as ort

    featurizer = Featurizer(model.featurizer_config)
    options = ort.SessionOptions()
    options.log_severity_level = 3  # quiet: ORT warns on benign symbolic-shape merges
    session = ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])
    names = _check_outputs(tuple(o.name for o in session.get_outputs()))
    synthetic = [featurizer.featurize(synthetic_page(n)) for n in (3, 41)]
    batches: list[tuple[str, list[Features]]] = [
        ("the synthetic page of 3 elements", synthetic[:1]), ("the synthetic pages of 3 and 41 (batched)", synthetic)]
    real = list(observations)
    if len(real) > MAX_PARITY_OBSERVATIONS:
        real = [real[int(i)] for i in np.linspace(0, len(real) - 1, MAX_PARITY_OBSERVATIONS)]
    checked = 0
    for number, obs in enumerate(real):
        try:
            batches.append((f"observation {number} ({obs.url or 'no url'})", [featurizer.featurize(obs)]))
            checked += 1
        except FeaturizationError:
            continue  # a page the policy refuses at run time too (too many elements): nothing to compare
    worst, worst_allowed, worst_ratio, ties = 0.0, parity_tolerance(0.0), 0.0, 0
    was_training = model.training
    model.eval()
    try:
        for label, pages in batches:
            batch = collate(pages)
            got = dict(zip(names, session.run(list(names), {n: batch[n] for n in INPUT_NAMES}), strict=True))
            with torch.no_grad():
                out = model.run(to_tensors(batch))
            want = {name: getattr(out, name).numpy() for name in names}
            for row, page in enumerate(pages):
                where = label if len(pages) == 1 else f"{label}, page {row}"
                g, w = {k: v[row] for k, v in got.items()}, {k: v[row] for k, v in want.items()}
                scale = max(float(np.abs(v[np.isfinite(v)]).max(initial=0.0))
                            for name, v in w.items() if name.endswith("_logp"))
                allowed = parity_tolerance(scale)
                diff = _compare_outputs(g, w, allowed, where)
                if diff / allowed > worst_ratio:
                    worst, worst_allowed, worst_ratio = diff, allowed, diff / allowed
                if all(name in names for name in DECODE_OUTPUTS[page.is_language]):
                    ties += _compare_actions(g, w, page, allowed, where)
                if "stop_logp" in names:
                    ties += _compare_stop(g["stop_logp"], w["stop_logp"], allowed, where)
    finally:
        model.train(was_training)
    return ParityReport(sum(len(pages) for _, pages in batches), checked, worst, worst_allowed, ties)


def _compare_outputs(got: dict[str, np.ndarray], want: dict[str, np.ndarray], allowed: float, where: str) -> float:
    """The largest probability difference; the critic's value (not a probability) only relative to its size."""
    worst = 0.0
    for name, w in want.items():
        g = got[name]
        if g.shape != w.shape:
            raise ExportError(f"ONNX output {name} on {where}: shape {g.shape}, torch's is {w.shape}")
        if np.isnan(g).any() or np.isnan(w).any():
            raise ExportError(f"output {name} on {where} is NaN ({int(np.isnan(w).sum())} entries in torch, "
                              f"{int(np.isnan(g).sum())} in ONNX): the network itself is broken (diverged?)")
        if not np.array_equal(np.isneginf(g), np.isneginf(w)):
            raise ExportError(f"ONNX output {name} on {where}: the actions it rules out (-inf) differ from torch's")
        if not name.endswith("_logp"):
            if np.abs(g - w).max(initial=0.0) > allowed * max(1.0, float(np.abs(w).max(initial=0.0))):
                raise ExportError(f"ONNX output {name} on {where} differs from torch's by "
                                  f"{float(np.abs(g - w).max()):.2e}, more than float32 rounding explains")
            continue
        diff = float(np.abs(np.exp(g) - np.exp(w)).max(initial=0.0))
        if diff > allowed:
            raise ExportError(f"ONNX probabilities ({name}) differ from torch's by {diff:.2e} on {where}, more "
                              f"than the {allowed:.2e} float32 rounding explains there")
        worst = max(worst, diff)
    return worst


def _compare_actions(got: dict[str, np.ndarray], want: dict[str, np.ndarray], page: Features, allowed: float,
                     where: str) -> int:
    """0 when both engines' greedy actions agree, 1 when they differ only at a near tie; else ExportError."""
    g_action, g_index = decode_action(got, page)
    w_action, w_index = decode_action(want, page)
    if g_index == w_index:
        return 0
    if g_index.element < 0 or w_index.element < 0:  # one engine sees no possible action on the page
        raise ExportError(f"ONNX picks {g_action} on {where} and torch picks {w_action}")
    for (name, g_at), (_, w_at) in zip(_choices(g_index, page), _choices(w_index, page)):
        if g_at == w_at:
            continue
        p_g, p_w = float(np.exp(want[name][g_at])), float(np.exp(want[name][w_at]))
        if abs(p_w - p_g) <= allowed:
            return 1  # torch itself rates the two choices equally likely, within float32 rounding
        raise ExportError(f"ONNX picks {g_action} on {where} and torch picks {w_action} ({name}: torch gives "
                          f"them probabilities {p_g:.4f} and {p_w:.4f})")
    return 1


def _compare_stop(got: np.ndarray, want: np.ndarray, allowed: float, where: str) -> int:
    """0 when both engines make the same stop decision, 1 when p(stop) is within ``allowed`` of the threshold in
    torch (a near tie); else ExportError."""
    p_got, p_want = float(np.exp(got[STOP])), float(np.exp(want[STOP]))
    if (p_got > STOP_THRESHOLD) == (p_want > STOP_THRESHOLD):
        return 0
    if abs(p_want - STOP_THRESHOLD) <= allowed:
        return 1
    raise ExportError(f"ONNX gives p(stop) {p_got:.4f} on {where} and torch {p_want:.4f}: they stop differently")


def _choices(index: ActionIndex, page: Features) -> list[tuple[str, tuple[int, ...]]]:
    """The decisions greedy decoding makes, in order, as (output, entry chosen)."""
    out = [("element_logp", (index.element,)), ("type_logp", (index.element, index.kind))]
    if index.kind == TYPE:
        out.append(("span_logp", (index.element, index.start, index.end)) if page.is_language
                   else ("field_logp", (index.element, index.field)))
    return out


def export_onnx(model: DOMnet, path: str | os.PathLike[str], outputs: tuple[str, ...] = OUTPUT_NAMES,
                observations: Sequence[Observation] = ()) -> Path:
    """Write ``model`` (computing ``outputs``, default all) to ``path`` as ONNX (atomically) after checking it
    against torch on synthetic pages and ``observations``. Nothing is written when the check fails."""
    graph = onnx_bytes(model, outputs)
    check_parity(model, graph, observations)
    return atomic_write_bytes(path, graph)
