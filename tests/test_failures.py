"""``webagent eval --failures DIR``: every failed test episode is kept with what a user needs to see why (goal,
actions, targets, reward or stop reason, screenshots and the step log of a runtime run, the whole episode of a
network's), and one line says where the failures cluster."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import pytest

from webagent.core.failures import FailedEpisode, where_failures_cluster

REPO = Path(__file__).resolve().parents[1]


def _failed(seed: int, actions: tuple[str, ...], targets: tuple[str, ...], reason: str) -> FailedEpisode:
    return FailedEpisode(seed=seed, goal="Delete 'x'", actions=actions, targets=targets, reward=-1.0, reason=reason)


def test_the_summary_names_the_commonest_end() -> None:
    failures = [_failed(1, ("Hover(ref=3)", "Click(ref=9)"), ("<li> 'x'", "<button> ''"), "step_limit: 10 steps"),
                _failed(2, ("Hover(ref=3)", "Click(ref=7)"), ("<li> 'x'", "<button> ''"), "step_limit: 10 steps"),
                _failed(3, ("Click(ref=4)",), ("<input> 'x'",), "policy_done: p(stop) 0.9")]
    line = where_failures_cluster(failures, 10)
    assert line.startswith("3 of 10 failed; most end after 2 actions (2 of 3)")
    assert "the last one Click (3 of 3) on <button> '' (2 of 3)" in line and "ended by step_limit (2 of 3)" in line
    assert where_failures_cluster([], 10) == "no failures in 10 episodes"


def _eval(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "webagent.cli.main", "eval", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=600)


@pytest.mark.browser
def test_an_exported_policys_failed_runs_are_kept_with_screenshots(tmp_path: Path) -> None:
    """The shipped webmail policy with one step per run cannot forward a message: every run fails at the limit."""
    out = tmp_path / "failures"
    done = _eval("policies/webmail.json", "--task", "site:examples/webmail/task.json", "--episodes", "3",
                 "--workers", "1", "--max-steps", "1", "--failures", str(out))
    assert done.returncode == 0, done.stderr
    assert "0/3" in done.stdout and "failures: 3 of 3 failed; most end after 1 actions (3 of 3)" in done.stdout
    folders = sorted(out.iterdir())
    assert [f.name for f in folders] == [f"seed-{s}" for s in range(2_000_000, 2_000_003)]
    for folder in folders:
        record = FailedEpisode.model_validate_json((folder / "failure.json").read_text())
        assert record.goal and len(record.actions) == 1 and record.targets[0].startswith("<")
        assert record.reason.startswith("step_limit")
        assert (folder / "step-000.png").stat().st_size > 0 and (folder / "run.jsonl").read_text().strip()
    again = _eval("policies/webmail.json", "--task", "site:examples/webmail/task.json", "--episodes", "1",
                  "--failures", str(out))
    said = " ".join((again.stdout + again.stderr).replace("│", " ").split())  # rich boxes and wraps its errors
    assert again.returncode != 0 and "not empty" in said
    assert sorted(out.iterdir()) == folders  # nothing overwritten


@pytest.mark.browser
def test_a_networks_failed_episodes_are_kept_whole(tmp_path: Path) -> None:
    import torch

    from webagent.policies.neural_policy import NeuralPolicy
    from webagent.training.evaluate import evaluate

    torch.manual_seed(0)
    result = evaluate(NeuralPolicy(greedy=True), "miniwob:click-checkboxes", episodes=4, pages=2, max_steps=2,
                      failures=tmp_path)
    folders = sorted(tmp_path.iterdir())
    assert len(folders) == result.episodes - result.successes > 0
    for folder in folders:
        record = FailedEpisode.model_validate_json((folder / "failure.json").read_text())
        episode = json.loads(gzip.decompress((folder / "episode.json.gz").read_bytes()))
        assert record.seed == episode["seed"] and len(record.actions) == len(episode["steps"]) <= 2
        assert record.reward == episode["reward"] <= 0
