"""DOMnet -> ONNX: trace the network with dynamic element / goal-unit / piece axes, then prove the file computes
what torch computes (ONNX Runtime vs torch on pages of sizes the trace never saw) before anyone relies on it."""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np
import torch

from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_bytes
from webagent.export.example import example_pages, synthetic_page
from webagent.policies.domnet import DYNAMIC_AXES, ONNX_OPSET, OUTPUT_NAMES, DOMnet, to_tensors
from webagent.policies.featurize import INPUT_NAMES, Featurizer, collate

# Largest |onnx - torch| allowed on finite log-probabilities when an export is checked.
PARITY_ATOL = 1e-4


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


def check_parity(model: DOMnet, graph: bytes, atol: float = PARITY_ATOL) -> float:
    """Run the graph in ONNX Runtime and torch on pages the trace did not see (other element and unit counts,
    batch 1 and 2); return the largest difference over the graph's outputs, raise ExportError above ``atol``, on
    a -inf mismatch, or when the graph has outputs DOMnet does not."""
    import onnxruntime as ort

    featurizer = Featurizer(model.featurizer_config)
    options = ort.SessionOptions()
    options.log_severity_level = 3  # quiet: ORT warns on benign symbolic-shape merges
    session = ort.InferenceSession(graph, options, providers=["CPUExecutionProvider"])
    names = _check_outputs(tuple(o.name for o in session.get_outputs()))
    pages = [featurizer.featurize(synthetic_page(n)) for n in (3, 41)]
    worst = 0.0
    was_training = model.training
    model.eval()
    try:
        for batch_pages in ([pages[0]], pages):
            batch = collate(batch_pages)
            got = session.run(list(names), {n: batch[n] for n in INPUT_NAMES})
            with torch.no_grad():
                want = model.run(to_tensors(batch))
            for name, g in zip(names, got, strict=True):
                w = getattr(want, name).numpy()
                if g.shape != w.shape or not np.array_equal(np.isneginf(g), np.isneginf(w)):
                    raise ExportError(f"ONNX output {name}: shape or masking differs from torch ({g.shape} vs {w.shape})")
                finite = np.isfinite(w)
                worst = max(worst, float(np.abs(g[finite] - w[finite]).max(initial=0.0)))
    finally:
        model.train(was_training)
    if worst > atol:
        raise ExportError(f"ONNX outputs differ from torch by {worst:.2e} > {atol:.0e}")
    return worst


def export_onnx(model: DOMnet, path: str | os.PathLike[str], outputs: tuple[str, ...] = OUTPUT_NAMES) -> Path:
    """Write ``model`` (computing ``outputs``, default all) to ``path`` as ONNX (atomically) after checking it
    against torch."""
    graph = onnx_bytes(model, outputs)
    check_parity(model, graph)
    return atomic_write_bytes(path, graph)
