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
from webagent.policies.domnet import DOMNET_VERSION, DOMnet, DOMnetConfig, DOMnetOutput, action_log_probs, to_tensors
from webagent.policies.action_coding import (
    CONTINUE,
    STOP,
    STOP_THRESHOLD,
    ActionIndex,
    ActionNotRepresentableError,
    decode_action,
    encode_action,
    on_target_leaf,
    stack_action_indices,
)
from webagent.policies.featurize import Features, Featurizer, collate
from webagent.policies.featurizer_config import FeaturizerConfig
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.page_structure import ORDER_NAMES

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
class StateScores:
    """One training forward's log-likelihoods (differentiable): ``actions`` [A], log pi_n(a | s) of each page's
    action where it has one; ``stop`` [S], log p(label | s) of each page's stop label where it has one."""

    actions: Tensor
    stop: Tensor


@dataclass(frozen=True)
class EpisodeLogProbs:
    """``log_probs[i]``: sum of log pi_n(a_t | s_t) over episode i's representable steps (differentiable).
    ``steps[i]`` counts them; ``skipped`` counts steps left out (Terminate, or text not from the goal).
    ``stop_log_probs`` [S]: log p(label | s) of the stop head on the episodes' labelled states (empty unless
    asked for; see ``stop_labels``)."""

    log_probs: Tensor
    steps: list[int]
    skipped: int
    stop_log_probs: Tensor


def stop_labels(observations: Sequence[Observation], final: Observation | None, succeeded: bool
                ) -> list[tuple[Observation, int]]:
    """The stop head's training states of one demo or episode: every state before an action is CONTINUE (the goal
    is not done yet, or the action would not have been needed), and the state after the last action is STOP
    when the episode succeeded. A failed episode's final state is left out: nothing says what it lacked."""
    labelled = [(obs, CONTINUE) for obs in observations]
    if succeeded and final is not None:
        labelled.append((final, STOP))
    return labelled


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

    def score_states(self, features: Sequence[Features], indices: Sequence[ActionIndex | None],
                     stop: Sequence[int | None] | None = None) -> StateScores:
        """One training forward over ``features``: log pi_n of ``indices[i]`` on page i (None: no action scored
        there, such as a final state) and log p(``stop[i]`` | page i) of the stop head (None or no ``stop``: not
        scored), so actions and termination learn from the same batch."""
        out = self.forward(features)
        acted = [i for i, index in enumerate(indices) if index is not None]
        if acted:
            pages = [features[i] for i in acted]
            stacked = stack_action_indices([indices[i] for i in acted], pages)  # type: ignore[misc]
            targets = {k: torch.as_tensor(v) for k, v in stacked.items()}
            actions = action_log_probs(out, targets, torch.tensor([p.is_language for p in pages]),
                                       rows=torch.tensor(acted, dtype=torch.long))
        else:
            actions = torch.zeros(0)
        labelled = [i for i, label in enumerate(stop or ()) if label is not None]
        rows = torch.tensor(labelled, dtype=torch.long)
        labels = torch.tensor([stop[i] for i in labelled], dtype=torch.long)  # type: ignore[index]
        return StateScores(actions, out.stop_logp[rows, labels])

    def log_probs_from_features(self, features: Sequence[Features], indices: Sequence[ActionIndex]) -> Tensor:
        """[N] log pi_n of encoded actions on already featurised pages (a replay buffer may keep Features)."""
        return self.score_states(features, indices).actions

    def log_probs(self, observations: Sequence[Observation], actions: Sequence[Action]) -> Tensor:
        """[N] log pi_n(actions[i] | observations[i]) in one batched forward; raises ActionNotRepresentableError."""
        features = self.featurize(observations)
        indices = [encode_action(a, f) for a, f in zip(actions, features, strict=True)]
        return self.log_probs_from_features(features, indices)

    def log_prob(self, obs: Observation, action: Action) -> Tensor:
        return self.log_probs([obs], [action])[0]

    def encode_steps(self, observations: Sequence[Observation], actions: Sequence[object]
                     ) -> list[tuple[Features, ActionIndex | None]]:
        """Each state's features and the action taken there in network coordinates: None past the last action
        (a final state) and for an action DOMnet cannot express (Terminate, a demo's Unresolved step, typed text
        not from the goal), which training then leaves out."""
        out: list[tuple[Features, ActionIndex | None]] = []
        for k, obs in enumerate(observations):
            page = self.features_of(obs)
            try:
                index = encode_action(on_target_leaf(actions[k], obs), page) if k < len(actions) else None  # type: ignore[arg-type]
            except ActionNotRepresentableError:
                index = None
            out.append((page, index))
        return out

    def episode_log_probs(self, episodes: Sequence[Episode], with_stop: bool = False) -> EpisodeLogProbs:
        """Per-episode summed log-likelihood of the taken actions, all steps in one batched forward.
        Steps DOMnet cannot express (Terminate, typed text not from the goal) are skipped and counted.
        ``with_stop``: the same forward also scores the stop head on each episode's ``stop_labels`` states."""
        features: list[Features] = []
        indices: list[ActionIndex | None] = []
        labels: list[int | None] = []
        owner: list[int] = []  # the episode of each scored action
        skipped = 0
        for i, episode in enumerate(episodes):
            states = stop_labels([s.observation for s in episode.steps], episode.final_observation, episode.success)
            encoded = self.encode_steps([obs for obs, _ in states], episode.actions)
            for (page, index), (_, label) in zip(encoded, states, strict=True):
                if index is not None:
                    owner.append(i)
                if index is not None or with_stop:
                    features.append(page)
                    indices.append(index)
                    labels.append(label if with_stop else None)
            skipped += sum(index is None for _, index in encoded[: len(episode.steps)])
        if not features:
            return EpisodeLogProbs(torch.zeros(len(episodes)), [0] * len(episodes), skipped, torch.zeros(0))
        scores = self.score_states(features, indices, labels)
        totals = torch.zeros(len(episodes)).index_add(0, torch.tensor(owner, dtype=torch.long), scores.actions)
        return EpisodeLogProbs(totals, [owner.count(i) for i in range(len(episodes))], skipped, scores.stop)

    def unfinished_stop_log_probs(self, episodes: Sequence[Episode]) -> Tensor:
        """[S] log p(CONTINUE | s) of the stop head on the states of failed episodes (final pages included) where
        it would stop now: environments end an episode once its task is done, so none of a failed episode's
        states was done, and these are the pages where a run stops early (after a wrong first click, when one
        click is how several goals end). Only the states it gets wrong count (hard negatives): failed episodes
        far outnumber successes, and every one of their states as "continue" would teach the head never to stop.
        Pages before the first action are left out, as the head is never asked there (``stop_probability``)."""
        pages = [self.features_of(obs) for episode in episodes if not episode.success
                 for obs in episode.states() if obs.history]
        if not pages:
            return torch.zeros(0)
        scores = self.score_states(pages, [None] * len(pages), [CONTINUE] * len(pages)).stop
        return scores[scores < float(np.log(1.0 - STOP_THRESHOLD))]

    def stop_probabilities(self, observations: Sequence[Observation]) -> np.ndarray:
        """[N] p(the goal is done) of the stop head on each observation (no gradient; batched), 0 on a page before
        the episode's first action as ``action_coding.stop_probability`` says."""
        if not observations:
            return np.zeros(0)
        with torch.no_grad():
            stop_logp = self.model.run(to_tensors(collate(self.featurize(observations)))).stop_logp
        acted = np.array([bool(obs.history) for obs in observations])
        return stop_logp[:, STOP].exp().numpy().astype(np.float64) * acted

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
                "domnet": DOMNET_VERSION,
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
        if blob.get("domnet") in (5, 6, 7, 8, 9):  # DOMnet 6 to 10 only appended goal-match channels and inputs
            config = DOMnetConfig(**blob["model"])
            state = widen_match_channels(blob["state_dict"], config)
            if blob["domnet"] < 7:
                state = widen_base(state, config, ORDER_NAMES)
            blob = {**blob, "domnet": DOMNET_VERSION, "state_dict": state}
        if blob.get("domnet") != DOMNET_VERSION:  # checkpoints before DOMnet 4 did not say
            raise PolicyLoadError(path, f"a DOMnet {blob.get('domnet', '3 or older')} network; this webagent's is "
                                        f"DOMnet {DOMNET_VERSION} (every action kind, a stop head, the "
                                        "episode's history, date-picker matching, order flags, colours, affixes), "
                                        "and the weights do not carry over: retrain it, or export it with the "
                                        "webagent that trained it")
        policy = cls(FeaturizerConfig(**blob["featurizer"]), DOMnetConfig(**blob["model"]), greedy=greedy)
        try:
            policy.model.load_state_dict(blob["state_dict"])
        except RuntimeError as error:
            raise PolicyLoadError(path, f"weights do not fit the stored config ({error})") from error
        return policy


def widen_base(state: dict[str, Tensor], config: DOMnetConfig, appended: Sequence[str]) -> dict[str, Tensor]:
    """A state dict of a DOMnet whose base element embedding ended before ``appended`` (per-element inputs added
    at its end since), with zero weights for them: the layers reading the aligned embedding (the base, then the
    goal match) get zero columns where the new inputs sit, so the network computes what it did."""
    weight = state.get("neighbour_affine.weight")
    if weight is None:
        return state  # not a DOMnet's state: load_state_dict says what is wrong
    at = weight.shape[1] - config.match_dim  # the old base width: where the appended inputs go
    out = dict(state)
    for name in ("neighbour_affine.weight", "element_proj.weight"):
        w = state[name]
        out[name] = torch.cat([w[:, :at], w.new_zeros((w.shape[0], len(appended))), w[:, at:]], dim=1)
    return out


def widen_match_channels(state: dict[str, Tensor], config: DOMnetConfig) -> dict[str, Tensor]:
    """A state dict of a DOMnet with fewer goal-match channels, with zero weights for the ones appended since
    (MATCH_CHANNELS only grows at its end): the network computes what it did (a new channel adds nothing until
    training moves its weights), so older runs still resume, export and fine-tune."""
    index, weight = state.get("match_index"), state.get("match_proj.weight")
    if index is None or weight is None:
        return state  # not a DOMnet's state: load_state_dict says what is wrong
    n_old, n_new = index.shape[0], len(MATCH_CHANNELS) - index.shape[0]
    units, slots = weight.split([n_old * config.goal_dim, config.match_dim], dim=1)
    return {**state, "match_index": torch.cat([index, index.new_zeros((n_new, *index.shape[1:]))]),
            "match_proj.weight": torch.cat([units, units.new_zeros((units.shape[0], n_new * config.goal_dim)), slots],
                                           dim=1)}
