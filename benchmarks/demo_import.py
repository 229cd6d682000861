"""Import every raw MiniWoB++ recording in the shared demo collections and check the result.

For each task: files, imported, successful (rawReward >= 1), mean steps, unresolved steps, and the
consistency check on successful demos:
  * each Type's text equals the input's value in the next snapshot (next step's state or the final one);
  * each Click's target exists in the state it is taken from and is a leaf.
A demo passes when all its Click/Type steps pass.

Reproduce: python benchmarks/demo_import.py [--shared DIR]   (writes benchmarks/results/demo_import.{json,md})
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

from webagent.core import Click, Type
from webagent.demos.format import Demo, Unresolved
from webagent.demos.io import demo_files
from webagent.demos.miniwob_import import import_miniwob_file
from webagent.demos.errors import DemoLoadError
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

COLLECTIONS = ("2017-10-16_second-turk", "clean-demos")
RESULTS = Path(__file__).parent / "results"


def shared_dir() -> Path:
    return Path(os.environ.get("WEBAGENT_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))


def check_demo(demo: Demo) -> list[str]:
    """The reasons this demo's actions disagree with its own snapshots (empty list: it passes)."""
    states = demo.states()
    problems = []
    for i, step in enumerate(demo.steps):
        action = step.action
        if isinstance(action, Click):
            target = step.observation.element(action.ref)
            if target is None:
                problems.append(f"step {i}: click target {action.ref} not in its state")
            elif not target.is_leaf or target.is_text:
                problems.append(f"step {i}: click target {action.ref} <{target.tag}> is not a leaf")
        elif isinstance(action, Type):
            if i + 1 >= len(states):
                problems.append(f"step {i}: no snapshot after the Type")
                continue
            after = states[i + 1].element(action.ref)
            if after is None or after.value != action.text:
                problems.append(
                    f"step {i}: typed {action.text!r} but the input then holds {after.value if after else None!r}"
                )
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--shared", type=Path, default=shared_dir())
    args = parser.parse_args()
    root = args.shared / "demos" / "miniwob"
    if not root.is_dir():
        print(f"shared demos not found at {root}; nothing to measure", file=sys.stderr)
        return 1

    rows: dict[tuple[str, str], dict] = defaultdict(
        lambda: {"files": 0, "imported": 0, "successful": 0, "steps": [], "unresolved": 0,
                 "checked": 0, "passed": 0, "actions_checked": 0, "actions_passed": 0}
    )
    errors: list[str] = []
    failures: list[str] = []
    start = time.perf_counter()
    for collection in COLLECTIONS:
        for path in demo_files(root / collection):
            row = rows[(collection, path.parent.name)]
            row["files"] += 1
            try:
                demo = import_miniwob_file(path)
            except DemoLoadError as e:
                errors.append(str(e))
                continue
            row["imported"] += 1
            row["steps"].append(len(demo.steps))
            row["unresolved"] += sum(isinstance(s.action, Unresolved) for s in demo.steps)
            if demo.reward is None or demo.reward < 1:
                continue
            row["successful"] += 1
            problems = check_demo(demo)
            resolved = sum(isinstance(s.action, (Click, Type)) for s in demo.steps)
            row["checked"] += 1
            row["passed"] += not problems
            row["actions_checked"] += resolved
            row["actions_passed"] += resolved - len(problems)
            failures += [f"{path.relative_to(root)}: {p}" for p in problems]
    seconds = time.perf_counter() - start

    table = []
    for (collection, task), r in sorted(rows.items()):
        table.append({
            "collection": collection, "task": task, "files": r["files"], "imported": r["imported"],
            "successful": r["successful"],
            "mean_steps": round(statistics.mean(r["steps"]), 2) if r["steps"] else 0.0,
            "unresolved_steps": r["unresolved"], "check_passed": r["passed"], "check_total": r["checked"],
            "actions_passed": r["actions_passed"], "actions_checked": r["actions_checked"],
        })
    totals = {k: sum(t[k] for t in table) for k in
              ("files", "imported", "successful", "unresolved_steps", "check_passed", "check_total",
               "actions_passed", "actions_checked")}
    totals["demo_pass_fraction"] = totals["check_passed"] / max(totals["check_total"], 1)
    totals["action_pass_fraction"] = totals["actions_passed"] / max(totals["actions_checked"], 1)
    totals["seconds"] = round(seconds, 2)
    totals["ms_per_file"] = round(1000 * seconds / max(totals["files"], 1), 2)

    result = {
        "command": "python benchmarks/demo_import.py",
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count()},
        "source": str(root), "collections": COLLECTIONS, "totals": totals, "tasks": table,
        "load_errors": errors, "check_failures": failures,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "demo_import.json").write_text(json.dumps(result, indent=2) + "\n")

    header = "| collection | task | files | imported | rawReward>=1 | mean steps | unresolved steps | demos passing check | actions passing |"
    lines = [header, "|" + "---|" * 9]
    for t in table:
        lines.append(f"| {t['collection']} | {t['task']} | {t['files']} | {t['imported']} | {t['successful']} | "
                     f"{t['mean_steps']} | {t['unresolved_steps']} | {t['check_passed']}/{t['check_total']} | "
                     f"{t['actions_passed']}/{t['actions_checked']} |")
    lines.append(f"| **all** | | {totals['files']} | {totals['imported']} | {totals['successful']} | | "
                 f"{totals['unresolved_steps']} | {totals['check_passed']}/{totals['check_total']} | "
                 f"{totals['actions_passed']}/{totals['actions_checked']} |")
    summary = (f"\nDemos passing: {totals['demo_pass_fraction']:.4f}; actions passing: "
               f"{totals['action_pass_fraction']:.4f}; {totals['ms_per_file']} ms/file; load errors: {len(errors)}\n")
    md = "# Demo import (MiniWoB++ raw recordings)\n\n`" + result["command"] + "` on " + \
         f"{result['machine']['platform']}, {result['machine']['cpus']} CPUs\n\n" + "\n".join(lines) + "\n" + summary
    if failures:
        md += "\nCheck failures:\n\n" + "\n".join(f"- {f}" for f in failures) + "\n"
    if errors:
        md += "\nLoad errors:\n\n" + "\n".join(f"- {e}" for e in errors) + "\n"
    write_results_markdown(RESULTS / "demo_import.md", md)
    print("\n".join(lines) + summary)
    for f in failures[:40]:
        print("FAIL", f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
