"""Same seeds, same episodes: does a change to the training code leave what training does unchanged?

Runs the same short trainings (every mode, on MiniWoB++ tasks with human demos) with this working tree and with
another revision of the repository (checked out into a temporary git worktree), and compares, per run, every
metrics record but its timings, the final network's weights and pi_w's scores. A refactor must give identical
runs; a change of method must say which setting turns it off (``--set``) and give identical runs with it off.

    python benchmarks/same_episodes.py --base e4754cb --set stop_negatives=false

Needs ``../shared/demos/miniwob/2017-10-16_second-turk`` (or $WEBAGENT_SHARED).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DEMOS = Path(os.environ.get("WEBAGENT_SHARED", ROOT.parent / "shared")) / "demos" / "miniwob" / "2017-10-16_second-turk"
# (task, mode, episode step limit): the limit is given, so both trees run the same episodes whatever their default.
RUNS = [("click-checkboxes", "wge", 7), ("login-user", "wge", 10), ("enter-text", "bc_rl", 10),
        ("click-button-sequence", "workflow_only", 10)]
# Short, but long enough that every part of each mode's step runs (DOMnet's rollouts, replay, evaluations,
# checkpoints, the bc -> rl switch), and never stopped early by a perfect validation.
SETTINGS = dict(pages=2, max_episodes=30, eval_every=4, eval_episodes=4, test_episodes=6, replay_every=2,
                neural_explore_every=3, buffer_min_group=1, checkpoint_every=5, bc_patience=1, early_stop_success=1.01)
TIMINGS = ("seconds", "step_seconds", "episodes_per_second")

# Run inside the tree under test (its own webagent on sys.path): the trainings, reduced to what must not change.
CHILD = r"""
import hashlib, json, sys
from pathlib import Path
from webagent.training.demo_source import select_demos
from webagent.training.wge import TrainConfig, train

runs, settings, demos_dir, out = json.loads(sys.argv[1]), json.loads(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4])
report = {}
for task, mode, max_steps in runs:
    folder = out / f"{task}-{mode}"
    result = train(TrainConfig(task=f"miniwob:{task}", mode=mode, max_steps=max_steps, **settings),
                   select_demos(demos_dir / task, limit=5).demos, folder, show_progress=False)
    weights = hashlib.sha256()
    for name, value in sorted((result.neural.model.state_dict() if result.neural else {}).items()):
        weights.update(name.encode()); weights.update(value.numpy().tobytes())
    report[f"{task}-{mode}"] = {
        "records": [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()],
        "weights": weights.hexdigest() if result.neural else None,
        "workflow_scores": json.loads((folder / "workflow_scores.json").read_text()),
    }
print(json.dumps(report))
"""


def run_tree(tree: Path, settings: dict, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(RUNS), json.dumps(settings), str(DEMOS), str(out)],
                          cwd=tree, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"training in {tree} failed:\n{done.stderr[-3000:]}")
    report = json.loads(done.stdout.strip().splitlines()[-1])
    for run in report.values():
        for record in run["records"]:
            for key in TIMINGS:
                record.pop(key, None)
    return report


def first_difference(a: list[dict], b: list[dict]) -> str:
    if len(a) != len(b):
        return f"{len(a)} vs {len(b)} records"
    for x, y in zip(a, b):
        if x != y:
            keys = sorted(k for k in set(x) | set(y) if x.get(k) != y.get(k))
            return f"record {x.get('kind')} at step {x.get('step')}: " + ", ".join(f"{k} {x.get(k)} vs {y.get(k)}"
                                                                             for k in keys)
    return ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the revision to compare with (a commit, tag or branch)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a TrainConfig setting for this tree only (JSON value), e.g. a new method turned off")
    parser.add_argument("--out", type=Path, default=RESULTS / "same_episodes.json")
    args = parser.parse_args()
    if not DEMOS.is_dir():
        raise SystemExit(f"{DEMOS} not found: the human demos are needed")
    overrides = {}
    for item in args.set:
        name, _, value = item.partition("=")
        overrides[name] = json.loads(value)
    commit = subprocess.run(["git", "rev-parse", "--short", args.base], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as scratch:
        base_tree = Path(scratch) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base_tree), commit], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            base = run_tree(base_tree, SETTINGS, Path(scratch) / "base-runs")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT, check=False)
        here = run_tree(ROOT, {**SETTINGS, **overrides}, Path(scratch) / "here-runs")
    rows = []
    for name in base:
        a, b = base[name], here[name]
        rows.append({"run": name, "records": len(a["records"]), "same_records": a["records"] == b["records"],
                     "same_weights": a["weights"] == b["weights"],
                     "same_workflow_scores": a["workflow_scores"] == b["workflow_scores"],
                     "first_difference": first_difference(a["records"], b["records"])})
    identical = all(r["same_records"] and r["same_weights"] and r["same_workflow_scores"] for r in rows)
    data = {"base": commit, "here_settings": overrides, "settings": SETTINGS, "identical": identical, "runs": rows,
            "command": "python benchmarks/same_episodes.py " + " ".join(sys.argv[1:]),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    args.out.write_text(json.dumps(data, indent=1))
    lines = [f"# Same seeds, same episodes: this tree against {commit}", "",
             f"Command: `{data['command']}`  ", f"Machine: {data['machine']}. Settings of every run: `{SETTINGS}`; "
             f"this tree also `{overrides or 'nothing else'}`.", "",
             "| run (task-mode) | metrics records | records identical | weights identical | pi_w scores identical |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['run']} | {r['records']} | {r['same_records']} | {r['same_weights']} | {r['same_workflow_scores']} |"
              for r in rows]
    lines += ["", "Identical on every run." if identical else "Differences: " + "; ".join(
        f"{r['run']}: {r['first_difference'] or 'weights or scores'}" for r in rows if r["first_difference"]
        or not (r["same_weights"] and r["same_workflow_scores"]))]
    text = "\n".join(lines) + "\n"
    args.out.with_suffix(".md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
