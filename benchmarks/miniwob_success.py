"""MiniWoB++ success rates from 10 human demos: BC+RL vs pi_w only vs WGE (ours), beside the paper's numbers.

Per task: the first 10 files (sorted by name) of shared/demos/miniwob/2017-10-16_second-turk/<task> with
rawReward >= 1 (recorded in the results), one training run per mode of the same loop (webagent.training.wge) with
the same seed and budget, then success on --test-episodes fresh test-mode episodes (disjoint seeds) with a 95%
Wilson interval, training wall-clock and training episodes. Paper numbers: shared/reference/published-results.json.
Resumable: (task, mode) pairs already in the results file are skipped unless --force.

    python benchmarks/miniwob_success.py                                   # every task, 10 minutes per mode
    python benchmarks/miniwob_success.py --tasks login-user,click-button --minutes 1 --test-episodes 500

--suite runs the plain default command (`webagent train --demos DIR --demos-limit 10 --minutes 10
--test-episodes 500`, a subprocess as a user would run it) on every task with human demos in SUITE_COLLECTIONS
(the first collection holding the task gives its demos) into runs/suite/<task>, and writes
benchmarks/results/miniwob_suite.{json,md}: success with its interval, training time and episodes, when
validation first reached 0.95, the code version, and the paper's WGE, human and CC-Net beside it. Resumable: a task
already in the results (or whose run folder has a summary) is not rerun unless --force.

    python benchmarks/miniwob_success.py --suite
"""

from __future__ import annotations

import argparse
import fcntl
import functools
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from collections.abc import Callable
from typing import Any, get_args

import torch

from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_text
from webagent.policies.domnet import DOMNET_VERSION, NETWORKS
from webagent.policies.featurizer_config import FeaturizerConfig, UtteranceKeys
from webagent.training.demo_source import select_demos
from webagent.training.wge import TrainConfig, train
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from default_command import run_default
    from results_io import HUMAN_DEMOS as DEMO_DIR, MINIWOB_DEMOS, PUBLISHED, RESULTS, ROOT, SHARED, write_results_markdown
except ModuleNotFoundError:
    from benchmarks.default_command import run_default
    from benchmarks.results_io import (HUMAN_DEMOS as DEMO_DIR, MINIWOB_DEMOS, PUBLISHED, RESULTS, ROOT, SHARED,
                                       write_results_markdown)

EXTRA_TASKS = ["login-user", "enter-text", "click-button", "click-link", "click-dialog", "click-option", "choose-list",
               "click-tab", "focus-text", "enter-date", "enter-time", "choose-date-nodelay", "use-autocomplete-nodelay",
               "book-flight-nodelay", "email-inbox-forward-nl", "email-inbox-forward-nl-turk"]

# The human recordings the suite draws on, in order of preference (the paper's own collection first).
SUITE_COLLECTIONS = ("2017-10-16_second-turk", "2017-09-29_first-turk", "clean-demos")
SUITE_MINUTES = 10.0
SUITE_TEST_EPISODES = 500
MODES = {"bc_rl": "BC+RL", "workflow_only": "pi_w only", "wge": "WGE (ours)"}


@functools.cache
def published() -> dict[str, Any]:
    """shared/reference/published-results.json ({} when it is not there), read once."""
    return json.loads(PUBLISHED.read_text()) if PUBLISHED.exists() else {}


def paper_numbers() -> dict[str, dict[str, Any]]:
    return published().get("wge_paper", {})


def all_tasks() -> list[str]:
    """Every task of the paper's table that has demos here, then the extra list."""
    with_demos = [t for t in paper_numbers() if (DEMO_DIR / t).is_dir()]
    return list(dict.fromkeys(with_demos + EXTRA_TASKS))


def run_task(task: str, args: argparse.Namespace, runs_dir: Path, row: dict[str, Any] | None,
             save: Callable[[dict[str, Any], str], None]) -> dict[str, Any]:
    """Train and test each mode not yet in ``row`` (a task's earlier results), saving after every mode."""
    selection = select_demos(DEMO_DIR / task, limit=args.demos, min_reward=1.0)
    row = row or {"task": task, "modes": {}}
    row.update(demos=[Path(f).name for f in selection.files], skipped_files=selection.skipped)
    for mode in args.modes:
        if mode in row["modes"] and not args.force:
            print(f"  {task} {mode}: already measured, skipped (--force to re-run)")
            continue
        config = TrainConfig(task=f"miniwob:{task}", mode=mode, seed=args.seed, pages=args.pages,
                             max_minutes=args.minutes, test_episodes=args.test_episodes,
                             featurizer=FeaturizerConfig(goal_view="auto", utterance_keys=args.utterance_keys),
                             network=NETWORKS[args.network], word_dropout=args.word_dropout)
        started = time.perf_counter()
        result = train(config, selection.demos, runs_dir / task / mode, show_progress=not args.quiet)
        assert result.test is not None
        row["modes"][mode] = {
            "success": result.test.success_rate, "ci95": [result.test.ci_low, result.test.ci_high],
            "test_episodes": result.test.episodes, "mean_reward": result.test.mean_reward,
            "training_seconds": round(result.counters.seconds, 1), "training_episodes": result.counters.episodes,
            "best_validation": result.counters.best_validation, "wall_seconds": round(time.perf_counter() - started, 1),
            "budget_minutes": args.minutes, "domnet_version": DOMNET_VERSION, "command": args.command}
        if result.neural is not None:
            row["modes"][mode]["network"] = result.neural.model.config.model_dump()
            row["modes"][mode]["word_dropout"] = args.word_dropout
            row["modes"][mode]["utterance_keys"] = args.utterance_keys
        print(f"  {task} {mode}: {result.test}", flush=True)
        save(row, mode)
    return row


def cell(mode_result: dict[str, Any] | None) -> str:
    if mode_result is None:
        return "-"
    low, high = mode_result["ci95"]
    older = "" if mode_result.get("domnet_version", 1) >= DOMNET_VERSION else " †"
    if mode_result.get("utterance_keys", "none") == "shape":
        older += " ‡"
    return f"{mode_result['success']:.2f} [{low:.2f}, {high:.2f}]{older}"


def markdown(results: dict[str, Any]) -> str:
    paper = paper_numbers()
    lines = [
        "# MiniWoB++ success from 10 human demos (test-mode episodes, 95% Wilson interval)", "",
        f"Command: `{results['command']}`  ", f"Machine: {results['machine']}", "",
        "| task | demos | BC+RL | pi_w only | WGE (ours) | WGE / BC+RL | WGE train s / episodes (budget) | paper BC+RL | "
        "paper pi_w | paper WGE |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for task, row in results["tasks"].items():
        modes = row["modes"]
        wge, bc = modes.get("wge"), modes.get("bc_rl")
        ratio = f"{wge['success'] / bc['success']:.2f}" if wge and bc and bc["success"] > 0 else "-"
        spent = (f"{wge['training_seconds']:.0f} / {wge['training_episodes']} ({wge.get('budget_minutes', '?')} min)"
                 if wge else "-")
        ref = paper.get(task, {})
        lines.append(f"| {task} | {len(row['demos'])} | {cell(bc)} | {cell(modes.get('workflow_only'))} | {cell(wge)} | "
                     f"{ratio} | {spent} | {ref.get('bc_rl', '-')} | {ref.get('pi_w_only', '-')} | {ref.get('wge', '-')} |")
    table = "\n".join(lines)
    if " †" in table:  # footnotes only for marks the table uses
        lines += ["", f"† measured with an earlier version (the row's `domnet_version`: 1 scatter-max tree pooling; 2 "
                  f"run-mean pooling, hidden 128, three goal-match channels). The current one is version {DOMNET_VERSION} "
                  "(webagent/policies/domnet.py): goal matching by id/class names and WordNet synonyms, hidden 64, and "
                  "in the same change workflow induction gained Class(Field(...)), which changes pi_w too."]
    if " ‡" in table:
        lines += ["", "‡ trained with `--utterance-keys shape` (utterance tokens keyed by word shape; the default is none)."]
    return "\n".join(lines) + "\n"


def suite_tasks() -> dict[str, Path]:
    """Every task with human demos in SUITE_COLLECTIONS, sorted, each with the folder of the first collection that
    holds it."""
    found: dict[str, Path] = {}
    for collection in SUITE_COLLECTIONS:
        for folder in sorted((MINIWOB_DEMOS / collection).glob("*")):
            if folder.is_dir():
                found.setdefault(folder.name, folder)
    return dict(sorted(found.items()))


def code_version() -> str:
    """The commit the suite runs (with "+changes" when webagent/ differs from it): the issue asks for every row from
    one version, so each row says which it came from."""
    if shutil.which("git") is None:
        return "unknown"
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "webagent"], cwd=ROOT, capture_output=True,
                           text=True).stdout
    return (head.strip() or "unknown") + ("+changes" if dirty.strip() else "")


def reference(task: str) -> dict[str, tuple[float, str]]:
    """The published numbers beside a task: the paper's WGE, human and CC-Net. A -nodelay task (MiniWoB++'s variant
    without the animation delay) is compared with its delayed original, marked "*"; flight.Alaska-auto's paper number
    is an average reward, marked "r"."""
    numbers = published()
    found: dict[str, tuple[float, str]] = {}
    for name, mark in ((task, ""), (task.removesuffix("-nodelay"), "*")):
        for column, table in (("human", "human"), ("ccnet", "ccnet_bc_rl")):
            if column not in found and name in numbers.get(table, {}):
                found[column] = (numbers[table][name], mark)
        if "wge" not in found and "wge" in numbers.get("wge_paper", {}).get(name, {}):
            found["wge"] = (numbers["wge_paper"][name]["wge"], mark)
    for label, alaska in numbers.get("wge_paper_alaska", {}).items():
        if label.split(" ")[0] == task:
            found["wge"] = (alaska["wge"], "r")
    return found


def suite_markdown(results: dict[str, Any]) -> str:
    rows = results["tasks"]
    refs = {task: reference(task) for task in rows}
    scored = [row["success"] for row in rows.values() if "success" in row]
    below = [task for task, row in rows.items() if "success" in row and "wge" in refs[task]
             and refs[task]["wge"][1] != "r" and row["success"] < refs[task]["wge"][0]]
    versions = sorted({row.get("code_version", "?") for row in rows.values()})
    lines = [f"# The MiniWoB++ suite with the plain default command ({len(rows)} of {len(suite_tasks())} tasks with "
             "human demos)", "",
             f"Command: `{results['command']}`; each row's own `webagent train` command is in the JSON.  ",
             f"Machine: {results['machine']}. Code version of the rows: {', '.join(versions)}.", ""]
    if scored:
        lines += [f"**Mean {statistics.mean(scored):.3f}, median {statistics.median(scored):.3f}; "
                  f"{sum(s >= 0.95 for s in scored)} of {len(scored)} tasks at 0.95 or more; "
                  f"{len(below)} below the paper's WGE{' (' + ', '.join(below) + ')' if below else ''}.**", ""]
    lines += ["| task | demos from | success [95% interval] | mean reward | training min | episodes | "
              "first 0.95 validation (min / episodes) | step limit | goal view | code | paper WGE | human | CC-Net |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for task, row in rows.items():
        ref = {k: f"{v:.2f}{mark}" for k, (v, mark) in refs[task].items()}
        if "error" in row:
            reason = " ".join(row["error"].split())[-160:].replace("|", "/")
            lines.append(f"| {task} | {row['collection']} | failed: {reason} | | | | | | | "
                         f"{row.get('code_version', '?')} | {ref.get('wge', '-')} | {ref.get('human', '-')} | {ref.get('ccnet', '-')} |")
            continue
        first = row.get("first_095")
        reached = f"{first['seconds'] / 60:.1f} / {first['episodes']}" if first else "never"
        lines.append(
            f"| {task} | {row['collection']} | {row['success']:.3f} [{row['ci95'][0]:.3f}, {row['ci95'][1]:.3f}] | "
            f"{row['mean_reward']:.2f} | {row['training_seconds'] / 60:.1f} | {row['training_episodes']} | {reached} | "
            f"{row['step_limit']} | {row['goal_view']} | {row.get('code_version', '?')} | {ref.get('wge', '-')} | "
            f"{ref.get('human', '-')} | "
            f"{ref.get('ccnet', '-')} |")
    lines += ["", "\\* the published number is for the task's delayed original (the -nodelay variant skips the "
              "animation delay). r: an average reward, not a success rate (compare the mean reward column)."]
    return "\n".join(lines) + "\n"


def run_suite(args: argparse.Namespace) -> int:
    """The default command on every task with human demos, one task at a time, saved after each."""
    path = args.results
    results: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {"tasks": {}}
    results.update(command="python benchmarks/miniwob_success.py --suite",
                   machine=f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, "
                           f"torch {torch.__version__}")
    tasks = suite_tasks()
    chosen = args.tasks.split(",") if args.tasks else list(tasks)
    for task in chosen:
        if task not in tasks:
            print(f"{task}: no human demos in {', '.join(SUITE_COLLECTIONS)}, skipped", file=sys.stderr)
            continue
        if task in results["tasks"] and not args.force:
            print(f"  {task}: already measured, skipped (--force to re-run)")
            continue
        out = args.runs_dir / task
        if args.force and out.exists():
            shutil.rmtree(out)
        print(f"{task} ...", flush=True)
        version = code_version()
        row = run_default(tasks[task], args.minutes, out, args.test_episodes)
        row.update(collection=tasks[task].parent.name, code_version=version)
        results["tasks"][task] = row
        results["tasks"] = dict(sorted(results["tasks"].items()))
        atomic_write_text(path, json.dumps(results, indent=2))
        write_results_markdown(path.with_suffix(".md"), suite_markdown(results))
        print(f"  {task}: {row.get('success', row.get('error'))}", flush=True)
    print(suite_markdown(results))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", action="store_true",
                        help="the default command on every task with human demos (see above); --runs-dir and "
                             "--results then default to the suite's")
    parser.add_argument("--tasks", help="comma-separated task names (default: the full list)")
    parser.add_argument("--modes", default="bc_rl,workflow_only,wge")
    parser.add_argument("--minutes", type=float, default=SUITE_MINUTES, help="training budget per task and mode")
    parser.add_argument("--test-episodes", type=int, default=SUITE_TEST_EPISODES)
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--pages", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--network", choices=sorted(NETWORKS), default="narrow", help="DOMnet's width preset")
    parser.add_argument("--utterance-keys", choices=get_args(UtteranceKeys), default="none",
                        help="FeaturizerConfig.utterance_keys (language-goal tasks): key utterance tokens by word shape")
    parser.add_argument("--word-dropout", type=float, default=TrainConfig.model_fields["word_dropout"].default,
                        help="TrainConfig.word_dropout: hide utterance words in DOMnet updates")
    parser.add_argument("--runs-dir", type=Path, default=Path(tempfile.gettempdir()) / "webagent-miniwob-success")
    parser.add_argument("--results", type=Path, default=RESULTS / "miniwob_success.json")
    parser.add_argument("--force", action="store_true", help="re-run (task, mode) pairs already in the results file")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args()
    if args.suite:
        if args.runs_dir == parser.get_default("runs_dir"):
            args.runs_dir = ROOT / "runs" / "suite"
        if args.results == parser.get_default("results"):
            args.results = RESULTS / "miniwob_suite.json"
        return run_suite(args)
    args.modes = [m for m in args.modes.split(",") if m]
    if not DEMO_DIR.is_dir():
        print(f"no demos at {DEMO_DIR} (set WEBAGENT_SHARED)", file=sys.stderr)
        return 2
    tasks = args.tasks.split(",") if args.tasks else all_tasks()
    results: dict[str, Any] = json.loads(args.results.read_text()) if args.results.exists() else {"tasks": {}}
    args.command = "python " + " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]])
    results.update(
        command="python benchmarks/miniwob_success.py --tasks TASKS --modes MODES --minutes M --test-episodes 500 "
                "(rows come from several invocations; each row of the JSON records its own command and budget)",
        machine=f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, torch {torch.__version__}",
        settings={"minutes_per_mode": args.minutes, "test_episodes": args.test_episodes, "pages": args.pages,
                  "seed": args.seed, "demo_source": str(DEMO_DIR.relative_to(SHARED)), "demos_per_task": args.demos})
    def save(row: dict[str, Any], mode: str) -> None:
        """After every mode, so an interrupted benchmark resumes where it stopped. Re-reads the file under a lock
        and writes only the mode just measured into it: several invocations (different tasks or modes) can run
        at once, and none puts back another's older result for a mode it did not measure."""
        with open(args.results.with_suffix(".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            on_disk = json.loads(args.results.read_text()) if args.results.exists() else {"tasks": {}}
            measured = on_disk["tasks"].get(row["task"], {}).get("modes", {})
            row["modes"] = {**measured, mode: row["modes"][mode]}
            results["tasks"] = {**on_disk["tasks"], row["task"]: row}
            atomic_write_text(args.results, json.dumps(results, indent=2))
            write_results_markdown(args.results.with_suffix(".md"), markdown(results))

    for task in tasks:
        if not (DEMO_DIR / task).is_dir():
            print(f"{task}: no demos in {DEMO_DIR}, skipped", file=sys.stderr)
            continue
        print(f"{task} ...", flush=True)
        try:
            run_task(task, args, args.runs_dir, results["tasks"].get(task), save)
        except WebAgentError as error:
            print(f"{task}: FAILED {error}", file=sys.stderr)
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
