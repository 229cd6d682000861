"""Exploration episodes/s for 1, 2 and 4 workers: in-process (N pages of one Chromium) vs Ray (N actors, each with
its own Chromium and one page), the same pi_w episodes on the same seeds, in one run.

Work per configuration is what the training loop does: calls of N seeds (one episode per page per control step)
of pi_w, so the Ray numbers include the policy snapshot per call and the traces sent back with the episodes. Besides wall-clock episodes/s we count the CPU seconds of this process and every process under it
(Chromium, Playwright's driver and, for a local Ray, the GCS, raylet and worker processes): episodes per CPU
second is the per-core rate a cluster node reaches once its cores are busy, and does not depend on what else
this shared machine is doing. The driver's own CPU per episode bounds how many workers one learner can feed.

    python benchmarks/scaling.py [--episodes 24] [--workers 1 2 4] [--task enter-text]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import sys
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.training_helpers import scripted_demos  # noqa: E402
from webagent.policies.neural_policy import NeuralPolicy  # noqa: E402
from webagent.training.ray_backend import RayBackend, RayBackendConfig, SnapshotMaker, import_ray  # noqa: E402
from webagent.training.rollouts import EnvPoolBackend, RolloutBackend  # noqa: E402
from webagent.training.step_limits import demo_step_limit  # noqa: E402
from webagent.workflows.induction import induce_lattice  # noqa: E402
from webagent.workflows.policy import WorkflowPolicy, WorkflowTrace  # noqa: E402
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

RESULTS = ROOT / "benchmarks" / "results"
COMMAND = "python benchmarks/scaling.py"
TICKS = os.sysconf("SC_CLK_TCK")


# ------------------------------------------------------------------------------------------------ CPU accounting


def _proc_table() -> dict[int, tuple[int, float]]:
    """pid -> (parent pid, CPU seconds so far) for every live process."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        table[int(entry.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / TICKS)
    return table


def tree_cpu_seconds(root: int) -> dict[int, float]:
    """CPU seconds of ``root`` and all its live descendants, per pid."""
    table = _proc_table()
    children: dict[int, list[int]] = {}
    for pid, (parent, _) in table.items():
        children.setdefault(parent, []).append(pid)
    out, stack = {}, [root]
    while stack:
        pid = stack.pop()
        if pid in table:
            out[pid] = table[pid][1]
            stack.extend(children.get(pid, []))
    return out


def cpu_delta(before: dict[int, float], after: dict[int, float]) -> float:
    """CPU used between two snapshots (processes born in between count from zero; ones that died are lost, which
    undercounts slightly: few processes end during a measurement)."""
    return sum(seconds - before.get(pid, 0.0) for pid, seconds in after.items())


# ------------------------------------------------------------------------------------------------ measurement


async def explore(backend: RolloutBackend, policy: WorkflowPolicy, seeds: list[int], per_call: int) -> dict[str, Any]:
    """pi_w episodes on ``seeds`` in calls of ``per_call`` seeds, as the training loop explores."""
    await backend.run(policy, seeds[:per_call], "train")  # warm-up: pages loaded, snapshot cached in workers
    me = os.getpid()
    tree_before, driver_before = tree_cpu_seconds(me), time.process_time()
    started = time.perf_counter()
    episodes = []
    for start in range(0, len(seeds), per_call):
        batch = await backend.run(policy, seeds[start:start + per_call], "train")
        assert all(isinstance(e.trace, WorkflowTrace) for e in batch)  # what pi_w's update needs
        episodes += batch
    wall = time.perf_counter() - started
    cpu = cpu_delta(tree_before, tree_cpu_seconds(me))
    driver = time.process_time() - driver_before
    assert [e.seed for e in episodes] == seeds
    return {"episodes": len(episodes), "seconds": wall, "episodes_per_s": len(episodes) / wall,
            "cpu_seconds": cpu, "episodes_per_cpu_s": len(episodes) / cpu,
            "driver_cpu_ms_per_episode": 1000 * driver / len(episodes),
            "success": sum(e.success for e in episodes) / len(episodes),
            "actions": [len(e.steps) for e in episodes]}


async def measure(make: Callable[[], Awaitable[RolloutBackend]], policy: WorkflowPolicy, seeds: list[int],
                  n: int) -> dict[str, Any]:
    started = time.perf_counter()
    backend = await make()
    startup = time.perf_counter() - started
    try:
        return {"startup_s": startup, **await explore(backend, policy, seeds, n)}
    finally:
        await backend.close()


def weights_snapshot_ms() -> dict[str, float]:
    """Driver cost of one new DOMnet version: hash + serialise (sent once per version, not per call)."""
    policy, sizes = NeuralPolicy(), []
    maker = SnapshotMaker(lambda blob: sizes.append(len(blob)) or blob)
    started = time.perf_counter()
    maker.snapshot(policy)
    new_version = time.perf_counter() - started
    started = time.perf_counter()
    maker.snapshot(policy)  # unchanged: hash only, nothing stored or sent
    unchanged = time.perf_counter() - started
    return {"new_version_ms": 1000 * new_version, "unchanged_ms": 1000 * unchanged, "megabytes": sizes[0] / 1e6}


def machine_info() -> dict:
    import playwright

    ray = import_ray()
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(), "ray": ray.__version__,
            "playwright": getattr(playwright, "__version__", "?"), "load_average": os.getloadavg()}


async def run(task: str, policy: WorkflowPolicy, workers: list[int], seeds: list[int]) -> list[dict[str, Any]]:
    spec, step_limit = f"miniwob:{task}", demo_step_limit(policy.lattices)
    ray = import_ray()
    cores = os.cpu_count() or 1
    # One local Ray for all Ray configurations; every worker claims a fraction of a CPU so 4 fit on this machine.
    ray.init(num_cpus=cores, include_dashboard=False, log_to_driver=False)
    cpus_per_worker = cores / max(workers)
    rows = []
    try:
        for n in workers:
            local = await measure(lambda: EnvPoolBackend.create(spec, n, step_limit, run_seed=0), policy, seeds, n)

            async def start_ray() -> RolloutBackend:
                config = RayBackendConfig(workers=n, cpus_per_worker=cpus_per_worker)
                return RayBackend.start(spec, step_limit, 0, config)

            remote = await measure(start_ray, policy, seeds, n)
            assert remote.pop("actions") == local.pop("actions")  # same seeds, same episodes: same work
            rows.append({"n": n, "in_process": local, "ray": remote,
                         "ray_over_local_eps": remote["episodes_per_s"] / local["episodes_per_s"],
                         "ray_over_local_cpu_per_episode": local["episodes_per_cpu_s"] / remote["episodes_per_cpu_s"]})
            print(f"n={n}: in-process {local['episodes_per_s']:.2f} ep/s, ray {remote['episodes_per_s']:.2f} ep/s",
                  flush=True)
    finally:
        ray.shutdown()
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    header = ["workers", "in-process ep/s", "Ray ep/s", "Ray / in-process", "in-process ep/CPU-s",
              "Ray ep/CPU-s", "CPU per ep, Ray / in-process", "driver CPU ms/ep (in-proc / Ray)", "Ray start s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        local, remote = r["in_process"], r["ray"]
        lines.append("| " + " | ".join([
            f"{r['n']} ({r['n']} pages / {r['n']} actors)", f"{local['episodes_per_s']:.2f}",
            f"{remote['episodes_per_s']:.2f}", f"{r['ray_over_local_eps']:.2f}x",
            f"{local['episodes_per_cpu_s']:.2f}", f"{remote['episodes_per_cpu_s']:.2f}",
            f"{r['ray_over_local_cpu_per_episode']:.2f}x",
            f"{local['driver_cpu_ms_per_episode']:.1f} / {remote['driver_cpu_ms_per_episode']:.1f}",
            f"{remote['startup_s']:.1f}"]) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=24, help="measured episodes per configuration")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--task", default="enter-text", help="a MiniWoB task tests/solvers.py can demonstrate")
    args = parser.parse_args()
    seeds = list(range(5000, 5000 + args.episodes))

    policy = WorkflowPolicy([induce_lattice(d) for d in scripted_demos(args.task, [101, 102])])
    rows = asyncio.run(run(args.task, policy, args.workers, seeds))
    weights = weights_snapshot_ms()
    text = table(rows)
    print(text)
    print(f"DOMnet weights: {weights['megabytes']:.1f} MB, new version {weights['new_version_ms']:.0f} ms "
          f"(hash + serialise, once per version), unchanged {weights['unchanged_ms']:.0f} ms (hash only)")

    info = {**machine_info(), "task": args.task, "episodes_per_config": args.episodes}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "scaling.json").write_text(json.dumps(
        {"machine": info, "command": COMMAND, "rows": rows, "domnet_weights": weights}, indent=2) + "\n")
    write_results_markdown(
        RESULTS / "scaling.md",
        "# Scaling: exploration episodes/s, in-process pages vs Ray workers\n\n"
        f"pi_w exploration on miniwob:{args.task} (lattices from 2 scripted demos), {args.episodes} episodes per "
        "cell after a warm-up call, in calls of N seeds as the training loop makes them; the same seeds give the "
        "same episodes on both backends (checked). In-process: N pages of one Chromium; Ray: N actors with one "
        "Chromium and one page each, on a local Ray instance. CPU = this process and all its descendants "
        "(Chromium, Playwright, Ray's GCS/raylet/workers).\n\n"
        f"{text}\n\n"
        f"DOMnet weights: {weights['megabytes']:.1f} MB; a new version costs the driver "
        f"{weights['new_version_ms']:.0f} ms (hash + serialise; put in the object store once, fetched once per "
        f"worker), an unchanged one {weights['unchanged_ms']:.0f} ms (hash only).\n\n"
        f"Machine: `{json.dumps(info)}`\n\nReproduce: `{COMMAND}`\n")


if __name__ == "__main__":
    main()
