"""Rollouts on Ray workers: a local Ray instance (2 CPUs), real Chromium in every worker, real MiniWoB pages.

Training through Ray must reach the in-process result, a worker killed mid-run must cost nothing but time
(its episodes are re-run elsewhere and the run completes), and a Ray episode must be the in-process episode of
the same seed (per-episode random generators), traces included. Skipped when Ray is not installed."""

from __future__ import annotations

import asyncio
import json
import os
from pathlib import Path

import pytest
import torch

ray = pytest.importorskip("ray")

from tests.training_helpers import scripted_demos  # noqa: E402
from webagent.policies.neural_policy import NeuralPolicy  # noqa: E402
from webagent.training.checkpoint import load_checkpoint  # noqa: E402
from webagent.training.ray_backend import PolicyCache, RayBackend, RayBackendConfig, RayBackendError, \
    SnapshotMaker  # noqa: E402
from webagent.training.rollouts import EnvPoolBackend  # noqa: E402
from webagent.training.wge import TrainConfig, train  # noqa: E402
from webagent.workflows.induction import induce_lattice  # noqa: E402
from webagent.workflows.policy import WorkflowPolicy, WorkflowTrace  # noqa: E402

TASK = "miniwob:enter-text"
STEP_LIMIT = 10


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (starting Ray costs seconds); backends reuse it and leave it up."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def enter_text_demos() -> list:
    demos = scripted_demos("enter-text", [101, 102])
    assert len(demos) == 2
    return demos


def test_weights_travel_only_when_they_change() -> None:
    """The driver puts a network into the store once per version; a worker fetches once per version."""
    stored: list[object] = []

    def put(value: object) -> object:
        stored.append(value)
        return value

    async def fetch(reference: object) -> object:
        return reference

    maker, cache = SnapshotMaker(put), PolicyCache()
    policy = NeuralPolicy()
    first, again = maker.snapshot(policy), maker.snapshot(policy)
    assert first.key == again.key and len(stored) == 1
    rebuilt = asyncio.run(cache.policy(again, fetch))
    asyncio.run(cache.policy(again, fetch))
    assert cache.fetches == 1
    for a, b in zip(policy.model.state_dict().values(), rebuilt.model.state_dict().values()):
        assert torch.equal(a, b)

    with torch.no_grad():
        next(policy.model.parameters()).add_(0.5)  # a gradient step, in effect
    changed = maker.snapshot(policy)
    assert changed.key != first.key and len(stored) == 2
    rebuilt = asyncio.run(cache.policy(changed, fetch))
    assert cache.fetches == 2
    assert torch.equal(next(rebuilt.model.parameters()), next(policy.model.parameters()))
    greedy = NeuralPolicy(policy.featurizer.config, policy.model.config, greedy=True, model=policy.model)
    assert maker.snapshot(greedy).key == changed.key and asyncio.run(cache.policy(maker.snapshot(greedy), fetch)).greedy


@pytest.mark.browser
def test_backend_refuses_more_workers_than_the_cluster_has_cpus(local_ray) -> None:
    with pytest.raises(RayBackendError, match="need 3 CPUs"):
        RayBackend.start(TASK, STEP_LIMIT, 0, RayBackendConfig(workers=3))


@pytest.mark.browser
def test_worker_killed_mid_episode_is_replaced_and_its_episodes_rerun(local_ray, enter_text_demos) -> None:
    workflows = WorkflowPolicy([induce_lattice(d) for d in enter_text_demos])
    seeds = list(range(50, 58))

    async def in_process() -> tuple[list, list]:
        backend = await EnvPoolBackend.create(TASK, 2, STEP_LIMIT, run_seed=0)
        try:
            episodes = await backend.run(workflows, seeds, "train")
            return episodes, [e.trace for e in episodes]
        finally:
            await backend.close()

    async def on_ray() -> tuple[list, list, RayBackend, int | None]:
        backend = RayBackend.start(TASK, STEP_LIMIT, 0, RayBackendConfig(workers=2))
        try:
            victim = backend.workers[0]
            browser_pid = (await backend.info())[0]["browser_pid"]
            running = asyncio.ensure_future(backend.run(workflows, seeds, "train"))
            # Kill the worker once it has an episode in flight (it reports episodes as they start).
            while (await asyncio.wrap_future(victim.info.remote().future()))["episodes_started"] < 1:
                pass
            ray.kill(victim, no_restart=True)
            episodes = await running
            traces = [e.trace for e in episodes]  # played in the workers, returned with the episodes
            again = await backend.run(workflows, seeds[:2], "train")  # the replacement keeps working
            assert [e.seed for e in again] == seeds[:2]
            assert all(info["policy_fetches"] == 1 for info in await backend.info())  # lattices sent once
            return episodes, traces, backend, browser_pid
        finally:
            await backend.close()

    local_episodes, local_traces = asyncio.run(in_process())
    episodes, traces, backend, browser_pid = asyncio.run(on_ray())
    assert backend.replacements == 1 and backend.rerun_chunks >= 1
    assert [e.seed for e in episodes] == seeds
    assert all(isinstance(t, WorkflowTrace) for t in traces)
    # Same seed, same episode, wherever it ran (and whether it was re-run after the kill).
    assert [e.actions for e in episodes] == [e.actions for e in local_episodes]
    assert [e.reward for e in episodes] == [e.reward for e in local_episodes]
    assert [(t.demo, [s.chosen for s in t.steps]) for t in traces] == \
           [(t.demo, [s.chosen for s in t.steps]) for t in local_traces]
    assert browser_pid is not None and not _pid_alive_after(browser_pid, seconds=20), \
        "the killed worker's Chromium outlived it"


def _pid_alive_after(pid: int, seconds: float) -> bool:
    """Whether ``pid`` still exists (and is not a zombie) ``seconds`` from now, checking as it goes."""
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][0]
        except FileNotFoundError:
            return False
        if state == "Z":
            return False
        os.sched_yield()
    return True


@pytest.mark.browser
def test_wge_trains_through_ray_workers_despite_a_killed_worker(tmp_path: Path, local_ray,
                                                                enter_text_demos) -> None:
    config = TrainConfig(task=TASK, pages=2, max_minutes=2.0, eval_every=10, eval_episodes=20, test_episodes=50,
                         max_steps=10)
    backend = RayBackend.start(TASK, config.max_steps, config.seed, RayBackendConfig(workers=2))

    def kill_a_worker_at_step_3(record: dict) -> None:
        if record["kind"] == "step" and record["step"] == 3:
            ray.kill(backend.workers[0], no_restart=True)

    result = train(config, enter_text_demos, tmp_path, show_progress=False, backend=backend,
                   on_step=kill_a_worker_at_step_3)
    assert backend.replacements == 1 and not backend.workers  # replaced, then closed with the run
    assert result.test is not None and result.test.episodes == 50
    assert result.test.success_rate >= 0.9, result.test  # what the in-process backend reaches (test_training.py)
    assert result.counters.step >= 3
    saved = load_checkpoint(tmp_path / "checkpoint.pt")  # the driver checkpoints exactly as in-process
    assert saved["counters"]["step"] == result.counters.step
    assert saved["counters"]["episodes"] == result.counters.episodes
    for name in ("best.pt", "policy.pt", "workflow_scores.json", "summary.json", "metrics.jsonl"):
        assert (tmp_path / name).is_file(), name


@pytest.mark.browser
def test_cli_trains_and_evaluates_on_ray(tmp_path: Path, local_ray, enter_text_demos) -> None:
    """``--backend ray`` end to end; the Ray evaluation equals the in-process one on the same seeds."""
    from typer.testing import CliRunner

    from webagent.cli.main import app
    from webagent.demos.io import save_demo
    from webagent.training.evaluate import evaluate

    for k, demo in enumerate(enter_text_demos):
        save_demo(demo, tmp_path / "demos" / f"demo{k}.json")
    out, runner = tmp_path / "run", CliRunner()
    trained = runner.invoke(app, ["train", "--demos", str(tmp_path / "demos"), "--backend", "ray", "--workers", "2",
                                  "--episodes", "10", "--test-episodes", "10", "--out", str(out)])
    assert trained.exit_code == 0, trained.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["pages"] == 2 and summary["counters"]["episodes"] == 10
    assert summary["test"]["episodes"] == 10 and (out / "checkpoint.pt").is_file()

    evaluated = runner.invoke(app, ["eval", str(out), "--backend", "ray", "--workers", "2", "--episodes", "12",
                                    "--json"])
    assert evaluated.exit_code == 0, evaluated.output
    on_ray = json.loads(evaluated.output.strip().splitlines()[-1])
    here = evaluate(NeuralPolicy.load(out / "policy.pt", greedy=True), TASK, 12, pages=2)
    assert on_ray["episodes"] == 12 and on_ray["successes"] == here.successes
