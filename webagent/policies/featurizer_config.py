"""The featurizer's settings (stored in a policy manifest, so training and runtime featurise identically) and its
error type: the bottom of the featurisation modules, which all read them."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.errors import WebAgentError

UtteranceKeys = Literal["none", "shape"]  # FeaturizerConfig.utterance_keys
GoalView = Literal["auto", "as_given", "language"]  # FeaturizerConfig.goal_view


class FeaturizationError(WebAgentError):
    """An observation the featurizer cannot turn into arrays (too many elements, a cycle in parent refs...)."""



class FeaturizerConfig(BaseModel):
    """Vocabulary sizes and caps; stored in a policy manifest so training and runtime featurise identically."""

    model_config = ConfigDict(frozen=True)

    text_buckets: int = Field(default=8192, ge=2, description="hash buckets for word and 3-gram pieces; 0 = padding")
    tag_buckets: int = Field(default=128, ge=2)
    class_buckets: int = Field(default=512, ge=2)
    max_text_pieces: int = Field(default=32, ge=1, description="pieces kept per string; words first, then 3-grams")
    max_classes: int = Field(default=4, ge=1, description="classes kept per element")
    max_spatial_neighbours: int = Field(default=16, ge=1, description="nearest ones kept")
    spatial_neighbours_need_text: bool = Field(default=True, description="the reference code pools only texty ones")
    position_scale: float = Field(default=160.0, gt=0, le=1e6,
                                  description="pixels -> features (the task area is 160 wide); bounded so a stored "
                                              "value is read back as written (an integer past 2**53 is not)")
    max_elements: int = Field(default=1024, ge=1, description="leaf elements kept per page")
    max_goal_units: int = Field(default=64, ge=1, description="goal fields or utterance tokens kept")
    on_overflow: Literal["error", "truncate"] = Field(
        default="error", description="more elements/units than the caps: raise, or keep the first ones in order"
    )
    goal_view: GoalView = Field(
        default="as_given",
        description="'language': the network sees only the utterance even when fields are known (the paper's "
                    "email-inbox-nl setting: pi_w explores with fields, DOMnet learns from words alone). 'auto' "
                    "(a training run's default) is resolved before DOMnet is made: 'language' when the task's "
                    "test goals carry no fields, else 'as_given'; a Featurizer takes only the resolved value",
    )
    synonyms: Literal["auto", "wordnet", "none"] = Field(
        default="auto",
        description="the similar_to_unit channel: 'wordnet' needs a WordNet database (webagent.policies.wordnet "
                    "says where it looks), 'none' leaves it zero, 'auto' becomes one of the two when a Featurizer "
                    "is made, and the resolved value is what a checkpoint or manifest stores",
    )
    instruction_words: tuple[str, ...] = Field(
        default=(),
        description="the words of the training goals' instructions (lower-cased utterance words outside field "
                    "values and quotes). With WordNet, a word of an utterance outside quotes that is none of them "
                    "is read as the ones WordNet relates it to ('erase' as 'delete'), so a phrasing with a verb "
                    "training never used reads through the verbs it did. Empty: every word reads as itself. A "
                    "training run on language goals fills it (TrainConfig.instruction_backoff)",
    )
    utterance_keys: UtteranceKeys = Field(
        default="none",
        description="the key of an utterance token's unit: 'none' = empty; 'shape' = its UTTERANCE_SHAPES (case, "
                    "sentence-initial, quoted, known word, on the page). They help on some tasks and hurt on others "
                    "(docs/word-shapes.md), so a training run chooses (TrainConfig.featurizer)",
    )
