"""Training on real MiniWoB pages in real Chromium: WGE from scripted and from human demos, the baselines,
checkpoints and resume, the run's files, the CLI. Every run is short (seconds) but must reach real success."""

from __future__ import annotations

import io
import json
import logging
import os
import signal
from pathlib import Path

import pytest
import torch
from rich.console import Console

from tests.training_helpers import scripted_demos
from webagent.browser import AsyncBrowser
from webagent.core import Click
from webagent.policies.domnet import NETWORKS
from webagent.policies.neural_policy import NeuralPolicy
from webagent.tasks import EnvPool
from webagent.training.checkpoint import CheckpointError, load_checkpoint
from webagent.training.demo_source import TrainingDemosError, select_demos
from webagent.training.evaluate import wilson_interval
from webagent.training.progress import Progress
from webagent.training.wge import TrainConfig, train

SHARED = Path(os.environ.get("WEBAGENT_SHARED", Path(__file__).parents[1].parent / "shared"))
HUMAN_DEMOS = SHARED / "demos" / "miniwob" / "2017-10-16_second-turk"
FIXTURE_DEMOS = Path(__file__).parent / "fixtures" / "demos" / "login-user"
needs_shared = pytest.mark.skipif(not HUMAN_DEMOS.is_dir(), reason=f"no human demos at {HUMAN_DEMOS}")

# Short runs: 2 pages (the CI machine has 2 cores), validation on 20 seeds, early stop at 20/20.
QUICK = dict(pages=2, max_minutes=2.0, eval_every=10, eval_episodes=20, test_episodes=50)


@pytest.fixture(scope="module")
def enter_text_demos() -> list:
    demos = scripted_demos("enter-text", [101, 102])
    assert len(demos) == 2  # the scripted solver solves enter-text
    return demos


def test_wilson_interval_known_values() -> None:
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = wilson_interval(45, 50)
    assert low == pytest.approx(0.7864, abs=1e-3) and high == pytest.approx(0.9565, abs=1e-3)
    assert wilson_interval(50, 50)[1] == 1.0


@pytest.mark.browser
def test_wge_learns_enter_text_from_scripted_demos(tmp_path: Path, enter_text_demos: list) -> None:
    result = train(TrainConfig(task="miniwob:enter-text", **QUICK), enter_text_demos, tmp_path, show_progress=False)
    assert result.test is not None and result.test.episodes == 50
    assert result.test.success_rate >= 0.9, result.test
    assert result.counters.episodes > 0 and result.neural is not None

    records = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    kinds = [r["kind"] for r in records]
    assert kinds.count("step") == result.counters.step and "eval" in kinds and kinds[-1] == "test"
    assert any("replay_loss" in r for r in records)  # DOMnet learned from the replay buffer
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in ("checkpoint.pt", "best.pt", "policy.pt", "workflow_scores.json", "summary.json"):
        assert (tmp_path / name).is_file(), name


@pytest.mark.browser
def test_baseline_modes_run_in_the_same_loop(tmp_path: Path, enter_text_demos: list) -> None:
    only = train(TrainConfig(task="miniwob:enter-text", mode="workflow_only", **QUICK), enter_text_demos,
                 tmp_path / "pi_w", show_progress=False)
    assert only.neural is None and only.test is not None and only.test.success_rate >= 0.9, only.test

    # (with the wide width preset, so `--network wide` is exercised: the run trains and keeps those widths)
    bc = train(TrainConfig(task="miniwob:enter-text", mode="bc_rl", network=NETWORKS["wide"],
                           **{**QUICK, "test_episodes": 20}), enter_text_demos, tmp_path / "bc", show_progress=False)
    assert bc.neural is not None and bc.neural.model.config == NETWORKS["wide"]
    assert NeuralPolicy.load(tmp_path / "bc" / "policy.pt").model.config.hidden_dim == 128
    records = [json.loads(line) for line in (tmp_path / "bc" / "metrics.jsonl").read_text().splitlines()]
    bc_losses = [r["bc_loss"] for r in records if "bc_loss" in r]
    assert bc_losses and bc_losses[-1] < bc_losses[0]  # cloning the demos' actions
    assert bc.test is not None and bc.test.success_rate >= 0.9, bc.test


@pytest.mark.browser
def test_interrupted_run_resumes_from_its_checkpoint(tmp_path: Path, enter_text_demos: list) -> None:
    config = TrainConfig(task="miniwob:enter-text", pages=2, max_control_steps=8, checkpoint_every=2, eval_every=4,
                         eval_episodes=4, test_episodes=0, replay_every=2, replay_updates=2, buffer_min_group=1,
                         neural_explore_every=3, early_stop_success=2.0)  # never stops early

    def crash_at_step_5(record: dict) -> None:
        if record["kind"] == "step" and record["step"] == 5:
            raise RuntimeError("simulated crash")

    with pytest.raises(RuntimeError, match="simulated crash"):
        train(config, enter_text_demos, tmp_path / "resumed", show_progress=False, on_step=crash_at_step_5)
    saved = load_checkpoint(tmp_path / "resumed" / "checkpoint.pt")
    assert saved["counters"]["step"] == 4

    seen: list[dict] = []
    resumed = train(config, enter_text_demos, tmp_path / "resumed", resume=True, show_progress=False, on_step=seen.append)
    steps = [r["step"] for r in seen if r["kind"] == "step"]
    assert steps == [5, 6, 7, 8]  # continues from the saved step, not from zero
    assert seen[0]["episodes"] == saved["counters"]["episodes"] + config.pages
    logged = [json.loads(line)["step"] for line in (tmp_path / "resumed" / "metrics.jsonl").read_text().splitlines()
              if json.loads(line)["kind"] == "step"]
    assert logged == list(range(1, 9))  # the crashed run's step 5 was dropped, nothing is doubled

    # Same seed, no interruption: the same pi_w scores and the same network (the run is repeatable).
    straight = train(config, enter_text_demos, tmp_path / "straight", show_progress=False)
    assert straight.workflows.scores_json() == resumed.workflows.scores_json()
    for (name, a), b in zip(straight.neural.model.state_dict().items(), resumed.neural.model.state_dict().values()):
        assert torch.equal(a, b), name


def test_resume_without_a_checkpoint_refuses_and_changes_nothing(tmp_path: Path) -> None:
    """Resuming a folder with no checkpoint used to start over silently and delete its metrics.jsonl."""
    record = '{"kind": "step", "step": 1}\n'
    (tmp_path / "metrics.jsonl").write_text(record)
    demos = select_demos(FIXTURE_DEMOS).demos
    config = TrainConfig(task="miniwob:login-user", pages=1, max_control_steps=1, eval_episodes=1, test_episodes=0)
    with pytest.raises(CheckpointError, match=r"checkpoint.pt: no checkpoint to resume from .*nothing in .* was "
                                              r"changed"):
        train(config, demos, tmp_path, resume=True, show_progress=False)
    assert (tmp_path / "metrics.jsonl").read_text() == record and sorted(os.listdir(tmp_path)) == ["metrics.jsonl"]
    with pytest.raises(CheckpointError, match="no such folder"):
        train(config, demos, tmp_path / "absent", resume=True, show_progress=False)
    assert not (tmp_path / "absent").exists()


class _KillsTheBrowserOnce:
    """A policy whose first action kills the pool's Chromium (SIGKILL, as the OOM killer does), then clicks."""

    def __init__(self, browser: AsyncBrowser) -> None:
        self.browser, self.killed = browser, False

    def start(self, goal, rng):
        return self

    def act(self, obs):
        if not self.killed:
            self.killed = True
            os.kill(self.browser.pid, signal.SIGKILL)
        return Click(ref=next(e.ref for e in obs.elements if e.tag == "button"))


@pytest.mark.browser
def test_a_browser_restart_during_rollouts_is_reported(run, caplog: pytest.LogCaptureFixture) -> None:
    browser = run(AsyncBrowser.launch())  # its own: this test kills it
    pool = run(EnvPool.create("miniwob:click-button", n_pages=1, browser=browser))
    shown = io.StringIO()
    try:
        with Progress("wge miniwob:click-button", console=Console(file=shown, width=300)), \
                caplog.at_level(logging.WARNING, logger="webagent"):
            episodes = run(pool.run(_KillsTheBrowserOnce(browser), seeds=[3]))
    finally:
        run(pool.close())
        run(browser.close())
    assert [e.seed for e in episodes] == [3] and pool.reruns == 1  # re-run, and it finished
    [logged] = [r.getMessage() for r in caplog.records if r.name == "webagent.tasks.pool"]
    assert "miniwob:click-button: episode seed 3 failed (BrowserCrashedError" in logged, logged
    assert "re-running it on a new page" in logged and "(retry 1 of 2)" in logged
    assert logged in shown.getvalue().replace("\n", "")  # the training display shows it too


@needs_shared
def test_select_demos_imports_raw_recordings_and_keeps_successes() -> None:
    selection = select_demos(HUMAN_DEMOS / "login-user", limit=3, min_reward=1)
    assert len(selection.demos) == 3 and selection.task == "miniwob:login-user"
    assert all(d.reward >= 1 for d in selection.demos) and selection.files == sorted(selection.files)
    with pytest.raises(TrainingDemosError):
        select_demos(HUMAN_DEMOS / "login-user", limit=3, min_reward=5)


@needs_shared
@pytest.mark.browser
def test_cli_trains_login_user_from_raw_human_demos(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from webagent.cli.main import app

    runner = CliRunner()
    out = tmp_path / "run"
    trained = runner.invoke(app, ["train", "--demos", str(HUMAN_DEMOS / "login-user"), "--demos-limit", "3",
                                  "--minutes", "2", "--workers", "2", "--test-episodes", "50", "--out", str(out)])
    assert trained.exit_code == 0, trained.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["task"] == "miniwob:login-user" and summary["demos"] == 3
    assert summary["test"]["episodes"] == 50 and summary["test"]["success_rate"] >= 0.9, summary["test"]
    assert (out / "curve.png").is_file() and (out / "metrics.jsonl").is_file()

    evaluated = runner.invoke(app, ["eval", str(out), "--episodes", "20", "--workers", "2", "--json"])
    assert evaluated.exit_code == 0, evaluated.output
    result = json.loads(evaluated.output.strip().splitlines()[-1])
    assert result["episodes"] == 20 and result["success_rate"] >= 0.9
