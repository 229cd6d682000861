"""Workflow-guided exploration (Liu et al. 2018, figure 1), and its two baselines as modes of the same loop.

Preprocessing: induce one workflow lattice per demo; pi_w = WorkflowPolicy over them.
Every control step (mode ``wge``):
  1. pi_w explores one episode per page; each episode updates pi_w (REINFORCE, tabular baseline), and the
     ones that earned +1 go into the replay buffer.
  2. every ``neural_explore_every`` steps DOMnet rolls out one episode per page on-policy: an A2C update
     (advantage G_t - V(s_t), critic loss (V - G_t)^2, gamma 1) and its +1 episodes into the buffer too.
  3. every ``replay_every`` steps, ``replay_updates`` gradient steps on ``replay_batch`` buffer episodes each:
     REINFORCE with a constant baseline, which on +1-only episodes is supervised learning on successes. The
     same forward trains the stop head: each state before an action is "continue", the page after the last
     action "stop" (real apps send no reward: the exported policy must know when it is done).
  4. every ``eval_every`` steps DOMnet (greedy) plays the validation seeds in test mode; the best network is
     kept (on a tie, the later one), and training stops early once validation success reaches
     ``early_stop_success``.
Mode ``bc_rl``: cross-entropy on the demos' own actions (and their stop labels) until validation stops
improving, then on-policy A2C.
Mode ``workflow_only``: step 1 alone; pi_w is evaluated greedily.

Seeds (``TrainConfig.seeds``): training episodes use seeds from ``train0`` up (train mode); validation always the
same ``eval_episodes`` seeds from ``validation0``; the final test ``test_episodes`` seeds from ``test0``
(both test mode). The ranges are disjoint, and per-episode random generators make a run repeatable.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from webagent.core.episode import Episode
from webagent.core.files import atomic_write_text
from webagent.core.observation import Observation
from webagent.core.policy import Policy
from webagent.demos.format import Demo
from webagent.policies.goal_profile import GOAL_PROFILE_FILE, GoalProfile, build_profile
from webagent.policies.manifest import ActionLimits
from webagent.policies.neural_policy import NeuralPolicy
from webagent.training.checkpoint import CheckpointError, file_bytes, from_file_bytes, load_checkpoint, \
    require_checkpoint, restore_rng, rng_state, save_checkpoint
from webagent.training.config import Mode, TrainConfig, TrainError
from webagent.training.evaluate import EvalResult, evaluate_on
from webagent.training.harness import Counters, Run
from webagent.training.metrics import plot_curve
from webagent.training.progress import Progress
from webagent.training.rollouts import EnvPoolBackend, RolloutBackend
from webagent.tasks.factory import pages_end_episodes
from webagent.training.task_probe import TaskGoals, draw_goals, resolve_goal_view, with_instruction_words
from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.policy import WorkflowPolicy

__all__ = ["Counters", "Mode", "TrainConfig", "TrainError", "TrainResult", "export_trained", "train", "async_train"]

@dataclass
class TrainResult:
    config: TrainConfig
    neural: NeuralPolicy | None  # None in workflow_only mode
    workflows: WorkflowPolicy
    counters: Counters
    test: EvalResult | None
    out_dir: Path
    step_limit: int  # of the run's episodes: the exported policy's default limit per run
    exported: Path | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    goal_profile: GoalProfile | None = None

    @property
    def policy(self) -> Policy:
        """The policy the run produced: greedy DOMnet, or greedy pi_w in workflow_only mode."""
        if self.neural is not None:
            return self.neural
        return self.workflows.greedy()


# ------------------------------------------------------------------------------------------------ the modes


async def wge_step(run: Run, record: dict[str, Any]) -> list[Episode]:
    """Figure 1: pi_w explores and learns; every ``neural_explore_every`` steps DOMnet rolls out and its successes
    join the buffer; every ``replay_every`` steps DOMnet learns from replayed successes."""
    c, step = run.config, run.counters.step
    explored = await run.explore()
    if step % c.neural_explore_every == 0:
        explored += await run.neural_rollouts(record, into_buffer=True, update=c.neural_onpolicy_update)
    if step % c.replay_every == 0:
        run.replay(record)
    return explored


async def bc_rl_step(run: Run, record: dict[str, Any]) -> list[Episode]:
    """Behavioural cloning on the demos until validation stops improving, then on-policy A2C."""
    if run.counters.phase == "rl":
        return await run.neural_rollouts(record, into_buffer=False, update=True)
    run.clone_demos(record)
    return []


async def workflow_only_step(run: Run, record: dict[str, Any]) -> list[Episode]:
    """pi_w alone: explore and learn."""
    return await run.explore()


MODE_STEPS: dict[str, Callable[[Run, dict[str, Any]], Awaitable[list[Episode]]]] = {
    "wge": wge_step, "bc_rl": bc_rl_step, "workflow_only": workflow_only_step}


# ------------------------------------------------------------------------------------------------ the loop


async def async_train(
    config: TrainConfig,
    demos: Sequence[Demo],
    out_dir: str | Path,
    *,
    resume: bool = False,
    show_progress: bool = True,
    backend: RolloutBackend | None = None,
    on_step: Callable[[dict[str, Any]], None] | None = None,
    export_name: str | None = None,
    provenance: dict[str, Any] | None = None,
    goals: TaskGoals | None = None,
) -> TrainResult:
    """Train on ``config.task`` from ``demos``; everything the run writes goes to ``out_dir``:
    ``checkpoint.pt`` (last), ``best.pt`` / ``best_workflow_scores.json``, ``metrics.jsonl``, ``curve.png``,
    ``policy.pt``, ``workflow_scores.json``, ``summary.json``. ``on_step(record)`` sees every metrics record.
    ``goals``: the task's goals as ``task_probe.draw_goals`` drew them for ``config.seeds`` (drawn here when a
    setting is to be read from them and they are not given)."""
    out = Path(out_dir)
    if resume:
        require_checkpoint(out)  # before anything is created or deleted: starting over is not resuming
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.torch_threads)
    if not demos:
        raise TrainError(f"mode {config.mode!r} needs at least one demo")
    if goals is None and (config.featurizer.goal_view == "auto" or config.max_steps is None
                          or config.instruction_backoff and config.featurizer.goal_view == "language"):
        goals = await draw_goals(config.task, config.seeds)
    config = with_instruction_words(await resolve_goal_view(config, goals), goals, demos)
    run = Run.prepare(config, demos, out, goals.most_fields if goals is not None else None)
    _restore(run, resume)
    run.backend = backend or await EnvPoolBackend.create(config.task, config.pages, run.step_limit, config.seed)
    validation, run.started = run.greedy_policy(), time.perf_counter() - run.counters.seconds
    mode_step = MODE_STEPS[config.mode]
    try:
        with Progress(f"{config.mode} {config.task}", enabled=show_progress) as progress:
            while run.budget_left():
                run.counters.step += 1
                step_started, record = time.perf_counter(), {"kind": "step", "step": run.counters.step}
                explored = await mode_step(run, record)
                _log_step(run, record, explored, step_started, progress, on_step)
                if run.counters.step % config.eval_every == 0 or not run.budget_left():
                    await _validate(run, validation, progress, on_step)
                run.counters.seconds = run.elapsed()
                if run.counters.step % config.checkpoint_every == 0 or not run.budget_left():
                    save_checkpoint(out / "checkpoint.pt", _checkpoint_state(run))
            run.counters.seconds = run.elapsed()
            save_checkpoint(out / "checkpoint.pt", _checkpoint_state(run))
            test = await _test(run, validation, progress)
    finally:
        await run.backend.close()
    return _finish(run, demos, test, export_name, provenance)


# --- the loop's parts: metrics, validation, checkpoints, the final test and what the run leaves behind


def _log_step(run: Run, record: dict[str, Any], explored: list[Episode], started: float, progress: Progress,
              on_step: Callable[[dict[str, Any]], None] | None) -> None:
    n = run.counters
    n.episodes += len(explored)
    n.successes += sum(e.success for e in explored)
    record.update(
        episodes=n.episodes, successes=n.successes, buffer=len(run.buffer),
        explore_success=sum(e.success for e in explored) / len(explored) if explored else 0.0,
        seconds=round(run.elapsed(), 3), step_seconds=round(time.perf_counter() - started, 4), phase=n.phase)
    run.metrics.write(record)
    if on_step is not None:
        on_step(record)
    progress.update(step=n.step, episodes=n.episodes, successes=n.successes, buffer=len(run.buffer),
                    validation=n.last_validation, episodes_per_s=n.episodes / max(run.elapsed(), 1e-9), phase=n.phase)


def _stop_scorer(policy: Policy) -> Callable[[Sequence[Observation]], np.ndarray] | None:
    # The environment's success check ends every episode; evaluation also measures where the stop head would have.
    return policy.stop_probabilities if isinstance(policy, NeuralPolicy) else None


async def _validate(run: Run, policy: Policy, progress: Progress,
                    on_step: Callable[[dict[str, Any]], None] | None) -> None:
    """The greedy policy on the validation seeds; the best network so far is kept (on a tie, the later one: it has
    learned from more successes, and 50 validation seeds cannot tell the two apart)."""
    c, n = run.config, run.counters
    assert run.backend is not None
    result = await evaluate_on(run.backend, policy, c.task, c.eval_episodes, c.seeds.validation0,
                               stop_scorer=_stop_scorer(policy))
    n.eval_episodes += result.episodes
    score = selection_score(c, result)
    n.last_validation = score
    improved = score > n.best_validation
    if score >= n.best_validation:
        n.best_validation, n.best_step = score, n.step
        if run.neural is not None:
            run.neural.save(run.out / "best.pt")
        run.workflows.save_scores(run.out / "best_workflow_scores.json")
    n.evals_without_improvement = 0 if improved else n.evals_without_improvement + 1
    if n.phase == "bc" and n.evals_without_improvement >= c.bc_patience:
        n.phase = "rl"  # BC has stopped helping: continue with on-policy RL
    record = {"kind": "eval", "step": n.step, "episodes": n.episodes, "seconds": round(run.elapsed(), 3),
              "success_rate": result.success_rate, "ci_low": result.ci_low, "ci_high": result.ci_high,
              "mean_reward": result.mean_reward, "best": n.best_validation, "improved": improved}
    if result.termination is not None:
        record["stop_exact"] = result.termination.exact_rate
    if result.credit != result.success_rate:
        record["credit"] = result.credit
    if score not in (result.success_rate, result.credit):
        record["stopped_rate"] = score
    run.metrics.write(record)
    if on_step is not None:
        on_step(record)
    progress.update(force_line=True, validation=score, best=n.best_validation)


def selection_score(config: TrainConfig, result: EvalResult) -> float:
    """What validation ranks networks by (``TrainConfig.select_by``): task success, a win counted at its reward up
    to 1 (``EvalResult.credit``: where a task pays partial rewards, a form half right is no full success, and a
    validation where every episode earned something is not the end of training). A run on an app without a done
    signal ends when the stop head says so, and task success alone picked networks whose stop head had not
    learned "done" yet (docs/real-apps.md), so there a success counts only when the stop came exactly where the
    task got done."""
    by = config.select_by
    if by == "auto":
        by = "success" if pages_end_episodes(config.task) else "stopped"
    if by == "success" or result.termination is None or not result.episodes:
        return result.credit
    return result.termination.exact / result.episodes


def _checkpoint_state(run: Run) -> dict[str, Any]:
    return {
        "config": run.config.model_dump(), "counters": vars(run.counters).copy(), "rng": rng_state(run.rng),
        "model": run.neural.model.state_dict() if run.neural is not None else None,
        "optimizer": run.optimizer.state_dict() if run.optimizer is not None else None,
        "workflow_scores": file_bytes(run.workflows.save_scores, ".json"),
        "buffer": file_bytes(run.buffer.save, ".json.gz"),
        "unfinished": file_bytes(run.unfinished.save, ".json.gz"),
    }


def _restore(run: Run, resume: bool) -> None:
    """Resume from the run folder's checkpoint (``resume``), or start a fresh record in it."""
    path, config = run.out / "checkpoint.pt", run.config
    if not (resume and path.exists()):
        if run.metrics.path.exists():
            run.metrics.path.unlink()  # a fresh run in an old folder starts a fresh record
        return
    state = load_checkpoint(path)
    saved = TrainConfig(**state["config"])
    if (saved.task, saved.mode, saved.seed) != (config.task, config.mode, config.seed):
        raise CheckpointError(f"{path}: a {saved.mode} run on {saved.task} (seed {saved.seed}), "
                              f"not {config.mode} on {config.task} (seed {config.seed})")
    run.counters = Counters(**state["counters"])
    restore_rng(run.rng, state["rng"])
    if run.neural is not None and run.optimizer is not None:
        run.neural.model.load_state_dict(state["model"])
        run.optimizer.load_state_dict(state["optimizer"])
    from_file_bytes(run.workflows.load_scores, state["workflow_scores"], ".json")
    run.buffer = from_file_bytes(ReplayBuffer.load, state["buffer"], ".json.gz")
    if "unfinished" in state:  # checkpoints of runs that kept no failed episodes have none
        run.unfinished = from_file_bytes(ReplayBuffer.load, state["unfinished"], ".json.gz")
    run.metrics.truncate_after(run.counters.step)  # drop what the interrupted run logged after its checkpoint


async def _test(run: Run, policy: Policy, progress: Progress) -> EvalResult | None:
    """The best network (or pi_w's best scores) on fresh test seeds."""
    if run.neural is not None and (run.out / "best.pt").exists():
        run.neural.model.load_state_dict(NeuralPolicy.load(run.out / "best.pt").model.state_dict())
    if run.config.mode == "workflow_only" and (run.out / "best_workflow_scores.json").exists():
        run.workflows.load_scores(run.out / "best_workflow_scores.json")
    if run.config.test_episodes <= 0:
        return None
    assert run.backend is not None
    test = await evaluate_on(run.backend, policy, run.config.task, run.config.test_episodes, run.config.seeds.test0,
                             stop_scorer=_stop_scorer(policy))
    progress.log(f"test: {test}")
    return test


def _finish(run: Run, demos: Sequence[Demo], test: EvalResult | None, export_name: str | None,
            provenance: dict[str, Any] | None) -> TrainResult:
    """The run folder's final files, the goal profile, and the exported policy when asked for."""
    config, out = run.config, run.out
    if run.neural is not None:
        run.neural.save(out / "policy.pt")
    run.workflows.save_scores(out / "workflow_scores.json")
    records = run.metrics.read()
    if test is not None:
        run.metrics.write({"kind": "test", "step": run.counters.step, **test.model_dump()})
    plot_curve(records, out / "curve.png", f"{config.mode} on {config.task}")
    summary = {"config": config.model_dump(), "step_limit": run.step_limit, "counters": vars(run.counters),
               "demos": len(demos), "test": test.model_dump() if test is not None else None}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    # The goals the policy learned from, for the runtime to refuse goals unlike them: the demos' and those of the
    # episodes that succeeded in training (the buffer), each with its first page.
    profile = build_profile([(d.goal, d.steps[0].observation) for d in demos if d.steps] +
                            [(e.goal, e.steps[0].observation) for e in run.buffer.episodes()])
    atomic_write_text(out / GOAL_PROFILE_FILE, profile.model_dump_json(indent=1))
    result = TrainResult(config, run.neural, run.workflows, run.counters, test, out, run.step_limit,
                         metrics=summary, goal_profile=profile)
    if run.neural is not None and export_name is not None:
        result.exported = export_trained(result, export_name, provenance or {}, observations=[
            step.observation for episode in [*demos, *run.buffer.episodes()] for step in episode.steps])
    return result


def export_trained(result: TrainResult, name: str, provenance: dict[str, Any],
                   observations: Sequence[Observation] = (), sites: Sequence[str] = ()) -> Path | None:
    """Hand the trained policy to ``webagent.export`` (ONNX + manifest) when that layer is installed; its
    ONNX-vs-torch check also runs on ``observations`` (real pages of the task). ``sites``: what the manifest
    declares the policy is for (``webagent.runtime.selection``)."""
    try:
        from webagent.export import export_policy  # type: ignore[attr-defined]
    except ImportError:
        print("webagent.export is not available: the trained network is in "
              f"{result.out_dir / 'policy.pt'}, export it once webagent.export exists")
        return None
    assert result.neural is not None
    test = result.test
    metrics = {"mode": result.config.mode, "task": result.config.task, "training_episodes": result.counters.episodes,
               "training_seconds": round(result.counters.seconds, 1), "best_validation": result.counters.best_validation,
               **({"test_success": test.success_rate, "test_ci95": [test.ci_low, test.ci_high],
                   "test_episodes": test.episodes} if test is not None else {})}
    return export_policy(result.neural, name, models_dir=result.out_dir / "models",
                         policies_dir=result.out_dir / "policies", workflows=result.workflows,
                         goal_kind="language" if result.config.featurizer.goal_view == "language" else None,
                         goal_profile=result.goal_profile, observations=observations, sites=sites,
                         limits=ActionLimits(max_steps=result.step_limit),
                         provenance={"config": result.config.model_dump(), **provenance}, metrics=metrics)


def train(config: TrainConfig, demos: Sequence[Demo], out_dir: str | Path, **kwargs: Any) -> TrainResult:
    """Blocking ``async_train``."""
    return asyncio.run(async_train(config, demos, out_dir, **kwargs))
