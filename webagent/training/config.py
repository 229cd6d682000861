"""Every setting of a training run (``TrainConfig``), in one place: ``webagent train`` and the Python API read
their defaults from here. Defaults follow the authors' code unless a field's description says otherwise."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.errors import WebAgentError
from webagent.policies.domnet_config import DOMnetConfig
from webagent.policies.featurizer_config import UtteranceKeys
from webagent.training.step_limits import default_max_steps

Mode = Literal["wge", "bc_rl", "workflow_only"]


class TrainConfig(BaseModel):
    """Every hyperparameter of a run. Defaults follow the authors' code unless the comment says otherwise."""

    model_config = ConfigDict(frozen=True)

    task: str = Field(description="miniwob:NAME, site:path/task.json or a URL")
    mode: Mode = "wge"
    neural_goal: Literal["as_given", "language"] = Field(
        default="as_given", description="'language': DOMnet sees only the utterance (pi_w still uses the fields), "
                                        "as in the paper's email-inbox-nl; the exported policy takes language goals")
    network: DOMnetConfig = Field(default_factory=DOMnetConfig, description="DOMnet's layer widths and inputs "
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
                                         "(paper figure 1). Off by default, as in the authors' released config "
                                         "(docs/training-modes.md says why)")
    critic_weight: float = 1.0
    stop_weight: float = Field(default=1.0, ge=0.0, description="weight of the stop head's cross-entropy in the "
                               "replay and BC losses (0: the stop head does not train)")
    stop_negatives: bool = Field(default=False, description="the stop loss also reads every state of failed "
                                 "training episodes (pi_w's and DOMnet's own) as not done yet: an environment ends "
                                 "an episode once its task is done, so none of them was (docs/real-apps.md: why "
                                 "it is off by default)")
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
    test_episodes: int = Field(default=200, description="the final test's episodes (test-mode seeds)")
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
