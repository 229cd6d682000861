"""The shipped webmail policy through the torch-free runtime, on seeded inboxes with unseen names.

For each seed the example app draws a test-split inbox (sender and recipient names held out from training) and a
forward goal; the runtime (ONNX + Playwright, ``AsyncAgent.run``) gets only the goal's words, as ``webagent run`` does.
A uniform random policy over the same Click/Type actions runs on the same seeds as the baseline.

    python benchmarks/webmail_runtime.py --episodes 200
"""

from __future__ import annotations

import argparse
import asyncio
import json
import platform
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from webagent.browser import AsyncBrowser
from webagent.core import Goal
from webagent.runtime import AsyncAgent
from webagent.tasks import AsyncWebEnv, rollout
from webagent.tasks.site import SiteSpec, SiteTask
from webagent.training.evaluate import wilson_interval
from webagent.workflows.baseline import UniformRandomPolicy
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SPECS = {"forward": ROOT / "examples" / "webmail" / "forward.json", "any": ROOT / "examples" / "webmail" / "task.json"}


async def runtime_success(agent: AsyncAgent, spec: SiteSpec, seeds: range, browser: AsyncBrowser
                          ) -> tuple[list[bool], list[float], Counter[str]]:
    """Success of each run (the site's check ends it), its time, and how the learned stop did: ``exact`` when
    the stop head says "done" on the page where the check first held, ``late`` when it would act on, ``early``
    when it stopped before the task was done, ``unfinished`` for the other failures."""
    wins, seconds, stops = [], [], Counter()
    for seed in seeds:
        page = await browser.new_page()
        task = SiteTask(spec, page)
        drawn = await task.reset(seed, "test")
        words = Goal(utterance=drawn.utterance)  # what a user types: no fields
        started = time.perf_counter()
        result = await agent.run(words, page, task=task, learned_stop=True)
        seconds.append(time.perf_counter() - started)
        wins.append(bool(result.success))
        if result.success:
            stop_p = await agent.judges_done(words, page, [s.action for s in result.steps])
            stops["exact" if stop_p is not None and stop_p > 0.5 else "late"] += 1
        else:
            stops["early" if result.stop == "policy_done" else "unfinished"] += 1
        await page.close()
    return wins, seconds, stops


async def random_success(spec_path: Path, seeds: range, browser: AsyncBrowser, max_steps: int) -> list[bool]:
    env = await AsyncWebEnv.create(f"site:{spec_path}", browser=browser, max_steps=max_steps)
    try:
        policy = UniformRandomPolicy()
        return [(await rollout(env, policy, seed=s, split="test", rng=np.random.default_rng(s))).success for s in seeds]
    finally:
        await env.close()


async def main(args: argparse.Namespace) -> dict:
    agent = AsyncAgent.load(args.policy)
    rows = []
    browser = await AsyncBrowser.launch()
    try:
        for goal_kind in args.goals:
            spec = SiteSpec.load(SPECS[goal_kind])
            seeds = range(args.seed0, args.seed0 + args.episodes)
            wins, seconds, stops = await runtime_success(agent, spec, seeds, browser)
            random_wins = await random_success(SPECS[goal_kind], seeds, browser, agent.manifest.limits.max_steps)
            ours, base = sum(wins) / len(wins), sum(random_wins) / len(random_wins)
            rows.append({"goals": goal_kind, "episodes": len(wins), "runtime_success": ours,
                         "runtime_ci95": wilson_interval(sum(wins), len(wins)), "random_success": base,
                         "ratio_vs_random": (ours / base) if base else None,
                         "median_run_s": statistics.median(seconds), "learned_stop": dict(stops)})
    finally:
        await browser.close()
    return {"policy": str(args.policy), "split": "test (held-out names)", "rows": rows,
            "machine": {"python": platform.python_version(), "platform": platform.platform(), "cpus": __import__("os").cpu_count()},
            "command": "python benchmarks/webmail_runtime.py " + " ".join(sys.argv[1:])}


def write(report: dict) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "webmail_runtime.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = ["# Shipped webmail policy through the ONNX runtime (test-split inboxes, unseen names)", "",
             f"Command: `{report['command']}`  ", f"Policy: `{report['policy']}`", "",
             "Learned stop: on each successful run, whether the policy's stop head says \"done\" on the page where "
             "the site's check first held (exact) or would act on (late); early = it stopped before the task was done.",
             "",
             "| goals | episodes | runtime success [95% CI] | uniform random | ratio | median run (s) | stop exact / late / early |",
             "|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        lo, hi = r["runtime_ci95"]
        ratio = f"{r['ratio_vs_random']:.1f}x" if r["ratio_vs_random"] else "inf (random: 0)"
        lines.append(f"| {r['goals']} | {r['episodes']} | {r['runtime_success']:.3f} [{lo:.2f}, {hi:.2f}] | "
                     f"{r['random_success']:.3f} | {ratio} | {r['median_run_s']:.2f} | "
                     + " / ".join(str(r.get("learned_stop", {}).get(k, 0)) for k in ("exact", "late", "early")) + " |")
    write_results_markdown(RESULTS / "webmail_runtime.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=ROOT / "policies" / "webmail.json")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed0", type=int, default=0)
    parser.add_argument("--goals", nargs="+", default=["forward", "any"], choices=sorted(SPECS))
    write(asyncio.run(main(parser.parse_args())))
