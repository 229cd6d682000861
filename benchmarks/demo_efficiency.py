"""Demonstration efficiency: success against the number of human demos, WGE with 1 to 10 and BC+RL with 10 to 1,000.

Per task, method (--method) and demo count k, one training run with the default TrainConfig (step limit, goal
view and plateau stop all derived), scored on --test-episodes fresh test-mode episodes (95% Wilson interval):
  * wge: WGE on k successful human demos of ``2017-10-16_second-turk``. Draw 0 is the first k by name; draws 1,
    2, ... are k demos sampled with that draw's seed, so one lucky demo does not decide a row.
  * bc_rl: BC+RL (mode "bc_rl") on the first k successful demos of the union of COLLECTIONS (second-turk first,
    each collection sorted by file name). Files are read lazily until k pass, so there is one draw; a task with
    fewer than k usable demos trains on all of them, and its row and table say how many.
Both keep only demos with reward >= 1.0, as ``select_demos(..., min_reward=1.0)`` does. Resumable per (method,
task, k, draw): rows live in ``rows[task]`` under "k-draw" (wge; rows without a method are wge) or
"bc_rl:k-draw". --count-collections trains nothing: per task and collection it reads every file and stores
files, imported, passed the reward filter and the commonest reasons for the rest. Writes the table (mean and
range over draws), the collection counts and a plot (success against demos, log scale, one line per method and
task).

    python benchmarks/demo_efficiency.py --tasks email-inbox --counts 1,3 --draws 2 --minutes 3
    python benchmarks/demo_efficiency.py --method bc_rl --tasks enter-time --counts 10,100,1000 --minutes 10
    python benchmarks/demo_efficiency.py --count-collections
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from webagent.core.files import atomic_write_text
from webagent.demos.errors import DemoLoadError
from webagent.demos.format import Demo
from webagent.demos.io import scan_demo_files
from webagent.demos.miniwob_import import load_demo_or_recording
from webagent.training.demo_source import TrainingDemosError, select_demos, unsuccessful
from webagent.training.wge import TrainConfig, train

try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import HUMAN_DEMOS, MINIWOB_DEMOS, RESULTS, ROOT, write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import HUMAN_DEMOS, MINIWOB_DEMOS, RESULTS, ROOT, write_results_markdown

COLLECTIONS = ("2017-10-16_second-turk", "2017-10-26_third-turk", "2017-11-05_fourth-turk")  # bc_rl's, in order
TASKS = "click-checkboxes-large,click-checkboxes-soft,email-inbox-nl-turk,social-media,enter-time,choose-date-nodelay"
MIN_REWARD = 1.0
METHODS = {"wge": "WGE", "bc_rl": "BC+RL"}
DEFAULT_COUNTS = {"wge": "1,2,3,5,10", "bc_rl": "10,100,1000"}
TOP_REASONS = 5  # skip reasons kept per collection


# ------------------------------------------------------------------------------------------------ row keys


def row_key(method: str, count: int, draw: int) -> str:
    """"k-draw" for wge (the key the first rows were stored under), "method:k-draw" otherwise."""
    return f"{count}-{draw}" if method == "wge" else f"{method}:{count}-{draw}"


def parse_key(key: str) -> tuple[str, int, int]:
    method, _, rest = key.rpartition(":")
    count, draw = rest.split("-")
    return method or "wge", int(count), int(draw)


# ------------------------------------------------------------------------------------------------ the demos


def draw_demos(task: str, count: int, draw: int) -> list[Demo]:
    """wge: k successful demos of second-turk, the first k by name (draw 0) or sampled with the draw's seed."""
    demos = sorted(select_demos(HUMAN_DEMOS / task, min_reward=MIN_REWARD).demos,
                   key=lambda d: d.provenance.source or "")
    if draw == 0:
        return demos[:count]
    picked = np.random.default_rng([draw, count]).choice(len(demos), size=min(count, len(demos)), replace=False)
    return [demos[i] for i in sorted(picked)]


def first_demos(task: str, count: int) -> tuple[list[Demo], dict[str, int]]:
    """bc_rl: the first ``count`` successful demos of COLLECTIONS in order, and how many each collection gave.
    ``select_demos`` with a limit reads a collection's files only until the limit is reached."""
    demos: list[Demo] = []
    taken: dict[str, int] = {}
    for collection in COLLECTIONS:
        folder = MINIWOB_DEMOS / collection / task
        if len(demos) >= count:
            break
        if not folder.is_dir():
            continue
        try:
            picked = select_demos(folder, limit=count - len(demos), min_reward=MIN_REWARD).demos
        except TrainingDemosError:  # none usable in this collection
            continue
        demos += picked
        taken[collection] = len(picked)
    return demos, taken


# ------------------------------------------------------------------------------------------------ the runs


def run_one(task: str, count: int, draw: int, args: argparse.Namespace) -> dict[str, Any]:
    loading = time.perf_counter()
    if args.method == "wge":
        demos = draw_demos(task, count, draw)
        named: dict[str, Any] = {"demos": [Path(d.provenance.source or "").name for d in demos]}
    else:
        demos, taken = first_demos(task, count)
        named = {"demos_from": taken, "last_demo": Path(demos[-1].provenance.source or "").name if demos else None}
    config = TrainConfig(task=f"miniwob:{task}", mode=args.method, seed=args.seed, pages=args.pages,
                         max_minutes=args.minutes, test_episodes=args.test_episodes)
    started = time.perf_counter()
    result = train(config, demos, args.runs / task / row_key(args.method, count, draw).replace(":", "-"),
                   show_progress=False)
    assert result.test is not None
    return {"method": args.method, "demos_used": len(demos), **named, "success": result.test.success_rate,
            "ci95": [result.test.ci_low, result.test.ci_high], "test_episodes": result.test.episodes,
            "training_seconds": round(result.counters.seconds, 1), "training_episodes": result.counters.episodes,
            "step_limit": result.step_limit, "load_seconds": round(started - loading, 1),
            "wall_seconds": round(time.perf_counter() - started, 1)}


def run_rows(data: dict[str, Any], args: argparse.Namespace, command: str) -> None:
    """Every (task, count, draw) of the command that has no row yet; the JSON is rewritten after each."""
    for task in args.tasks.split(","):
        rows = data["rows"].setdefault(task, {})
        for count in (int(c) for c in args.counts.split(",")):
            draws = args.draws if args.method == "wge" and count < 10 else 1
            for draw in range(draws):
                key = row_key(args.method, count, draw)
                if key in rows:
                    continue
                rows[key] = {**run_one(task, count, draw, args), "minutes": args.minutes, "command": command}
                if command not in data.setdefault("commands", []):  # the commands that produced rows
                    data["commands"].append(command)
                print(task, key, rows[key]["success"], f"({rows[key]['demos_used']} demos)", flush=True)
                atomic_write_text(args.out, json.dumps(data, indent=1))


# ------------------------------------------------------------------------------------------------ collection counts


def is_text_link(path: Path) -> bool:
    """A git symlink checked out as a plain file: its bytes are the relative path of another collection's file."""
    with path.open("rb") as file:
        return file.read(3) == b"../"


def count_collection(folder: Path) -> dict[str, Any]:
    """Every demo file of one collection's task folder: files, imported, passed the reward filter (the test
    ``select_demos`` applies), and why the others were left out (the importer's reasons, commonest first).
    Each demo is dropped once counted, so memory stays flat."""
    counts: dict[str, Any] = {"files": 0, "imported": 0, "passed": 0, "text_links": 0}
    if not folder.is_dir():
        return {**counts, "reasons": [["no such folder", 1]], "seconds": 0.0}
    started, reasons = time.perf_counter(), Counter[str]()
    scan = scan_demo_files(folder)
    reasons.update(skipped.reason for skipped in scan.skipped)
    for path in scan.files:
        counts["files"] += 1
        try:
            demo = load_demo_or_recording(path)
        except DemoLoadError as error:
            reasons[error.reason] += 1
            counts["text_links"] += is_text_link(path)
            continue
        counts["imported"] += 1
        if unsuccessful(demo, MIN_REWARD):  # partial scores: one group
            band = "reward <= 0" if demo.reward <= 0 else f"0 < reward < {MIN_REWARD}"
            reasons[f"unsuccessful demo ({band})"] += 1
        else:
            counts["passed"] += 1
    commonest = reasons.most_common(TOP_REASONS)
    return {**counts, "reasons": [[why, n] for why, n in commonest],
            "other_reasons": sum(reasons.values()) - sum(n for _, n in commonest),
            "seconds": round(time.perf_counter() - started, 1)}


def count_collections(data: dict[str, Any], args: argparse.Namespace, command: str) -> None:
    for task in args.tasks.split(","):
        counted = data.setdefault("collections", {}).setdefault(task, {})
        for collection in COLLECTIONS:
            counted[collection] = count_collection(MINIWOB_DEMOS / collection / task)
            print(task, collection, {k: v for k, v in counted[collection].items() if k != "reasons"}, flush=True)
        if command not in data.setdefault("commands", []):
            data["commands"].append(command)
        atomic_write_text(args.out, json.dumps(data, indent=1))


# ------------------------------------------------------------------------------------------------ table and plot


def grouped(data: dict[str, Any]) -> dict[tuple[str, str], dict[int, list[dict[str, Any]]]]:
    """The rows by (method, task), then by demo count asked for; wge first."""
    groups: dict[tuple[str, str], dict[int, list[dict[str, Any]]]] = {}
    for method in METHODS:
        for task, rows in data["rows"].items():
            for key in rows:
                row_method, count, _ = parse_key(key)
                if row_method == method:
                    groups.setdefault((method, task), {}).setdefault(count, []).append(rows[key])
    return {group: dict(sorted(counts.items())) for group, counts in groups.items()}


def demos_used(row: dict[str, Any]) -> int:
    return row.get("demos_used", len(row.get("demos", [])))  # the first wge rows list their demos only


def plot(data: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 3.5), dpi=100)
    shown: set[int] = set()
    colours = {task: f"C{i % 10}" for i, task in enumerate(data["rows"])}  # a task keeps its colour across methods
    for (method, task), counts in grouped(data).items():
        used = [min(demos_used(r) for r in runs) for runs in counts.values()]  # fewer than asked: where it stopped
        means = [np.mean([r["success"] for r in runs]) for runs in counts.values()]
        axis.plot(used, means, marker="o", color=colours[task], linestyle="-" if method == "wge" else "--",
                  label=f"{METHODS[method]} {task}")
        shown.update(used)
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
    lines = ["| method | task | demos | draws | mean success | range over draws | training min (mean) |",
             "|---|---|---|---|---|---|---|"]
    for (method, task), counts in grouped(data).items():
        for count, runs in counts.items():
            wins = [r["success"] for r in runs]
            used = min(demos_used(r) for r in runs)
            demos = f"{count} (used {used})" if used < count else f"{count}"
            minutes = np.mean([r["training_seconds"] for r in runs]) / 60
            lines.append(f"| {METHODS[method]} | {task} | {demos} | {len(runs)} | {np.mean(wins):.3f} | "
                         f"{min(wins):.3f}-{max(wins):.3f} | {minutes:.1f} |")
    return lines


def collections_table(data: dict[str, Any]) -> list[str]:
    """Per task and collection: files, imported, passed the reward filter, and the main reasons for the rest."""
    lines = ["| task | collection | files | imported | passed filter | main reasons for the rest |",
             "|---|---|---|---|---|---|"]
    for task, collections in data.get("collections", {}).items():
        for collection, c in collections.items():
            reasons = "; ".join(f"{n}: {why}" for why, n in c["reasons"][:3])
            if c.get("text_links"):
                reasons += f" ({c['text_links']} of the files are git symlinks stored as text, naming another " \
                           "collection's file)"
            lines.append(f"| {task} | {collection} | {c['files']} | {c['imported']} | {c['passed']} | {reasons} |")
        total = {k: sum(c[k] for c in collections.values()) for k in ("files", "imported", "passed")}
        lines.append(f"| {task} | **all** | {total['files']} | {total['imported']} | **{total['passed']}** | |")
    return lines


def markdown(data: dict[str, Any], out: Path) -> str:
    lines = ["# Demonstration efficiency: WGE with 1 to 10 human demos, BC+RL with 10 to 1,000", "",
             "Commands: " + "; ".join(f"`{c}`" for c in data.get("commands", [])) + "  ",
             f"Machine: {data['machine']}. Each run: the default TrainConfig, the budget in its JSON row. WGE: draw 0 "
             "is the first k second-turk demos by name, other draws sample k with the draw's seed. BC+RL: the first "
             f"k successful demos of {', '.join(COLLECTIONS)} in that order (each sorted by name); a count with "
             "fewer usable demos says how many it used.", "", *table(data), "",
             f"![success against demos]({out.with_suffix('.png').name})"]
    if data.get("collections"):
        lines += ["", f"## The human demo collections (reward filter: >= {MIN_REWARD})", "", *collections_table(data)]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ main


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=tuple(METHODS), default="wge")
    parser.add_argument("--tasks", default=TASKS)
    parser.add_argument("--counts", default=None, help="default: 1,2,3,5,10 for wge, 10,100,1000 for bc_rl")
    parser.add_argument("--draws", type=int, default=3, help="wge's draws per count below 10 (else one draw)")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--test-episodes", type=int, default=500)
    parser.add_argument("--pages", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--count-collections", action="store_true",
                        help="count each collection's files, imports and successes per task; no training")
    parser.add_argument("--out", type=Path, default=RESULTS / "demo_efficiency.json")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "demo_efficiency", help="the run folders")
    args = parser.parse_args()
    args.counts = args.counts or DEFAULT_COUNTS[args.method]
    return args


def main() -> None:
    args = parse_args()
    data = json.loads(args.out.read_text()) if args.out.exists() else {"rows": {}}
    data.update(machine=f"{platform.machine()}, {os.cpu_count()} cores")
    command = "python benchmarks/demo_efficiency.py " + " ".join(sys.argv[1:])
    if args.count_collections:
        count_collections(data, args, command)
    else:
        run_rows(data, args, command)
    plot(data, args.out.with_suffix(".png"))
    text = markdown(data, args.out)
    write_results_markdown(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
