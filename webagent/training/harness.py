"""The harness every training mode's step runs on (``Run``): pi_w, DOMnet and its optimiser, the replay buffer,
where episodes come from, the counters a checkpoint brings back, and the pieces the modes' steps are made of."""

from __future__ import annotations

import math
import time
from collections.abc import Awaitable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from webagent.core.episode import Episode
from webagent.core.policy import Policy
from webagent.demos.format import Demo
from webagent.policies.neural_policy import NeuralPolicy, WordDropout
from webagent.training.config import TrainConfig
from webagent.training.losses import a2c_loss, bc_loss, demo_examples, gradient_step, replay_loss
from webagent.training.metrics import MetricsLog
from webagent.training.rollouts import RolloutBackend
from webagent.training.step_limits import demo_step_limit
from webagent.workflows.buffer import ReplayBuffer
from webagent.workflows.explore import explore_step
from webagent.workflows.induction import induce_lattice
from webagent.workflows.policy import WorkflowPolicy

# Failed episodes kept per goal-key group for the stop head's "not done yet" states (the most recent ones: they
# show the mistakes the policy makes now).
UNFINISHED_PER_GROUP = 200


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
class Run:
    """What every mode's step works on: pi_w, DOMnet and its optimiser, the replay buffer, the episode source, the
    counters, and the run folder (metrics, checkpoints, best networks)."""

    config: TrainConfig
    out: Path
    workflows: WorkflowPolicy
    neural: NeuralPolicy | None
    optimizer: torch.optim.Optimizer | None
    buffer: ReplayBuffer
    counters: Counters
    rng: np.random.Generator
    metrics: MetricsLog
    bc_rows: list
    unfinished: ReplayBuffer  # failed training episodes: states the stop head learns are not done yet
    step_limit: int  # of every episode: TrainConfig.max_steps, or what the demos need
    backend: RolloutBackend | None = None
    started: float = 0.0

    @classmethod
    def prepare(cls, config: TrainConfig, demos: Sequence[Demo], out: Path, most_fields: int | None = None) -> Run:
        """Preprocessing: one workflow lattice per demo and pi_w over them, DOMnet, an empty buffer."""
        torch.manual_seed(config.seed)
        workflows = WorkflowPolicy([induce_lattice(d, config.induction) for d in demos], config.workflow)
        neural = optimizer = None
        if config.mode != "workflow_only":
            neural = NeuralPolicy(config.featurizer, config.network)
            optimizer = torch.optim.Adam(neural.model.parameters(), lr=config.learning_rate)
            if config.word_dropout > 0:
                neural.word_dropout = WordDropout(config.word_dropout,
                                                  np.random.default_rng([config.seed, config.seeds.dropout_stream]))
        counters = Counters(next_train_seed=config.seeds.train0, phase="bc" if config.mode == "bc_rl" else "explore")
        bc_rows = demo_examples(neural, demos) if config.mode == "bc_rl" and neural is not None else []
        return cls(config, out, workflows, neural, optimizer, ReplayBuffer(max_per_group=config.buffer_max_per_group),
                   counters, np.random.default_rng([config.seed, config.seeds.replay_stream]),
                   MetricsLog(out / "metrics.jsonl"),
                   bc_rows, ReplayBuffer(max_per_group=UNFINISHED_PER_GROUP, min_reward=-math.inf),
                   config.max_steps or demo_step_limit(workflows.lattices, most_fields))

    def greedy_policy(self) -> Policy:
        """What validation and the final test play: greedy DOMnet (sharing the trained weights), or greedy pi_w."""
        if self.neural is None:
            return self.workflows.greedy()
        return NeuralPolicy(self.neural.featurizer.config, self.neural.model.config, greedy=True,
                            model=self.neural.model)

    # --- budget, seeds, counts

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def budget_left(self) -> bool:
        c, n = self.config, self.counters
        if n.step >= c.max_control_steps or (c.max_episodes is not None and n.episodes >= c.max_episodes):
            return False
        if c.max_minutes is not None and self.elapsed() >= 60 * c.max_minutes:
            return False
        if c.plateau_patience is not None and n.evals_without_improvement >= c.plateau_patience:
            return False
        return n.best_validation < c.early_stop_success

    def train_seeds(self) -> list[int]:
        """The next training seeds, one per page."""
        first = self.counters.next_train_seed
        self.counters.next_train_seed += self.config.pages
        return list(range(first, first + self.config.pages))

    def rollouts(self, policy: Policy) -> Awaitable[list[Episode]]:
        assert self.backend is not None
        return self.backend.run(policy, self.train_seeds(), "train")

    # --- what the modes' steps are made of

    async def explore(self) -> list[Episode]:
        """pi_w explores one episode per page, learns from each, and its successes join the buffer."""
        assert self.backend is not None
        return self.keep_failures(await explore_step(self.backend.run, self.workflows, self.buffer,
                                                     self.train_seeds()))

    def keep_failures(self, episodes: list[Episode]) -> list[Episode]:
        if self.config.stop_negatives and self.neural is not None:
            for episode in episodes:
                if not episode.success:
                    self.unfinished.add(episode)
        return episodes

    async def neural_rollouts(self, record: dict[str, Any], into_buffer: bool, update: bool) -> list[Episode]:
        """DOMnet plays one episode per page on-policy; its successes join the buffer and/or it takes an A2C step."""
        assert self.neural is not None and self.optimizer is not None
        episodes = self.keep_failures(await self.rollouts(self.neural))
        if into_buffer:
            for episode in episodes:
                self.buffer.add(episode)
        record["neural_success"] = sum(e.success for e in episodes) / len(episodes)
        loss = a2c_loss(self.neural, episodes, self.config.critic_weight) if update else None
        if loss is not None:
            record["a2c_loss"] = self._gradient_step(loss)
        return episodes

    def replay(self, record: dict[str, Any]) -> None:
        """``replay_updates`` steps of REINFORCE (and the stop loss) on episodes sampled from the buffer."""
        c, losses = self.config, []
        for _ in range(c.replay_updates):
            batch = self.buffer.sample(c.replay_batch, self.rng, min_group_size=c.buffer_min_group)
            failed = self.unfinished.sample(c.replay_batch, self.rng) if batch and len(self.unfinished) else []
            loss = replay_loss(self.neural, batch, c.replay_baseline, c.stop_weight, failed) if batch else None
            if loss is None:
                break
            losses.append(self._gradient_step(loss))
        if losses:
            record["replay_loss"] = float(np.mean(losses))

    def clone_demos(self, record: dict[str, Any]) -> None:
        """``bc_updates_per_step`` cross-entropy steps on batches of whole demos."""
        c = self.config
        usable = [rows for rows in self.bc_rows if any(row.action is not None for row in rows)]
        losses = []
        for _ in range(c.bc_updates_per_step if usable else 0):
            picks = self.rng.choice(len(usable), size=min(c.bc_batch_demos, len(usable)), replace=False)
            rows = [row for k in picks for row in usable[int(k)]]
            losses.append(self._gradient_step(bc_loss(self.neural, rows, c.stop_weight)))
        if losses:
            record["bc_loss"] = float(np.mean(losses))

    def _gradient_step(self, loss: torch.Tensor) -> float:
        assert self.neural is not None and self.optimizer is not None
        return gradient_step(loss, self.optimizer, self.neural, self.config.grad_clip_norm)
