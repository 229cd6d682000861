"""pi_n as a core Policy: DOMnet + its featurizer, with the log-likelihood and critic helpers training needs."""

from __future__ import annotations

import io
import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from torch import Tensor

from webagent.core.actions import Action
from webagent.core.cache import IdentityCache
from webagent.core.episode import Episode
from webagent.core.errors import WebAgentError
from webagent.core.files import atomic_write_bytes
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.policies.domnet import DOMnet, DOMnetConfig, DOMnetOutput, action_log_probs, to_tensors
from webagent.policies.action_coding import (
    ActionIndex,
    ActionNotRepresentableError,
    decode_action,
    encode_action,
    stack_action_indices,
)
from webagent.policies.featurize import Features, Featurizer, collate
from webagent.policies.featurizer_config import FeaturizerConfig

CHECKPOINT_FORMAT = "webagent.domnet"
CHECKPOINT_VERSION = 1
# Observations whose features a policy keeps: a replay buffer's worth of MiniWoB pages (~30 KB each).
FEATURE_CACHE_SIZE = 2048


class PolicyLoadError(WebAgentError):
    """A DOMnet checkpoint that cannot be read: names the file and the reason."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path, self.reason = Path(path), reason
        super().__init__(f"{self.path}: {reason}")


@dataclass(frozen=True)
class EpisodeLogProbs:
    """``log_probs[i]``: sum of log pi_n(a_t | s_t) over episode i's representable steps (differentiable).
    ``steps[i]`` counts them; ``skipped`` counts steps left out (Terminate, or text not from the goal)."""

    log_probs: Tensor
    steps: list[int]
    skipped: int


@dataclass
class WordDropout:
    """Hide each utterance token's word pieces with probability ``rate`` in a training forward (acting never
    drops). Its shape key, position and goal-match features stay, which is what an unseen phrasing leaves."""

    rate: float
    rng: np.random.Generator

    def apply(self, batch: dict[str, np.ndarray]) -> None:
        pieces = batch["unit_value_pieces"]
        hidden = self.rng.random(pieces.shape[:2]) < self.rate
        hidden &= batch["goal_is_language"].astype(bool)[:, None]
        pieces[hidden] = 0


class NeuralActor:
    """One episode of pi_n: samples from DOMnet (or takes the argmax when greedy)."""

    def __init__(self, policy: NeuralPolicy, rng: np.random.Generator, greedy: bool) -> None:
        self.policy, self.rng, self.greedy = policy, rng, greedy

    def act(self, obs: Observation) -> Action:
        features = self.policy.features_of(obs)
        with torch.no_grad():
            out = self.policy.model.run(to_tensors(collate([features])))
        one = {name: value[0].numpy() for name, value in out._asdict().items()}
        action, _ = decode_action(one, features, None if self.greedy else self.rng)
        return action


class NeuralPolicy:
    def __init__(
        self,
        featurizer_config: FeaturizerConfig | None = None,
        model_config: DOMnetConfig | None = None,
        *,
        greedy: bool = False,
        model: DOMnet | None = None,
    ) -> None:
        self.featurizer = Featurizer(featurizer_config)
        self.model = model or DOMnet(self.featurizer.config, model_config)
        self.greedy = greedy
        self.word_dropout: WordDropout | None = None  # training sets it; see WordDropout
        # Replay re-scores the same buffered observations many times (30 updates every 5 steps by default):
        # featurising them once took about a tenth of a training run's time off its main thread.
        self._features: IdentityCache[Observation, Features] = IdentityCache(FEATURE_CACHE_SIZE)

    def start(self, goal: Goal, rng: np.random.Generator) -> NeuralActor:
        return NeuralActor(self, rng, self.greedy)

    # --- batched helpers for training -----------------------------------------------------------------------

    def features_of(self, obs: Observation) -> Features:
        """The features of ``obs`` (cached by observation identity: observations are frozen)."""
        return self._features.get(obs, self.featurizer.featurize)

    def featurize(self, observations: Sequence[Observation]) -> list[Features]:
        return [self.features_of(o) for o in observations]

    def forward(self, features: Sequence[Features]) -> DOMnetOutput:
        """A training forward (the gradient paths below); acting runs the model itself and never drops words."""
        batch = collate(features)
        if self.word_dropout is not None:
            self.word_dropout.apply(batch)
        return self.model.run(to_tensors(batch))

    def log_probs_from_features(self, features: Sequence[Features], indices: Sequence[ActionIndex]) -> Tensor:
        """[N] log pi_n of encoded actions on already featurised pages (a replay buffer may keep Features)."""
        out = self.forward(features)
        targets = {k: torch.as_tensor(v) for k, v in stack_action_indices(indices, features).items()}
        return action_log_probs(out, targets, torch.tensor([f.is_language for f in features]))

    def log_probs(self, observations: Sequence[Observation], actions: Sequence[Action]) -> Tensor:
        """[N] log pi_n(actions[i] | observations[i]) in one batched forward; raises ActionNotRepresentableError."""
        features = self.featurize(observations)
        indices = [encode_action(a, f) for a, f in zip(actions, features, strict=True)]
        return self.log_probs_from_features(features, indices)

    def log_prob(self, obs: Observation, action: Action) -> Tensor:
        return self.log_probs([obs], [action])[0]

    def episode_log_probs(self, episodes: Sequence[Episode]) -> EpisodeLogProbs:
        """Per-episode summed log-likelihood of the taken actions, all steps in one batched forward.
        Steps DOMnet cannot express (Terminate, typed text not from the goal) are skipped and counted."""
        features, indices, owner, skipped = [], [], [], 0
        for i, episode in enumerate(episodes):
            for step in episode.steps:
                page = self.features_of(step.observation)
                try:
                    indices.append(encode_action(step.action, page))
                except ActionNotRepresentableError:
                    skipped += 1
                    continue
                features.append(page)
                owner.append(i)
        per_step = self.log_probs_from_features(features, indices) if features else torch.zeros(0)
        totals = torch.zeros(len(episodes)).index_add(0, torch.tensor(owner, dtype=torch.long), per_step)
        return EpisodeLogProbs(totals, [owner.count(i) for i in range(len(episodes))], skipped)

    def values(self, observations: Sequence[Observation]) -> Tensor:
        """[N] critic V(s) (differentiable)."""
        return self.forward(self.featurize(observations)).value

    # --- persistence ------------------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str]) -> Path:
        """torch state + both configs in one file (written atomically)."""
        buffer = io.BytesIO()
        torch.save(
            {
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "featurizer": self.featurizer.config.model_dump(),
                "model": self.model.config.model_dump(),
                "state_dict": self.model.state_dict(),
            },
            buffer,
        )
        return atomic_write_bytes(path, buffer.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, greedy: bool = False) -> NeuralPolicy:
        try:
            blob = torch.load(path, map_location="cpu", weights_only=True)
        except (OSError, RuntimeError, EOFError, ValueError, pickle.UnpicklingError) as error:
            raise PolicyLoadError(path, f"not a readable torch checkpoint ({error})") from error
        if not isinstance(blob, dict) or blob.get("format") != CHECKPOINT_FORMAT:
            raise PolicyLoadError(path, f"not a {CHECKPOINT_FORMAT} checkpoint")
        if blob.get("version") != CHECKPOINT_VERSION:
            raise PolicyLoadError(path, f"checkpoint version {blob.get('version')}, expected {CHECKPOINT_VERSION}")
        policy = cls(FeaturizerConfig(**blob["featurizer"]), DOMnetConfig(**blob["model"]), greedy=greedy)
        try:
            policy.model.load_state_dict(blob["state_dict"])
        except RuntimeError as error:
            raise PolicyLoadError(path, f"weights do not fit the stored config ({error})") from error
        return policy
