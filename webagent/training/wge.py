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

Seeds: training episodes use seeds from ``train_seed0`` up (train mode); validation always the same
``eval_episodes`` seeds from ``validation_seed0``; the final test ``test_episodes`` seeds from ``test_seed0``
(both test mode). The ranges are disjoint, and per-episode random generators make a run repeatable.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field

from webagent.core.episode import Episode
from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_text
from webagent.core.observation import Observation
from webagent.core.policy import Policy
from webagent.demos.format import Demo
from webagent.policies.domnet import DOMnetConfig, action_log_probs
from webagent.policies.action_coding import (
    ActionIndex,
    ActionNotRepresentableError,
    encode_action,
    stack_action_indices,
)
from webagent.policies.featurize import Features
from webagent.policies.featurizer_config import FeaturizerConfig, UtteranceKeys
from webagent.policies.neural_policy import NeuralPolicy, WordDropout, stop_labels
from webagent.training.checkpoint import CheckpointError, file_bytes, from_file_bytes, load_checkpoint, \
    require_checkpoint, restore_rng, rng_state, save_checkpoint
from webagent.training.evaluate import EvalResult, evaluate_on
from webagent.training.metrics import MetricsLog, plot_curve
from webagent.training.progress import Progress
from webagent.core.policy import TracingPolicy
from webagent.training.rollouts import EnvPoolBackend, RolloutBackend
from webagent.training.step_limits import default_max_steps
from webagent.policies.goal_profile import GOAL_PROFILE_FILE, GoalProfile, build_profile
from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.induction import induce_lattice
from webagent.workflows.policy import WorkflowPolicy, WorkflowPolicyConfig, WorkflowTrace

Mode = Literal["wge", "bc_rl", "workflow_only"]


class TrainConfig(BaseModel):
    """Every hyperparameter of a run. Defaults follow the authors' code unless the comment says otherwise."""

    model_config = ConfigDict(frozen=True)

    task: str = Field(description="miniwob:NAME, site:path/task.json or a URL")
    mode: Mode = "wge"
    neural_goal: Literal["as_given", "language"] = Field(
        default="as_given", description="'language': DOMnet sees only the utterance (pi_w still uses the fields), "
                                        "as in the paper's email-inbox-nl; the exported policy takes language goals")
    network: DOMnetConfig = Field(default_factory=DOMnetConfig, description="DOMnet's layer widths "
                                  "(webagent.policies.domnet.NETWORKS has the named presets)")
    seed: int = 0
    pages: int = Field(default=4, ge=1, description="parallel pages (authors: 6 browsers; 4 suit a 2-core machine)")
    max_steps: int | None = Field(default=None, description="episode step limit; None = the task's default")
    # budgets: whichever is reached first ends training
    max_control_steps: int = 50_000
    max_episodes: int | None = Field(default=None, description="training episodes (pi_w + DOMnet), not evaluation")
    max_minutes: float | None = None
    # pi_w (paper section 4)
    workflow_learning_rate: float = 0.8
    workflow_baseline_alpha: float = 0.1
    # replay buffer
    buffer_max_per_group: int = 1000
    buffer_min_group: int = Field(default=10, description="episodes a goal-key group needs before it is sampled "
                                                          "(authors: 100; 10 lets short runs start learning sooner)")
    # DOMnet updates
    learning_rate: float = 1e-3  # Adam
    grad_clip_norm: float | None = None  # authors: effectively off
    replay_every: int = 5
    replay_updates: int = 30
    replay_batch: int = 5
    replay_baseline: float = 0.1  # constant REINFORCE baseline on replayed (+1) episodes
    neural_explore_every: int = 10
    neural_onpolicy_update: bool = Field(default=False, description="A2C on DOMnet's own episodes in wge mode "
                                         "(paper figure 1). Off by default, as in the authors' released config: on "
                                         "the webmail task it drove validation success from 0.74 down to 0.42")
    critic_weight: float = 1.0
    stop_weight: float = Field(default=1.0, ge=0.0, description="weight of the stop head's cross-entropy in the "
                               "replay and BC losses (0: the stop head does not train)")
    utterance_keys: UtteranceKeys = Field(default="none", description="FeaturizerConfig.utterance_keys: "
                                                     "'shape' keys utterance tokens by word shape")
    word_dropout: float = Field(default=0.0, ge=0.0, lt=1.0, description="in DOMnet updates, the chance that an "
                                "utterance token's word pieces are hidden (its shape, position and page matches "
                                "stay), so the network cannot lean on one word of the phrasings it trains on")
    # bc_rl baseline
    bc_batch_demos: int = 5
    bc_updates_per_step: int = 10
    bc_patience: int = Field(default=3, description="evaluations without improvement before BC switches to RL")
    # evaluation and checkpoints
    eval_every: int = 20
    eval_episodes: int = 50
    early_stop_success: float = 1.0
    test_episodes: int = 500
    train_seed0: int = 0
    validation_seed0: int = 1_000_000
    test_seed0: int = 2_000_000
    checkpoint_every: int = 20
    torch_threads: int = 1

    @property
    def step_limit(self) -> int:
        return self.max_steps or default_max_steps(self.task)


class TrainError(WebAgentError, ValueError):
    """A run that cannot start: no demos for a mode that needs them, a checkpoint of another run..."""


@dataclass
class Counters:
    """Everything about a run's progress that a checkpoint must bring back."""

    step: int = 0
    episodes: int = 0  # training episodes (pi_w and DOMnet)
    successes: int = 0
    eval_episodes: int = 0
    next_train_seed: int = 0
    seconds: float = 0.0  # training wall-clock so far, across resumes
    best_validation: float = -1.0
    best_step: int = 0
    evals_without_improvement: int = 0
    phase: str = "explore"  # bc_rl: "bc" then "rl"
    last_validation: float | None = None


@dataclass
class TrainResult:
    config: TrainConfig
    neural: NeuralPolicy | None  # None in workflow_only mode
    workflows: WorkflowPolicy
    counters: Counters
    test: EvalResult | None
    out_dir: Path
    exported: Path | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    goal_profile: GoalProfile | None = None

    @property
    def policy(self) -> Policy:
        """The policy the run produced: greedy DOMnet, or greedy pi_w in workflow_only mode."""
        if self.neural is not None:
            return self.neural
        return self.workflows.greedy()


# ------------------------------------------------------------------------------------------------ losses


def a2c_loss(policy: NeuralPolicy, episodes: Sequence[Episode], critic_weight: float) -> torch.Tensor | None:
    """Actor: -(G_t - V(s_t)) log pi(a_t|s_t); critic: (V(s_t) - G_t)^2. Rewards come only at the end and
    gamma is 1, so G_t is the episode's reward at every step. Steps DOMnet cannot express are left out."""
    features: list[Features] = []
    indices: list[ActionIndex] = []
    returns: list[float] = []
    for episode in episodes:
        for step in episode.steps:
            page = policy.features_of(step.observation)
            try:
                indices.append(encode_action(step.action, page))
            except ActionNotRepresentableError:
                continue
            features.append(page)
            returns.append(episode.reward)
    if not features:
        return None
    out = policy.forward(features)  # one forward for the actor and the critic
    targets = {k: torch.as_tensor(v) for k, v in stack_action_indices(indices, features).items()}
    log_probs = action_log_probs(out, targets, torch.tensor([f.is_language for f in features]))
    g = torch.tensor(returns, dtype=torch.float32)
    advantage = (g - out.value).detach()
    return -(advantage * log_probs).mean() + critic_weight * ((out.value - g) ** 2).mean()


def stop_loss(stop_log_probs: torch.Tensor, weight: float) -> torch.Tensor:
    """Binary cross-entropy of the stop head: -log p(label | s), averaged over labelled states. The classes are
    not rebalanced: the "continue" states outnumber the final ones, which leans the head towards acting on, the
    safer mistake (a run that stops early has not done its task; one that goes on meets the runtime's limits)."""
    return weight * -stop_log_probs.mean() if stop_log_probs.numel() else torch.zeros(())


def replay_loss(policy: NeuralPolicy, episodes: Sequence[Episode], baseline: float,
                stop_weight: float = 0.0) -> torch.Tensor | None:
    """REINFORCE with a constant baseline over whole replayed episodes, plus the stop loss on their states."""
    result = policy.episode_log_probs(episodes, with_stop=stop_weight > 0)
    if sum(result.steps) == 0:
        return None
    rewards = torch.tensor([e.reward for e in episodes], dtype=torch.float32)
    return -((rewards - baseline) * result.log_probs).mean() + stop_loss(result.stop_log_probs, stop_weight)


class DemoRow(NamedTuple):
    """One state of a demo for behavioural cloning: its page, the demonstrated action in network coordinates (None
    on the final state, or where DOMnet cannot express it) and its stop label (``stop_labels``)."""

    features: Features
    action: ActionIndex | None
    stop: int


def demo_examples(policy: NeuralPolicy, demos: Sequence[Demo]) -> list[list[DemoRow]]:
    """Per demo, its states as BC targets. A demo of unknown outcome counts as a success, as demo selection does."""
    out = []
    for demo in demos:
        succeeded = demo.reward is None or demo.reward > 0
        states = stop_labels([s.observation for s in demo.steps], demo.final_observation, succeeded)
        rows = []
        for k, (obs, label) in enumerate(states):
            page = policy.features_of(obs)
            index = None
            if k < len(demo.steps):
                try:
                    index = encode_action(demo.steps[k].action, page)  # type: ignore[arg-type]
                except ActionNotRepresentableError:
                    pass  # Unresolved placeholders, text not from the goal: a stop label only
            rows.append(DemoRow(page, index, label))
        out.append(rows)
    return out


def bc_loss(policy: NeuralPolicy, rows: Sequence[DemoRow], stop_weight: float = 0.0) -> torch.Tensor:
    """Cross-entropy on the demonstrated actions, plus the stop loss on every state."""
    scores = policy.score_states([r.features for r in rows], [r.action for r in rows],
                                 [r.stop for r in rows] if stop_weight > 0 else None)
    actions = -scores.actions.mean() if scores.actions.numel() else torch.zeros(())
    return actions + stop_loss(scores.stop, stop_weight)


def gradient_step(loss: torch.Tensor, optimizer: torch.optim.Optimizer, policy: NeuralPolicy,
                  clip: float | None) -> float:
    optimizer.zero_grad()
    loss.backward()
    if clip is not None:
        torch.nn.utils.clip_grad_norm_(policy.model.parameters(), clip)
    optimizer.step()
    return float(loss.detach())


# ------------------------------------------------------------------------------------------------ the loop


async def train_async(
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
) -> TrainResult:
    """Train on ``config.task`` from ``demos``; everything the run writes goes to ``out_dir``:
    ``checkpoint.pt`` (last), ``best.pt`` / ``best_workflow_scores.json``, ``metrics.jsonl``, ``curve.png``,
    ``policy.pt``, ``workflow_scores.json``, ``summary.json``. ``on_step(record)`` sees every metrics record."""
    out = Path(out_dir)
    if resume:
        require_checkpoint(out)  # before anything is created or deleted: starting over is not resuming
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.torch_threads)
    if config.mode in ("wge", "workflow_only", "bc_rl") and not demos:
        raise TrainError(f"mode {config.mode!r} needs at least one demo")

    # --- preprocessing: workflow lattices, pi_w, DOMnet, buffer --------------------------------------------------
    torch.manual_seed(config.seed)
    rng = np.random.default_rng([config.seed, 7])  # replay sampling and BC batches
    workflows = WorkflowPolicy([induce_lattice(d) for d in demos], WorkflowPolicyConfig(
        learning_rate=config.workflow_learning_rate, baseline_alpha=config.workflow_baseline_alpha))
    neural = (None if config.mode == "workflow_only"
              else NeuralPolicy(FeaturizerConfig(goal_view="language" if config.neural_goal == "language" else "as_given",
                                                 utterance_keys=config.utterance_keys), config.network))
    greedy_neural = None
    optimizer = None
    if neural is not None:
        optimizer = torch.optim.Adam(neural.model.parameters(), lr=config.learning_rate)
        greedy_neural = NeuralPolicy(neural.featurizer.config, neural.model.config, greedy=True, model=neural.model)
        if config.word_dropout > 0:
            neural.word_dropout = WordDropout(config.word_dropout, np.random.default_rng([config.seed, 11]))
    buffer = ReplayBuffer(max_per_group=config.buffer_max_per_group)
    counters = Counters(next_train_seed=config.train_seed0, phase="bc" if config.mode == "bc_rl" else "explore")
    bc_rows = demo_examples(neural, demos) if config.mode == "bc_rl" and neural is not None else []
    metrics = MetricsLog(out / "metrics.jsonl")
    checkpoint_path = out / "checkpoint.pt"

    def checkpoint_state() -> dict[str, Any]:
        return {
            "config": config.model_dump(), "counters": vars(counters).copy(), "rng": rng_state(rng),
            "model": neural.model.state_dict() if neural is not None else None,
            "optimizer": optimizer.state_dict() if optimizer is not None else None,
            "workflow_scores": file_bytes(workflows.save_scores, ".json"),
            "buffer": file_bytes(buffer.save, ".json.gz"),
        }

    if resume and checkpoint_path.exists():
        state = load_checkpoint(checkpoint_path)
        saved = TrainConfig(**state["config"])
        if (saved.task, saved.mode, saved.seed) != (config.task, config.mode, config.seed):
            raise CheckpointError(f"{checkpoint_path}: a {saved.mode} run on {saved.task} (seed {saved.seed}), "
                                  f"not {config.mode} on {config.task} (seed {config.seed})")
        counters = Counters(**state["counters"])
        restore_rng(rng, state["rng"])
        if neural is not None and optimizer is not None:
            neural.model.load_state_dict(state["model"])
            optimizer.load_state_dict(state["optimizer"])
        from_file_bytes(workflows.load_scores, state["workflow_scores"], ".json")
        buffer = from_file_bytes(ReplayBuffer.load, state["buffer"], ".json.gz")
        metrics.truncate_after(counters.step)  # drop what the interrupted run logged after its checkpoint
    elif metrics.path.exists():
        metrics.path.unlink()  # a fresh run in an old folder starts a fresh record

    if backend is None:
        backend = await EnvPoolBackend.create(config.task, config.pages, config.step_limit, config.seed)
    pi_w = TracingPolicy(workflows)
    validation_policy: Policy = greedy_neural if greedy_neural is not None else workflows.greedy()
    # The environment's success check ends every episode; evaluation also measures where the stop head would have.
    stop_scorer = greedy_neural.stop_probabilities if greedy_neural is not None else None
    started = time.perf_counter() - counters.seconds

    def elapsed() -> float:
        return time.perf_counter() - started

    def budget_left() -> bool:
        if counters.step >= config.max_control_steps:
            return False
        if config.max_episodes is not None and counters.episodes >= config.max_episodes:
            return False
        if config.max_minutes is not None and elapsed() >= 60 * config.max_minutes:
            return False
        return counters.best_validation < config.early_stop_success

    def train_seeds(n: int) -> list[int]:
        seeds = list(range(counters.next_train_seed, counters.next_train_seed + n))
        counters.next_train_seed += n
        return seeds

    def count(episodes: list[Episode]) -> None:
        counters.episodes += len(episodes)
        counters.successes += sum(e.success for e in episodes)

    def save_best() -> None:
        if neural is not None:
            neural.save(out / "best.pt")
        workflows.save_scores(out / "best_workflow_scores.json")

    title = f"{config.mode} {config.task}"
    try:
        with Progress(title, enabled=show_progress) as progress:
            while budget_left():
                counters.step += 1
                step_started = time.perf_counter()
                record: dict[str, Any] = {"kind": "step", "step": counters.step}
                explored: list[Episode] = []

                # 1. pi_w explores one episode per page and learns from each (not in bc_rl)
                if config.mode in ("wge", "workflow_only"):
                    episodes = await backend.run(pi_w, train_seeds(config.pages), "train")
                    for episode in episodes:  # seed order: the update order does not depend on page timing
                        trace = pi_w.trace_of(episode)  # from this process's actor or sent back by a worker
                        if isinstance(trace, WorkflowTrace):
                            workflows.update(trace, episode.reward)
                        buffer.add(episode)
                    pi_w.clear()
                    count(episodes)
                    explored += episodes

                # 2. DOMnet on-policy: every few steps in wge, every step in the RL phase of bc_rl
                neural_turn = (config.mode == "wge" and counters.step % config.neural_explore_every == 0) or \
                              (config.mode == "bc_rl" and counters.phase == "rl")
                if neural is not None and optimizer is not None and neural_turn:
                    episodes = await backend.run(neural, train_seeds(config.pages), "train")
                    if config.mode == "wge":
                        for episode in episodes:
                            buffer.add(episode)
                    count(episodes)
                    explored += episodes
                    record["neural_success"] = sum(e.success for e in episodes) / len(episodes)
                    if config.neural_onpolicy_update or config.mode == "bc_rl":
                        loss = a2c_loss(neural, episodes, config.critic_weight)
                        if loss is not None:
                            record["a2c_loss"] = gradient_step(loss, optimizer, neural, config.grad_clip_norm)

                # 3. off-policy: replayed successes (wge), or the demos themselves (bc phase of bc_rl)
                if neural is not None and optimizer is not None:
                    if config.mode == "wge" and counters.step % config.replay_every == 0:
                        losses = []
                        for _ in range(config.replay_updates):
                            batch = buffer.sample(config.replay_batch, rng, min_group_size=config.buffer_min_group)
                            loss = replay_loss(neural, batch, config.replay_baseline, config.stop_weight) \
                                if batch else None
                            if loss is None:
                                break
                            losses.append(gradient_step(loss, optimizer, neural, config.grad_clip_norm))
                        if losses:
                            record["replay_loss"] = float(np.mean(losses))
                    if config.mode == "bc_rl" and counters.phase == "bc":
                        usable = [rows for rows in bc_rows if any(row.action is not None for row in rows)]
                        losses = []
                        for _ in range(config.bc_updates_per_step if usable else 0):
                            picks = rng.choice(len(usable), size=min(config.bc_batch_demos, len(usable)), replace=False)
                            rows = [row for k in picks for row in usable[int(k)]]
                            loss = bc_loss(neural, rows, config.stop_weight)
                            losses.append(gradient_step(loss, optimizer, neural, config.grad_clip_norm))
                        if losses:
                            record["bc_loss"] = float(np.mean(losses))

                # 4. bookkeeping: metrics line, progress, validation, checkpoint
                record.update(
                    episodes=counters.episodes, successes=counters.successes, buffer=len(buffer),
                    explore_success=sum(e.success for e in explored) / len(explored) if explored else 0.0,
                    seconds=round(elapsed(), 3), step_seconds=round(time.perf_counter() - step_started, 4),
                    phase=counters.phase)
                metrics.write(record)
                if on_step is not None:
                    on_step(record)
                progress.update(step=counters.step, episodes=counters.episodes, successes=counters.successes,
                                buffer=len(buffer), validation=counters.last_validation,
                                episodes_per_s=counters.episodes / max(elapsed(), 1e-9), phase=counters.phase)

                if counters.step % config.eval_every == 0 or not budget_left():
                    result = await evaluate_on(backend, validation_policy, config.task, config.eval_episodes,
                                               config.validation_seed0, stop_scorer=stop_scorer)
                    counters.eval_episodes += result.episodes
                    counters.last_validation = result.success_rate
                    improved = result.success_rate > counters.best_validation
                    if result.success_rate >= counters.best_validation:
                        # A tie goes to the later network: it has learned from more successes, and 50 validation
                        # seeds cannot tell the two apart.
                        counters.best_validation, counters.best_step = result.success_rate, counters.step
                        save_best()
                    counters.evals_without_improvement = 0 if improved else counters.evals_without_improvement + 1
                    if counters.phase == "bc" and counters.evals_without_improvement >= config.bc_patience:
                        counters.phase = "rl"  # BC has stopped helping: continue with on-policy RL
                    eval_record = {"kind": "eval", "step": counters.step, "episodes": counters.episodes,
                                   "seconds": round(elapsed(), 3), "success_rate": result.success_rate,
                                   "ci_low": result.ci_low, "ci_high": result.ci_high,
                                   "mean_reward": result.mean_reward, "best": counters.best_validation,
                                   "improved": improved}
                    if result.termination is not None:
                        eval_record["stop_exact"] = result.termination.exact_rate
                    metrics.write(eval_record)
                    if on_step is not None:
                        on_step(eval_record)
                    progress.update(force_line=True, validation=result.success_rate, best=counters.best_validation)

                counters.seconds = elapsed()
                if counters.step % config.checkpoint_every == 0 or not budget_left():
                    save_checkpoint(checkpoint_path, checkpoint_state())
            counters.seconds = elapsed()
            save_checkpoint(checkpoint_path, checkpoint_state())

            # --- the result: the best network (or pi_w) on fresh test seeds --------------------------------------
            if neural is not None and (out / "best.pt").exists():
                best = NeuralPolicy.load(out / "best.pt")
                neural.model.load_state_dict(best.model.state_dict())
            if config.mode == "workflow_only" and (out / "best_workflow_scores.json").exists():
                workflows.load_scores(out / "best_workflow_scores.json")
            test = None
            if config.test_episodes > 0:
                test = await evaluate_on(backend, validation_policy, config.task, config.test_episodes,
                                         config.test_seed0, stop_scorer=stop_scorer)
                progress.log(f"test: {test}")
    finally:
        await backend.close()

    if neural is not None:
        neural.save(out / "policy.pt")
    workflows.save_scores(out / "workflow_scores.json")
    records = metrics.read()
    if test is not None:
        metrics.write({"kind": "test", "step": counters.step, **test.model_dump()})
    plot_curve(records, out / "curve.png", f"{config.mode} on {config.task}")
    summary = {"config": config.model_dump(), "counters": vars(counters), "demos": len(demos),
               "test": test.model_dump() if test is not None else None}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    # The goals the policy learned from, for the runtime to refuse goals unlike them: the demos' and those of the
    # episodes that succeeded in training (the buffer), each with its first page.
    profile = build_profile([(d.goal, d.steps[0].observation) for d in demos if d.steps] +
                            [(e.goal, e.steps[0].observation) for e in buffer.episodes()])
    atomic_write_text(out / GOAL_PROFILE_FILE, profile.model_dump_json(indent=1))
    result = TrainResult(config, neural, workflows, counters, test, out, metrics=summary, goal_profile=profile)
    if neural is not None and export_name is not None:
        result.exported = export_trained(result, export_name, provenance or {}, observations=[
            step.observation for episode in [*demos, *buffer.episodes()] for step in episode.steps])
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
                         goal_kind="language" if result.config.neural_goal == "language" else None,
                         goal_profile=result.goal_profile, observations=observations, sites=sites,
                         provenance={"config": result.config.model_dump(), **provenance}, metrics=metrics)


def train(config: TrainConfig, demos: Sequence[Demo], out_dir: str | Path, **kwargs: Any) -> TrainResult:
    """Blocking ``train_async``."""
    return asyncio.run(train_async(config, demos, out_dir, **kwargs))
