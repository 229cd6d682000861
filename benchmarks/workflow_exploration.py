"""Workflow-guided exploration on real MiniWoB++ pages with 10 human demos per task, vs uniform random exploration.

Per task, in one run on the same pool of pages:
  (a) successes in the first N exploration episodes: pi_w (learning after every episode) vs a uniform random
      policy over the same Click/Type action space (ratio = pi_w / random);
  (b) episodes and seconds until pi_w's replay buffer holds 100 successes (exploration continues past N for this,
      up to --max-episodes);
  (c) pi_w-only greedy success on test-mode episodes, beside the paper's "pi_w only" column.
Demos: the first 10 files (sorted by name) of shared/demos/miniwob/2017-10-16_second-turk/<task> whose
rawReward >= 1.

    python benchmarks/workflow_exploration.py                       # full: 12 tasks, 1000 episodes, 200 test
    python benchmarks/workflow_exploration.py --tasks login-user,enter-text --episodes 200 --test-episodes 50
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import sys
import time

from webagent.core.errors import WebAgentError
from webagent.demos.format import Demo
from webagent.demos.miniwob_import import import_miniwob_file
from webagent.tasks.pool import EnvPool
from webagent.workflows.baseline import UniformRandomPolicy
from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.explore import explore
from webagent.workflows.induction import InductionConfig, induce_lattice
from webagent.workflows.policy import WorkflowPolicy
from webagent.workflows.render import best_workflow
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import HUMAN_DEMOS as DEMO_DIR, PUBLISHED, RESULTS, write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import HUMAN_DEMOS as DEMO_DIR, PUBLISHED, RESULTS, write_results_markdown

TASKS = ["login-user", "enter-text", "click-checkboxes", "click-checkboxes-soft", "click-checkboxes-large",
         "multi-orderings", "social-media", "social-media-all", "email-inbox", "enter-time",
         "choose-date-nodelay", "use-autocomplete-nodelay"]
# Episode step limits of the authors' configs (default 10).
STEP_LIMITS = {"click-checkboxes": 7, "click-checkboxes-soft": 7, "click-checkboxes-large": 18,
               "choose-date-nodelay": 15, "social-media": 3}
BUFFER_TARGET = 100


def load_demos(task: str, n: int) -> tuple[list[Demo], list[str]]:
    demos, names = [], []
    for path in sorted((DEMO_DIR / task).glob("*.json*")):
        try:
            demo = import_miniwob_file(path)
        except WebAgentError as error:  # a recording the importer rejects is reported, not fatal
            print(f"skipping {path.name}: {error}", file=sys.stderr)
            continue
        if demo.reward is not None and demo.reward >= 1:
            demos.append(demo)
            names.append(path.name)
        if len(demos) == n:
            break
    return demos, names


async def run_task(task: str, args: argparse.Namespace, paper: dict) -> dict:
    demos, names = load_demos(task, args.demos)
    started = time.perf_counter()
    policy = WorkflowPolicy([induce_lattice(d) for d in demos])
    induce_s = time.perf_counter() - started
    pool = await EnvPool.create(f"miniwob:{task}", args.pages, max_steps=STEP_LIMITS.get(task, 10))
    try:
        buffer = ReplayBuffer()
        ours = await explore(pool, policy, args.episodes, buffer, seed=0, buffer_target=BUFFER_TARGET)
        first_n = ours.successes_in_first(args.episodes)
        if ours.episodes_to_target is None and args.max_episodes > args.episodes:  # keep exploring for (b)
            more = await explore(pool, policy, args.max_episodes - args.episodes, buffer, seed=args.episodes,
                                 buffer_target=BUFFER_TARGET, stop_at_target=True)
            if more.episodes_to_target is not None:
                ours.episodes_to_target = args.episodes + more.episodes_to_target
                ours.seconds_to_target = ours.wall_seconds + (more.seconds_to_target or 0.0)
        baseline = await explore(pool, UniformRandomPolicy(), args.episodes, None, seed=0, learn=False)
        test = await explore(pool, policy.greedy(), args.test_episodes, None, seed=10**6, learn=False, split="test")
    finally:
        await pool.close()
    random_n = baseline.successes_in_first(args.episodes)
    row = {
        "task": task, "demos": names, "lattice_edges": [lat.n_edges for lat in policy.lattices],
        "induce_seconds": induce_s,
        "explore_successes": first_n, "random_successes": random_n,
        "ratio": (first_n / random_n) if random_n else None,
        "episodes_to_100": ours.episodes_to_target, "seconds_to_100": ours.seconds_to_target,
        "greedy_test_success": test.successes / max(1, test.episodes), "test_episodes": test.episodes,
        "paper_pi_w_only": paper.get(task, {}).get("pi_w_only"),
        "explore": ours.as_dict(), "random": baseline.as_dict(),
        "best_workflow_demo0": best_workflow(policy, 0),
    }
    print(f"{task:26s} pi_w {first_n:4d}/{args.episodes}  random {random_n:4d}/{args.episodes}  "
          f"to100 {row['episodes_to_100']}  greedy {row['greedy_test_success']:.2f}  "
          f"({ours.episodes_per_second:.1f} ep/s)", flush=True)
    return row


def markdown(rows: list[dict], args: argparse.Namespace) -> str:
    n = args.episodes
    lines = [f"| task | pi_w successes / {n} | random / {n} | ratio | episodes to 100 | s to 100 | "
             f"greedy test ({args.test_episodes}) | paper pi_w only | explore ep/s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = f"{r['ratio']:.1f}x" if r["ratio"] is not None else ("inf" if r["explore_successes"] else "-")
        to100 = r["episodes_to_100"] if r["episodes_to_100"] is not None else f">{args.max_episodes}"
        secs = f"{r['seconds_to_100']:.0f}" if r["seconds_to_100"] is not None else "-"
        paper = f"{r['paper_pi_w_only']:.2f}" if r["paper_pi_w_only"] is not None else "n/a"
        lines.append(f"| {r['task']} | {r['explore_successes']} | {r['random_successes']} | {ratio} | {to100} | "
                     f"{secs} | {r['greedy_test_success']:.2f} | {paper} | {r['explore']['episodes_per_second']:.1f} |")
    return "\n".join(lines)


def write_results(rows: list[dict], args: argparse.Namespace) -> tuple[str, str]:
    split_total = {k: sum(r["explore"]["time_split_s"][k] for r in rows) for k in ("observe", "act", "policy", "other")}
    report = {
        "benchmark": "workflow_exploration", "command": "python " + " ".join(sys.argv),
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()},
        "settings": vars(args), "induction": InductionConfig().model_dump(), "demo_source": str(DEMO_DIR), "rows": rows,
        "explore_time_split_s": split_total,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(report, indent=1))
    table = markdown(rows, args)
    total = sum(split_total.values()) or 1.0
    split_line = ", ".join(f"{k} {v / total:.0%}" for k, v in split_total.items())
    write_results_markdown(
        RESULTS / f"{args.out}.md",
        f"# Workflow exploration\n\n`{report['command']}` on {report['machine']['platform']}, "
        f"{report['machine']['cpus']} CPUs, {args.pages} pages.\nDemos: first {args.demos} files (sorted) with "
        f"rawReward >= 1 from 2017-10-16_second-turk (listed in the JSON).\n\n{table}\n\n"
        f"Exploration time (summed over pages): {split_line}.\n")
    return table, split_line


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--episodes", type=int, default=1000, help="exploration episodes compared with random")
    parser.add_argument("--max-episodes", type=int, default=3000, help="explore up to this many for (b)")
    parser.add_argument("--test-episodes", type=int, default=200)
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--pages", type=int, default=4)
    parser.add_argument("--out", default="workflow_exploration")
    args = parser.parse_args()
    if not DEMO_DIR.is_dir():
        sys.exit(f"demos not found at {DEMO_DIR} (set WEBAGENT_SHARED)")
    paper = json.loads(PUBLISHED.read_text())["wge_paper"]
    rows: list[dict] = []
    for task in args.tasks.split(","):
        rows.append(await run_task(task, args, paper))
        table, split_line = write_results(rows, args)  # after every task: a later crash keeps the finished rows
    print(table)
    print("explore time split:", split_line)


if __name__ == "__main__":
    asyncio.run(main())
