"""DOMnet's training losses: A2C on its own episodes, REINFORCE on replayed successes, cross-entropy on demos
(behavioural cloning), each with the stop head's cross-entropy, and one optimiser step."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch

from webagent.core.episode import Episode
from webagent.demos.format import Demo
from webagent.policies.action_coding import ActionIndex, stack_action_indices
from webagent.policies.domnet import action_log_probs
from webagent.policies.featurize import Features
from webagent.policies.neural_policy import NeuralPolicy, stop_labels

def a2c_loss(policy: NeuralPolicy, episodes: Sequence[Episode], critic_weight: float) -> torch.Tensor | None:
    """Actor: -(G_t - V(s_t)) log pi(a_t|s_t); critic: (V(s_t) - G_t)^2. Rewards come only at the end and
    gamma is 1, so G_t is the episode's reward at every step. Steps DOMnet cannot express are left out."""
    features: list[Features] = []
    indices: list[ActionIndex] = []
    returns: list[float] = []
    for episode in episodes:
        for page, index in policy.encode_steps([s.observation for s in episode.steps], episode.actions):
            if index is not None:
                features.append(page)
                indices.append(index)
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
                stop_weight: float = 0.0, unfinished: Sequence[Episode] = ()) -> torch.Tensor | None:
    """REINFORCE with a constant baseline over whole replayed episodes, plus the stop loss on their states and on
    every state of the ``unfinished`` (failed) episodes, each "not done yet"."""
    result = policy.episode_log_probs(episodes, with_stop=stop_weight > 0)
    if sum(result.steps) == 0:
        return None
    rewards = torch.tensor([e.reward for e in episodes], dtype=torch.float32)
    stop = result.stop_log_probs
    if stop_weight > 0 and unfinished:
        stop = torch.cat([stop, policy.unfinished_stop_log_probs(unfinished)])
    return -((rewards - baseline) * result.log_probs).mean() + stop_loss(stop, stop_weight)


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
        encoded = policy.encode_steps([obs for obs, _ in states], [s.action for s in demo.steps])
        out.append([DemoRow(page, index, label) for (page, index), (_, label) in zip(encoded, states, strict=True)])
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
