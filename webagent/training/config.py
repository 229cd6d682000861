"""Every setting of a training run (``TrainConfig``), in one place: ``webagent train`` and the Python API read
their defaults from here, and the nested parts (induction, pi_w, the featurizer, DOMnet, seeds) are the configs
those layers take themselves. Defaults follow the authors' code unless a field's description says otherwise."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from webagent.core.errors import WebAgentError
from webagent.policies.domnet_config import DOMnetConfig
from webagent.policies.featurizer_config import FeaturizerConfig
from webagent.workflows.induction_config import InductionConfig, WorkflowPolicyConfig

Mode = Literal["wge", "bc_rl", "workflow_only"]
SelectBy = Literal["auto", "success", "stopped"]  # TrainConfig.select_by


class SeedConfig(BaseModel):
    """Where each split's episode seeds start (so training, validation and test never share an episode), and the
    streams of the run seed that its random draws come from."""

    model_config = ConfigDict(frozen=True)

    train0: int = Field(default=0, description="training episodes use seeds from here up (train-mode goals)")
    validation0: int = Field(default=1_000_000, description="validation replays the same eval_episodes seeds "
                             "from here at every evaluation, so evaluations compare")
    test0: int = Field(default=2_000_000, description="the final test's seeds (test-mode goals)")
    replay_stream: int = Field(default=7, description="replay sampling and BC batches")
    dropout_stream: int = Field(default=11, description="word dropout")


class TrainConfig(BaseModel):
    """Every hyperparameter of a run. Defaults follow the authors' code unless the comment says otherwise."""

    model_config = ConfigDict(frozen=True)

    task: str = Field(description="miniwob:NAME, site:path/task.json or a URL")
    mode: Mode = "wge"
    network: DOMnetConfig = Field(default_factory=DOMnetConfig, description="DOMnet's layer widths and inputs "
                                  "(webagent.policies.domnet_config.NETWORKS has the named presets)")
    featurizer: FeaturizerConfig = Field(default_factory=lambda: FeaturizerConfig(goal_view="auto"),
                                         description="what DOMnet is shown: goal_view 'language' = the utterance "
                                         "alone (pi_w still uses the fields), as in the paper's email-inbox-nl, and "
                                         "the exported policy then takes goals in words; 'auto' = 'language' when "
                                         "the task's test goals carry no fields (training/task_probe.py)")
    induction: InductionConfig = Field(default_factory=InductionConfig)
    workflow: WorkflowPolicyConfig = Field(default_factory=WorkflowPolicyConfig, description="pi_w (paper "
                                           "section 4)")
    seeds: SeedConfig = Field(default_factory=SeedConfig)
    seed: int = Field(default=0, description="the run seed: DOMnet's initial weights and each of SeedConfig's "
                      "streams")
    pages: int = Field(default=4, ge=1, description="parallel pages (authors: 6 browsers; 4 suit a 2-core machine)")
    max_steps: int | None = Field(default=None, description="episode step limit; None = from the demos: the "
                                     "actions the longest one takes, with headroom (training/step_limits.py)")
    # budgets: whichever is reached first ends training
    max_control_steps: int = 50_000
    max_episodes: int | None = Field(default=None, description="training episodes (pi_w + DOMnet), not evaluation")
    max_minutes: float | None = None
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
                                         "(paper figure 1). Off by default, as in the authors' released config "
                                         "(docs/training-modes.md says why)")
    critic_weight: float = 1.0
    stop_weight: float = Field(default=1.0, ge=0.0, description="weight of the stop head's cross-entropy in the "
                               "replay and BC losses (0: the stop head does not train)")
    stop_negatives: bool = Field(default=False, description="the stop loss also reads every state of failed "
                                 "training episodes (pi_w's and DOMnet's own) as not done yet: an environment ends "
                                 "an episode once its task is done, so none of them was (docs/real-apps.md: why "
                                 "it is off by default)")
    instruction_backoff: bool = Field(default=True, description="a network that reads goals in words also reads "
                                      "a word the training instructions never used as the ones WordNet relates "
                                      "it to (FeaturizerConfig.instruction_words, filled from the task's goals)")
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
    select_by: SelectBy = Field(
        default="auto", description="what validation scores to pick the best network: 'success' = task success "
        "(a win counted at its reward up to 1: partial credit stays partial); "
        "'stopped' = success only where the stop head also says done on the page where the task got done (what a "
        "run without a success check of its own does); 'auto' = 'stopped' for tasks whose pages do not end their "
        "own episodes (a site spec or a URL), 'success' for MiniWoB++, whose pages do")
    early_stop_success: float = 1.0
    plateau_patience: int | None = Field(default=25, ge=1, description="stop when this many validations in a "
                                         "row have not beaten the best one (None: only the budgets and "
                                         "early_stop_success end training)")
    test_episodes: int = Field(default=200, description="the final test's episodes (test-mode seeds)")
    checkpoint_every: int = 20
    torch_threads: int = 1


class TrainError(WebAgentError, ValueError):
    """A run that cannot start: no demos for a mode that needs them, a checkpoint of another run..."""


def with_settings(config: TrainConfig, settings: Sequence[str]) -> TrainConfig:
    """``config`` with each ``KEY=VALUE`` of ``settings`` set, in order: KEY is a field or a dotted path into a
    nested config (``induction.size_prior=0``), VALUE is JSON (a number, true/false, null, a list) or else a
    string. Raises TrainError naming the setting for an unknown key or a value its field refuses."""
    data = config.model_dump()
    for setting in settings:
        key, equals, raw = setting.partition("=")
        if not equals or not key.strip():
            raise TrainError(f"setting {setting!r}: write KEY=VALUE, e.g. induction.size_prior=0")
        *parents, leaf = key.strip().split(".")
        node = _nested(data, parents, key)
        if leaf not in node:
            raise TrainError(f"setting {key}: no such setting (here: {', '.join(sorted(node))})")
        try:
            node[leaf] = json.loads(raw)
        except json.JSONDecodeError:
            node[leaf] = raw
    try:
        return TrainConfig.model_validate(data)
    except ValidationError as error:
        raise TrainError("; ".join(f"setting {'.'.join(map(str, e['loc']))}: {e['msg']}"
                                   for e in error.errors())) from None


def _nested(data: dict[str, Any], parents: Sequence[str], key: str) -> dict[str, Any]:
    node = data
    for depth, part in enumerate(parents):
        if not isinstance(node.get(part), dict):
            nested = sorted(name for name, value in node.items() if isinstance(value, dict))
            raise TrainError(f"setting {key}: {'.'.join(parents[:depth + 1])} is not a nested config (those "
                             f"are: {', '.join(nested) or 'none'})")
        node = node[part]
    return node
