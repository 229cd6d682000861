"""DOMnet's layer widths and their named presets: settings only (no torch), so configs, manifests and the CLI can
read them without loading the network."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class DOMnetConfig(BaseModel):
    """Layer widths. The defaults are narrower than the reference code's (text 64, tag 16, tree 4 x 64) where a
    width sets the per-element cost of a forward (benchmarks/results/inference.md). Checkpoints store their widths,
    so a network of other widths loads as it was trained.
    """

    model_config = ConfigDict(frozen=True)

    piece_dim: int = Field(default=48, description="hashed word / 3-gram embedding")
    text_dim: int = 48
    value_dim: int = 32
    tag_dim: int = 16
    class_dim: int = 16
    checked_dim: int = 8
    goal_dim: int = 64
    match_dim: int = 64
    match_index_slots: int = Field(default=20, description="learned per-field-index match vectors, as the reference")
    tree_dim: int = 32
    hidden_dim: int = Field(default=64, description="final element embedding and attention width")
    head_dim: int = Field(default=64, description="action-kind and typed-value query per element")
    max_span_tokens: int = Field(default=12, description="longest utterance span DOMnet can type")
    history_dim: int = Field(default=16, description="the episode-so-far vector")
    read_history: bool = Field(default=True, description="False: the history inputs are read as zeros (an "
                                                         "ablation: the page alone, as DOMnet 4 saw it)")
    read_instruction: bool = Field(default=False, description="the kind and stop heads also read the mean of "
                                   "all goal units, whatever the page-queried goal attention settles on (the verb "
                                   "of 'Delete X' as well as X)")
    instruction_query: bool = Field(default=False, description="with read_instruction: the instruction is the goal "
                                    "units weighted by one learned, page-independent attention (it can settle on "
                                    "the verb rather than average it with the title), and element selection reads "
                                    "it too: 'Delete X' and 'Complete X' act on different parts of X's row")


# Named width presets for `webagent train --network`: the defaults, and DOMnet 2's wider ones (docs/training-modes.md
# compares the two).
NETWORKS: dict[str, DOMnetConfig] = {
    "narrow": DOMnetConfig(),
    "wide": DOMnetConfig(piece_dim=64, text_dim=64, tree_dim=64, hidden_dim=128, head_dim=96),
}
