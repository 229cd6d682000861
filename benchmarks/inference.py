"""Per-step inference latency: ONNX Runtime vs torch eager for the same DOMnet, and end-to-end step time on
MiniWoB pages split into observe / featurize / infer / act.

Part 1 times one forward (batch 1; for ORT the graph ``export_policy`` writes, which holds only the outputs greedy
decoding reads, as shipped policies do; for torch the full forward, which cannot skip heads) on synthetic pages of
50 / 200 / 500 leaf elements, one thread each (``intra_op_num_threads=1``, ``torch.set_num_threads(1)``), in
alternating blocks of 10 calls so machine load hits both alike; a straight-line fit over the three sizes splits
each engine's time into a fixed cost and a cost per element. Part 1b times the same forwards on a 52-element page
after the process sat idle 10 ms, as it does in a run while the browser acts and observes. Part 2 runs the exported policy with
``AsyncAgent.run`` on real MiniWoB episodes and reports the runtime's own per-step timings. Part 3 times typing a
28-character message: our act (locate, then every key event sent at once) against Playwright's focus +
``keyboard.type`` (one key at a time), alternating on the same page.

    python benchmarks/inference.py [--reps 200] [--episodes 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from typing import NamedTuple
from pathlib import Path

import numpy as np
import onnxruntime
import torch

from webagent.browser import AsyncBrowser
from webagent.core import Observation, Type
from webagent.export import export_policy
from webagent.export.example import synthetic_page
from webagent.policies.domnet import to_tensors
from webagent.policies.featurize import DECODE_OUTPUTS, Features, collate
from webagent.policies.neural_policy import NeuralPolicy
from webagent.runtime import AsyncAgent, RunResult
from webagent.runtime.inference import OnnxPolicy
from webagent.tasks import AsyncWebEnv
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
COMMAND = "python benchmarks/inference.py"
SIZES = (50, 200, 500)
E2E_TASKS = ("click-button", "login-user", "click-checkboxes", "email-inbox", "enter-text")
BLOCK = 10  # calls per engine before switching to the other
GOALS = {"onnx_median_ms_at_200": 1.0, "speedup_vs_torch": 3.0, "step_median_ms": 30.0}
COLD_ELEMENTS, COLD_PAUSE_S = 52, 0.010


def summary_ms(seconds: list[float]) -> dict[str, float]:
    ms = np.array(seconds) * 1e3
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "n": int(ms.size)}


def time_calls(call: Callable[[], object], seconds: list[float], n: int = BLOCK) -> None:
    """Append the wall-clock time of each of ``n`` calls of ``call`` to ``seconds``."""
    for _ in range(n):
        t0 = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - t0)


class EngineInputs(NamedTuple):
    """One synthetic page as both engines take it."""

    obs: Observation
    features: Features
    feeds: dict[str, np.ndarray]  # ONNX Runtime
    tensors: dict[str, torch.Tensor]  # torch
    outputs: list[str]  # what the runtime fetches (the synthetic pages have structured goals)


def engine_inputs(onnx: OnnxPolicy, n_elements: int) -> EngineInputs:
    obs = synthetic_page(n_elements)
    features = onnx.featurizer.featurize(obs)
    batch = collate([features])
    feeds = {name: batch[name] for name in onnx.manifest.model.input_names}
    return EngineInputs(obs, features, feeds, to_tensors(batch), list(DECODE_OUTPUTS[False]))


def time_forwards(onnx: OnnxPolicy, model: torch.nn.Module, n_elements: int, reps: int) -> dict:
    obs, features, feeds, tensors, decode_outputs = engine_inputs(onnx, n_elements)
    ort_s, torch_s, featurize_s = [], [], []
    # Featurising gets a new Observation each call, as every step does: one object reused would serve its
    # cached document order from the first call.
    fresh = iter([Observation(goal=obs.goal, elements=obs.elements, url=obs.url) for _ in range(reps + BLOCK)])
    with torch.no_grad():
        for _ in range(10):  # warm-up: allocator arenas, lazy inits
            onnx.session.run(decode_outputs, feeds)
            model.run(tensors)
        # Alternating blocks of BLOCK calls per engine: machine load hits both alike, and each engine runs with
        # its own weights in cache, as it would when it is the only network in the process. (Alternating call
        # by call, each engine also pays for the other evicting its ~3 MB of weights: ~25% slower at 200.)
        for _ in range(max(reps // BLOCK, 1)):
            time_calls(lambda: onnx.session.run(decode_outputs, feeds), ort_s)
            time_calls(lambda: model.run(tensors), torch_s)
            time_calls(lambda: onnx.featurizer.featurize(next(fresh)), featurize_s)
    ort, eager = summary_ms(ort_s), summary_ms(torch_s)
    return {"elements": features.n_elements, "onnx_ms": ort, "torch_ms": eager, "featurize_ms": summary_ms(featurize_s),
            "speedup_median": eager["median"] / ort["median"]}


def cost_model(forwards: list[dict]) -> dict:
    """median ms = fixed + per element x elements, fitted per engine over the sizes timed. The ratio of the two
    per-element costs is what torch / ONNX tends to on large pages; the last entry is the per-element cost ONNX
    would need to be 3x faster than torch at 200 elements with its fixed cost as measured."""
    elements = np.array([f["elements"] for f in forwards], dtype=np.float64)
    out: dict = {}
    for engine in ("onnx", "torch"):
        per_ms, fixed_ms = np.polyfit(elements, [f[f"{engine}_ms"]["median"] for f in forwards], 1)
        out[engine] = {"fixed_ms": float(fixed_ms), "per_element_us": float(per_ms * 1e3)}
    torch_at_200 = out["torch"]["fixed_ms"] + out["torch"]["per_element_us"] * 200 / 1e3
    out["ratio_on_large_pages"] = out["torch"]["per_element_us"] / out["onnx"]["per_element_us"]
    out["onnx_per_element_us_for_3x_at_200"] = (torch_at_200 / 3 - out["onnx"]["fixed_ms"]) / 200 * 1e3
    return out


def time_cold_forwards(onnx: OnnxPolicy, model: torch.nn.Module, reps: int) -> dict:
    """Both engines on a COLD_ELEMENTS page, each call after COLD_PAUSE_S of sleep (alternating engines): in a
    run, a forward follows ~20 ms of waiting on the browser, and after an idle pause the first forward is
    several times slower than back-to-back calls (the runtime's step log shows it as infer time)."""
    _, features, feeds, tensors, decode_outputs = engine_inputs(onnx, COLD_ELEMENTS)
    ort_s: list[float] = []
    torch_s: list[float] = []
    with torch.no_grad():
        for _ in range(reps):
            for call, seconds in ((lambda: onnx.session.run(decode_outputs, feeds), ort_s),
                                  (lambda: model.run(tensors), torch_s)):
                time.sleep(COLD_PAUSE_S)
                time_calls(call, seconds, n=1)
    ort, eager = summary_ms(ort_s), summary_ms(torch_s)
    return {"elements": features.n_elements, "pause_ms": COLD_PAUSE_S * 1e3, "onnx_ms": ort, "torch_ms": eager,
            "speedup_median": eager["median"] / ort["median"]}


def profile_onnx(onnx: OnnxPolicy, model_path: Path, n_elements: int, reps: int, tmp: Path) -> dict:
    """Where ONNX time goes at ``n_elements``: per op type (ORT's profiler) and per graph optimisation level."""
    from webagent.runtime.inference import session_options

    _, _, feeds, _, outputs = engine_inputs(onnx, n_elements)
    levels = {}
    for level in ("ORT_DISABLE_ALL", "ORT_ENABLE_BASIC", "ORT_ENABLE_EXTENDED", "ORT_ENABLE_ALL"):
        options = session_options(1)
        options.graph_optimization_level = getattr(onnxruntime.GraphOptimizationLevel, level)
        session = onnxruntime.InferenceSession(str(model_path), options, providers=["CPUExecutionProvider"])
        for _ in range(10):
            session.run(outputs, feeds)
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            session.run(outputs, feeds)
            times.append(time.perf_counter() - t0)
        levels[level] = summary_ms(times)["median"]
    options = session_options(1)
    options.enable_profiling, options.profile_file_prefix = True, str(tmp / "ort-profile")
    session = onnxruntime.InferenceSession(str(model_path), options, providers=["CPUExecutionProvider"])
    for _ in range(reps):
        session.run(outputs, feeds)
    events = json.loads(Path(session.end_profiling()).read_text())
    per_op: dict[str, float] = {}
    nodes = set()
    for event in events:
        if event.get("cat") == "Node" and event["name"].endswith("_kernel_time"):
            per_op[event["args"]["op_name"]] = per_op.get(event["args"]["op_name"], 0.0) + event["dur"] / reps
            nodes.add(event["name"])
    total = sum(per_op.values())
    top = sorted(per_op.items(), key=lambda kv: -kv[1])[:10]
    return {"elements": n_elements, "median_ms_by_optimization_level": levels, "nodes_executed": len(nodes),
            "kernel_us_per_run": total, "top_ops_us": {op: round(us, 1) for op, us in top}}


async def end_to_end(agent: AsyncAgent, episodes: int) -> dict:
    per_task: dict[str, list[RunResult]] = {}
    for task in E2E_TASKS:
        async with await AsyncWebEnv.create(f"miniwob:{task}") as env:
            runs = []
            for seed in range(episodes):
                obs, _ = await env.reset(seed=seed)
                runs.append(await agent.run(obs.goal, env.page, task=env.task, max_steps=6, max_repeats=3))
            per_task[task] = runs
    out = {}
    for task, runs in per_task.items():
        steps = [s.timings for r in runs for s in r.steps]
        out[task] = {part: float(statistics.median(getattr(t, part) for t in steps))
                     for part in ("observe_ms", "featurize_ms", "infer_ms", "act_ms", "total_ms")}
        out[task]["steps"] = len(steps)
    everything = [s.timings for runs in per_task.values() for r in runs for s in r.steps]
    out["all"] = {part: float(statistics.median(getattr(t, part) for t in everything))
                  for part in ("observe_ms", "featurize_ms", "infer_ms", "act_ms", "total_ms")}
    out["all"]["steps"] = len(everything)
    out["all"]["p95_total_ms"] = float(np.percentile([t.total_ms for t in everything], 95))
    return out


TYPED = "Adipiscing aliquet pharetra."
TYPING_PAGE = "<input id='ours'><input id='playwright'>"


async def typing(reps: int) -> dict:
    """Median ms to type TYPED into an input: ours (AsyncBrowserPage.act) vs Playwright's keyboard.type."""
    async with await AsyncBrowser.launch() as browser:
        page = await browser.new_page()
        await page.raw.set_content(TYPING_PAGE)
        ours_s, theirs_s = [], []
        for _ in range(reps):
            ref = next(e.ref for e in await page.observe() if e.id == "ours")
            t0 = time.perf_counter()
            await page.act(Type(ref=ref, text=TYPED))
            t1 = time.perf_counter()
            await page.raw.focus("#playwright")
            await page.raw.fill("#playwright", "")
            await page.raw.keyboard.type(TYPED)
            t2 = time.perf_counter()
            ours_s.append(t1 - t0)
            theirs_s.append(t2 - t1)
        values = await page.evaluate("() => [...document.querySelectorAll('input')].map((i) => i.value)")
        assert values == [TYPED, TYPED], values
    ours, theirs = summary_ms(ours_s), summary_ms(theirs_s)
    return {"characters": len(TYPED), "ours_ms": ours, "playwright_ms": theirs,
            "speedup_median": theirs["median"] / ours["median"]}


def machine_info() -> dict:
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "load_average_1m": os.getloadavg()[0], "onnxruntime": onnxruntime.__version__,
            "torch": torch.__version__, "threads": 1}


def markdown(forwards: list[dict], fit: dict, cold: dict, e2e: dict, typed: dict, info: dict) -> str:
    lines = ["# Inference latency: ONNX Runtime vs torch eager (same DOMnet, batch 1, 1 thread)", "",
             "| elements | ONNX median ms | ONNX p95 ms | torch median ms | torch p95 ms | torch / ONNX | featurize median ms |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    for f in forwards:
        lines.append(f"| {f['elements']} | {f['onnx_ms']['median']:.3f} | {f['onnx_ms']['p95']:.3f} | "
                     f"{f['torch_ms']['median']:.3f} | {f['torch_ms']['p95']:.3f} | {f['speedup_median']:.1f}x | "
                     f"{f['featurize_ms']['median']:.3f} |")
    lines += ["", "Fit over the three sizes (median ms = fixed + per element x elements):", "",
              "| engine | fixed ms | per element us |", "|---|---:|---:|"]
    lines += [f"| {engine} | {fit[engine]['fixed_ms']:.3f} | {fit[engine]['per_element_us']:.2f} |" for engine in ("onnx", "torch")]
    lines += ["", f"torch / ONNX on large pages tends to {fit['ratio_on_large_pages']:.1f}x; 3x at 200 elements would "
              f"need ONNX at {fit['onnx_per_element_us_for_3x_at_200']:.2f} us per element.", "",
              f"After {cold['pause_ms']:.0f} ms idle ({cold['elements']} elements, as in a run): ONNX "
              f"{cold['onnx_ms']['median']:.3f} ms, torch {cold['torch_ms']['median']:.3f} ms "
              f"({cold['speedup_median']:.1f}x)."]
    lines += ["", "# End-to-end step on MiniWoB pages (AsyncAgent.run, medians in ms)", "",
              "| task | steps | observe | featurize | infer | act | total |", "|---|---:|---:|---:|---:|---:|---:|"]
    for task, t in e2e.items():
        lines.append(f"| {task} | {t['steps']} | {t['observe_ms']:.2f} | {t['featurize_ms']:.2f} | {t['infer_ms']:.2f} | "
                     f"{t['act_ms']:.2f} | {t['total_ms']:.2f} |")
    lines += ["", f"# Typing {typed['characters']} characters (median ms; ours includes locating the input)", "",
              "| ours (all keys at once) | Playwright keyboard.type | ratio |", "|---:|---:|---:|",
              f"| {typed['ours_ms']['median']:.1f} | {typed['playwright_ms']['median']:.1f} | "
              f"{typed['speedup_median']:.1f}x |"]
    command = " ".join([COMMAND, *sys.argv[1:]])
    lines += ["", f"Goals: {json.dumps(GOALS)}", "", f"Machine: `{json.dumps(info)}`", "", f"Reproduce: `{command}`", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=200)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--typing-reps", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy = NeuralPolicy(greedy=True)
    policy.model.eval()
    with tempfile.TemporaryDirectory() as tmp:
        manifest = export_policy(policy, "bench", models_dir=Path(tmp), policies_dir=Path(tmp))
        onnx = OnnxPolicy.load(manifest, threads=1)
        forwards = [time_forwards(onnx, policy.model, n, args.reps) for n in SIZES]
        fit = cost_model(forwards)
        cold = time_cold_forwards(onnx, policy.model, max(args.reps // 4, 20))
        profile = profile_onnx(onnx, onnx.manifest.model_path(manifest), 200, args.reps, Path(tmp))
        e2e = asyncio.run(end_to_end(AsyncAgent(onnx), args.episodes))
        typed = asyncio.run(typing(args.typing_reps))
    info = machine_info()
    for f in forwards:
        print(f"{f['elements']:>4} elements  onnx {f['onnx_ms']['median']:.3f} ms (p95 {f['onnx_ms']['p95']:.3f})  "
              f"torch {f['torch_ms']['median']:.3f} ms (p95 {f['torch_ms']['p95']:.3f})  "
              f"x{f['speedup_median']:.1f}  featurize {f['featurize_ms']['median']:.3f} ms")
    print(f"fit: onnx {fit['onnx']['fixed_ms']:.3f} ms + {fit['onnx']['per_element_us']:.2f} us/element, torch "
          f"{fit['torch']['fixed_ms']:.3f} ms + {fit['torch']['per_element_us']:.2f} us/element; 3x at 200 needs onnx "
          f"at {fit['onnx_per_element_us_for_3x_at_200']:.2f} us/element")
    print(f"after {cold['pause_ms']:.0f} ms idle at {cold['elements']} elements: onnx {cold['onnx_ms']['median']:.3f} ms, "
          f"torch {cold['torch_ms']['median']:.3f} ms (x{cold['speedup_median']:.1f})")
    for task, t in e2e.items():
        print(f"{task:>18}  {t['steps']:>3} steps  observe {t['observe_ms']:.2f}  featurize {t['featurize_ms']:.2f}  "
              f"infer {t['infer_ms']:.2f}  act {t['act_ms']:.2f}  total {t['total_ms']:.2f} ms")
    print(f"typing {typed['characters']} characters: ours {typed['ours_ms']['median']:.1f} ms, Playwright "
          f"keyboard.type {typed['playwright_ms']['median']:.1f} ms (x{typed['speedup_median']:.1f})")
    RESULTS.mkdir(parents=True, exist_ok=True)
    print(f"profile at 200 elements: {json.dumps(profile)}")
    result = {"forwards": forwards, "cost_model": fit, "cold_forwards": cold, "onnx_profile": profile, "end_to_end": e2e, "typing": typed, "goals": GOALS, "machine": info, "command": COMMAND,
              "argv": sys.argv[1:]}
    (RESULTS / "inference.json").write_text(json.dumps(result, indent=2) + "\n")
    write_results_markdown(RESULTS / "inference.md", markdown(forwards, fit, cold, e2e, typed, info)
                           + "\nONNX profile at 200 elements: `" + json.dumps(profile) + "`\n")


if __name__ == "__main__":
    main()
