"""Demonstration efficiency: success against the number of demos a user records, WGE with 1 to 10 human demos.

Per task and demo count k: WGE trained with the default TrainConfig (step limit, goal view and plateau stop all
derived) on k successful human demos of ``2017-10-16_second-turk``. Draw 0 is the first k by name; draws 1, 2, ...
are k demos sampled with that draw's seed, so one lucky demo does not decide a row. Success on --test-episodes
fresh test-mode episodes (95% Wilson interval). Resumable per (task, k, draw). Writes the table (mean and range
over draws) and a plot (success against demos, log scale, one line per task).

    python benchmarks/demo_efficiency.py --tasks email-inbox --counts 1,3 --draws 2 --minutes 3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from webagent.core.files import atomic_write_text
from webagent.training.demo_source import select_demos
from webagent.training.wge import TrainConfig, train

try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

ROOT = Path(__file__).resolve().parents[1]
HUMAN_DEMOS = Path(os.environ.get("WEBAGENT_SHARED", ROOT.parent / "shared")) / "demos" / "miniwob" / "2017-10-16_second-turk"
RESULTS = ROOT / "benchmarks" / "results"
TASKS = "click-checkboxes-large,click-checkboxes-soft,email-inbox-nl-turk,social-media,enter-time,choose-date-nodelay"


def draw_demos(task: str, count: int, draw: int) -> list:
    demos = sorted(select_demos(HUMAN_DEMOS / task, min_reward=1.0).demos, key=lambda d: d.provenance.source or "")
    if draw == 0:
        return demos[:count]
    picked = np.random.default_rng([draw, count]).choice(len(demos), size=min(count, len(demos)), replace=False)
    return [demos[i] for i in sorted(picked)]


def run_one(task: str, count: int, draw: int, args: argparse.Namespace) -> dict[str, Any]:
    demos = draw_demos(task, count, draw)
    config = TrainConfig(task=f"miniwob:{task}", seed=args.seed, pages=args.pages, max_minutes=args.minutes,
                         test_episodes=args.test_episodes)
    started = time.perf_counter()
    result = train(config, demos, ROOT / "runs" / "demo_efficiency" / task / f"{count}-{draw}", show_progress=False)
    assert result.test is not None
    return {"demos": [Path(d.provenance.source or "").name for d in demos], "success": result.test.success_rate,
            "ci95": [result.test.ci_low, result.test.ci_high], "test_episodes": result.test.episodes,
            "training_seconds": round(result.counters.seconds, 1), "training_episodes": result.counters.episodes,
            "wall_seconds": round(time.perf_counter() - started, 1)}


def plot(data: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 3.5), dpi=100)
    shown: set[int] = set()
    for task, rows in data["rows"].items():
        counts = sorted({int(key.split("-")[0]) for key in rows})
        means = [np.mean([r["success"] for key, r in rows.items() if int(key.split("-")[0]) == k]) for k in counts]
        axis.plot(counts, means, marker="o", label=f"WGE {task}")
        shown.update(counts)
    axis.set_xscale("log")
    axis.minorticks_off()
    axis.set_xticks(sorted(shown), [str(k) for k in sorted(shown)])
    axis.set_xlabel("human demos")
    axis.set_ylabel("test success")
    axis.set_ylim(0, 1.02)
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def table(data: dict[str, Any]) -> list[str]:
    lines = ["| task | demos | draws | mean success | range over draws | training min (mean) |", "|---|---|---|---|---|---|"]
    for task, rows in data["rows"].items():
        for count in sorted({int(key.split("-")[0]) for key in rows}):
            runs = [r for key, r in rows.items() if int(key.split("-")[0]) == count]
            wins = [r["success"] for r in runs]
            minutes = np.mean([r["training_seconds"] for r in runs]) / 60
            lines.append(f"| {task} | {count} | {len(runs)} | {np.mean(wins):.3f} | {min(wins):.3f}-{max(wins):.3f} | "
                         f"{minutes:.1f} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=TASKS)
    parser.add_argument("--counts", default="1,2,3,5,10")
    parser.add_argument("--draws", type=int, default=3, help="draws per count below 10 (10 demos: one draw)")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--test-episodes", type=int, default=500)
    parser.add_argument("--pages", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS / "demo_efficiency.json")
    args = parser.parse_args()
    data = json.loads(args.out.read_text()) if args.out.exists() else {"rows": {}}
    data.update(machine=f"{platform.machine()}, {os.cpu_count()} cores")
    command = "python benchmarks/demo_efficiency.py " + " ".join(sys.argv[1:])
    for task in args.tasks.split(","):
        rows = data["rows"].setdefault(task, {})
        for count in (int(c) for c in args.counts.split(",")):
            for draw in range(args.draws if count < 10 else 1):
                key = f"{count}-{draw}"
                if key not in rows:
                    rows[key] = {**run_one(task, count, draw, args), "minutes": args.minutes, "command": command}
                    if command not in data.setdefault("commands", []):  # the commands that produced rows
                        data["commands"].append(command)
                    print(task, key, rows[key]["success"], flush=True)
                    atomic_write_text(args.out, json.dumps(data, indent=1))
    plot(data, args.out.with_suffix(".png"))
    lines = ["# Demonstration efficiency: WGE with 1 to 10 human demos", "",
             "Commands: " + "; ".join(f"`{c}`" for c in data["commands"]) + "  ",
             f"Machine: {data['machine']}. Each run: the default TrainConfig, the budget in its JSON row; draw 0 is "
             "the first k demos by name, other draws sample k with the draw's seed.", "",
             *table(data), "", f"![success against demos]({args.out.with_suffix('.png').name})"]
    text = "\n".join(lines) + "\n"
    write_results_markdown(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
