"""Episode step limits: read from the demos (the default) against the authors' hand-set table, side by side.

Per task: the same 10 human demos (the first by name with rawReward >= 1), the same seed and budget, trained once
with ``max_steps`` from the authors' per-task configs (the table webagent no longer has) and once with the default
(``max_steps=None``: webagent.training.step_limits reads it from the demos); then success on --test-episodes fresh
test-mode episodes with a 95% Wilson interval. Resumable: (task, limit) pairs already in the results are skipped.

    python benchmarks/step_limits.py --tasks social-media,use-spinner --minutes 4 --test-episodes 200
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

from webagent.core.files import atomic_write_text
from webagent.training.demo_source import select_demos
from webagent.training.step_limits import demo_step_limit
from webagent.training.wge import TrainConfig, train
from webagent.workflows.induction import induce_lattice

try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import HUMAN_DEMOS as DEMO_DIR, RESULTS, ROOT, write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import HUMAN_DEMOS as DEMO_DIR, RESULTS, ROOT, write_results_markdown

# The baseline: the authors' per-task step limits (their configs), 10 for every other task.
AUTHORS_LIMITS = {
    "click-checkboxes": 7, "click-checkboxes-soft": 7, "click-tab-2-hard": 7, "click-checkboxes-large": 18,
    "book-flight": 15, "book-flight-nodelay": 15, "choose-date": 15, "choose-date-nodelay": 15,
    "choose-date-easy": 15, "choose-date-medium": 15, "social-media": 3, "use-spinner": 20,
    "email-inbox-nl-turk": 6, "email-inbox-forward-nl": 6, "email-inbox-forward-nl-turk": 6,
}


def authors_limit(task: str) -> int:
    return 15 if task.startswith("flight.") else AUTHORS_LIMITS.get(task, 10)


def run_one(task: str, limit: int | None, args: argparse.Namespace, demos: list) -> dict[str, Any]:
    config = TrainConfig(task=f"miniwob:{task}", seed=args.seed, pages=args.pages, max_minutes=args.minutes,
                         test_episodes=args.test_episodes, max_steps=limit)
    started = time.perf_counter()
    result = train(config, demos, ROOT / "runs" / "step_limits" / task / str(limit or "demos"), show_progress=False)
    assert result.test is not None
    return {"step_limit": result.step_limit, "success": result.test.success_rate,
            "ci95": [result.test.ci_low, result.test.ci_high], "test_episodes": result.test.episodes,
            "training_episodes": result.counters.episodes, "training_seconds": round(result.counters.seconds, 1),
            "best_validation": result.counters.best_validation, "wall_seconds": round(time.perf_counter() - started, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="social-media,use-spinner")
    parser.add_argument("--minutes", type=float, default=4.0)
    parser.add_argument("--test-episodes", type=int, default=200)
    parser.add_argument("--pages", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS / "step_limits.json")
    args = parser.parse_args()
    data = json.loads(args.out.read_text()) if args.out.exists() else {"rows": {}}
    data.update(command="python benchmarks/step_limits.py " + " ".join(sys.argv[1:]),
                machine=f"{platform.machine()}, {os.cpu_count()} cores", minutes=args.minutes)
    for task in args.tasks.split(","):
        demos = select_demos(DEMO_DIR / task, limit=10, min_reward=1.0).demos
        row = data["rows"].setdefault(task, {"derived_limit": demo_step_limit([induce_lattice(d) for d in demos]),
                                             "authors_limit": authors_limit(task)})
        for key, limit in (("authors", authors_limit(task)), ("demos", None)):
            if key not in row:
                row[key] = run_one(task, limit, args, demos)
                print(f"{task} {key}: limit {row[key]['step_limit']}, success {row[key]['success']:.3f}", flush=True)
                atomic_write_text(args.out, json.dumps(data, indent=1))
    lines = ["# Step limits from the demos against the authors' table", "",
             f"Command: `{data['command']}`  ", f"Machine: {data['machine']}; {data['minutes']} minutes of WGE per "
             "row, 10 human demos, the same seed; success on fresh test-mode episodes (95% Wilson interval).", "",
             "| task | authors' limit | success | from the demos | success |", "|---|---|---|---|---|"]
    for task, row in data["rows"].items():
        cells = [f"{row[k]['success']:.3f} [{row[k]['ci95'][0]:.3f}, {row[k]['ci95'][1]:.3f}]" if k in row else "-"
                 for k in ("authors", "demos")]
        lines.append(f"| {task} | {row['authors_limit']} | {cells[0]} | {row['derived_limit']} | {cells[1]} |")
    text = "\n".join(lines) + "\n"
    write_results_markdown(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
