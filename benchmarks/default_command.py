"""The plain default command on MiniWoB++ tasks: what a user gets from `webagent train --demos DIR --demos-limit 10
--minutes M` with no per-task flag, beside the hand-tuned rows it replaces and the paper.

Each task runs the CLI itself (a subprocess, as a user would) into runs/default/<task>, then reads its
summary.json: test success on the default 200 test-mode episodes with a 95% interval, the step limit and goal view
the run derived, training time and episodes. Resumable: a task whose run folder has a summary is read, not rerun.

    python benchmarks/default_command.py --tasks email-inbox-nl-turk,email-inbox-forward-nl-turk --minutes 10
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import HUMAN_DEMOS, PUBLISHED, RESULTS, ROOT, write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import HUMAN_DEMOS, PUBLISHED, RESULTS, ROOT, write_results_markdown

TUNED = RESULTS / "miniwob_success.json"


def command(demos: Path, minutes: float, out: Path, test_episodes: int | None = None) -> list[str]:
    """The plain default command on a folder of demos; ``test_episodes`` None keeps the CLI's default."""
    argv = ["webagent", "train", "--demos", os.path.relpath(demos, ROOT), "--demos-limit", "10",
            "--minutes", f"{minutes:g}", "--out", os.path.relpath(out, ROOT)]
    return argv + (["--test-episodes", str(test_episodes)] if test_episodes is not None else [])


def run_default(demos: Path, minutes: float, out: Path, test_episodes: int | None = None) -> dict[str, Any]:
    """Run ``command(...)`` as a user would (a subprocess) unless ``out`` already holds its summary, then read the
    run folder: test success, the derived step limit and goal view, training time and episodes, and when validation
    first reached 0.95. A run that leaves no summary gives {"error": the tail of its output}."""
    argv = command(demos, minutes, out, test_episodes)
    if not (out / "summary.json").exists():
        done = subprocess.run([sys.executable, "-m", "webagent.cli.main", *argv[1:]], cwd=ROOT, check=False,
                              capture_output=True, text=True)
        if not (out / "summary.json").exists():
            return {"error": (done.stdout + done.stderr)[-500:], "command": " ".join(argv)}
    summary = json.loads((out / "summary.json").read_text())
    test, counters, config = summary["test"], summary["counters"], summary["config"]
    return {"success": test["success_rate"], "ci95": [test["ci_low"], test["ci_high"]], "test_episodes": test["episodes"],
            "mean_reward": test["mean_reward"], "step_limit": summary.get("step_limit"), "goal_view": config["featurizer"]["goal_view"],
            "training_seconds": counters["seconds"], "training_episodes": counters["episodes"],
            "best_validation": counters["best_validation"], "first_095": first_validation_at(out, 0.95),
            "command": " ".join(argv)}


def first_validation_at(run: Path, level: float) -> dict[str, float] | None:
    """Seconds and training episodes at the run's first validation scoring ``level`` or more (the score validation
    ranks networks by), or None when none did."""
    metrics = run / "metrics.jsonl"
    for line in metrics.read_text().splitlines() if metrics.exists() else []:
        record = json.loads(line)
        if record.get("kind") == "eval" and record.get("stopped_rate", record.get("credit", record["success_rate"])) >= level:
            return {"seconds": record["seconds"], "episodes": record["episodes"]}
    return None


def run_task(task: str, minutes: float) -> dict[str, Any]:
    return run_default(HUMAN_DEMOS / task, minutes, ROOT / "runs" / "default" / task)


def tuned_row(task: str) -> str:
    rows = json.loads(TUNED.read_text()).get("tasks", {}) if TUNED.exists() else {}
    wge = rows.get(task, {}).get("modes", {}).get("wge")
    return f"{wge['success']:.3f} ({wge.get('budget_minutes', '?')} min)" if wge else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="email-inbox-nl-turk")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=RESULTS / "default_command.json")
    args = parser.parse_args()
    data = json.loads(args.out.read_text()) if args.out.exists() else {"rows": {}}
    data.update(machine=f"{platform.machine()}, {os.cpu_count()} cores",
                command="python benchmarks/default_command.py " + " ".join(sys.argv[1:]))
    paper = json.loads(PUBLISHED.read_text())["wge_paper"] if PUBLISHED.exists() else {}
    for task in args.tasks.split(","):
        data["rows"][task] = run_task(task, args.minutes)
        args.out.write_text(json.dumps(data, indent=1))
        print(task, data["rows"][task], flush=True)
    lines = ["# The plain default command", "", f"Command: `{data['command']}`  ",
             f"Machine: {data['machine']}. Each row is `webagent train --demos DIR --demos-limit 10 --minutes M` and "
             "nothing else (the row's own command is in the JSON); success on the run's 200 test-mode episodes.", "",
             "| task | default command | 95% interval | step limit | goal view | training min | episodes | "
             "hand-tuned row | paper WGE |", "|---|---|---|---|---|---|---|---|---|"]
    for task, row in data["rows"].items():
        if "error" in row:
            lines.append(f"| {task} | failed: {row['error'][:80]!r} | | | | | | | |")
            continue
        wge = paper.get(task, {}).get("wge")
        lines.append(f"| {task} | {row['success']:.3f} | [{row['ci95'][0]:.3f}, {row['ci95'][1]:.3f}] | "
                     f"{row['step_limit']} | {row['goal_view']} | {row['training_seconds'] / 60:.1f} | "
                     f"{row['training_episodes']} | {tuned_row(task)} | {wge if wge is not None else '-'} |")
    text = "\n".join(lines) + "\n"
    write_results_markdown(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
