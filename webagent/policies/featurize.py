"""Observation -> fixed-dtype numpy arrays for DOMnet (numpy only, no torch).

The torch-free runtime reuses the featurisation modules unchanged, so everything the network consumes is defined
by them: the input array names (``INPUT_NAMES``) and how a page becomes arrays (``Featurizer``) and several pages a
padded batch (``collate``) here; the settings in ``featurizer_config``, tree and spatial neighbours in
``page_structure``, goal units and goal matching in ``goal_units``; ``action_coding`` maps actions to network
coordinates and back.

What the network sees per page:
- the *embedded elements* are the page's leaf elements in document (tree pre-) order, text pseudo-elements (``t``)
  included: they are read (text, neighbours, goal matching) but masked out as targets (``target_mask``). Pre-order
  makes every subtree a contiguous run of elements, so tree neighbours are given as [start, end) runs;
- the *goal units* are the goal fields (structured goal: key tokens + value tokens) or the utterance tokens
  (language goal, when the goal has no fields), optionally keyed by their word shape (UTTERANCE_SHAPES);
- the *order* flags of each element among the elements of its kind (first, last, least and greatest quantity;
  ``page_structure.ORDER_NAMES``): what a goal that picks by place or by rank needs and no element shows alone;
- the *history*: per element, which kinds of action the episode has already taken on it and whether it was the
  last target (``acted``); per page, the last action's kind, how many actions were taken and how many of each kind
  (``history``). Whether a task is done, and what comes next, often shows in what was done rather than in the
  page: "add X" is done once Enter was pressed, not whenever an input holds X.

Text is tokenised with core's tokenizer and hashed, since no pretrained vectors can be downloaded here: each word
gives one word bucket plus the buckets of its character 3-grams (fastText style, with ``<`` ``>`` word boundaries).
An unseen name or password still shares 3-gram buckets with the same string elsewhere on the page or in the goal,
so its embedding is matchable; explicit goal-match features (``match``, see MATCH_CHANNELS) carry exact and
substring matches regardless, plus matches against id/class names and, with WordNet, synonyms.
Hashing is crc32, stable across processes (Python's ``hash`` is salted per process).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from webagent.core.actions import ELEMENT_ACTIONS
from webagent.core.dom import DOMElement
from webagent.core.goal import Goal, token_spans
from webagent.core.observation import Observation, PastAction
from webagent.policies.featurizer_config import FeaturizationError, FeaturizerConfig
from webagent.policies.goal_units import MATCH_CHANNELS, goal_units, goal_view, instruction_readings, match_features, \
    utterance_shapes
from webagent.policies.page_structure import ORDER_NAMES, TREE_DEPTHS, order_flags, preorder_leaf_index, \
    spatial_neighbours, tree_spans
from webagent.policies.wordnet import candidate_dirs, find_wordnet, open_wordnet

# Per-element scalar flags, in this order.
FLAG_NAMES: tuple[str, ...] = ("has_value", "has_text", "focused", "tampered", "is_text")

# The kinds of action the history tells apart (a Press is one kind whatever its key).
HISTORY_KINDS: tuple[str, ...] = tuple(cls.model_fields["kind"].default for cls in ELEMENT_ACTIONS)
# Past actions counted one by one before they share the last bucket ("4 or more").
HISTORY_COUNT_BUCKETS = 5
HISTORY_KIND_CAP = 3  # per-kind counts are min(count, cap) / cap
# history: [last kind one-hot (kinds, none); number of actions one-hot (0 .. buckets-1+); per-kind counts]
HISTORY_WIDTH = len(HISTORY_KINDS) + 1 + HISTORY_COUNT_BUCKETS + len(HISTORY_KINDS)
ACTED_WIDTH = len(HISTORY_KINDS) + 1  # acted: [kinds taken on the element; it was the last target]

# Network input names, in the order DOMnet.forward and an exported ONNX graph take them. Networks exported before
# DOMnet read the history take the first ones only (PAGE_INPUT_NAMES), those before it read the order flags the
# first ones and the history (HISTORY_INPUT_NAMES), and each is fed just those.
PAGE_INPUT_NAMES: tuple[str, ...] = (
    "text_pieces", "value_pieces", "tag_ids", "class_ids", "checked_ids", "flags", "geometry", "colors",
    "element_mask", "target_mask", "typeable_mask", "spatial_idx", "spatial_mask", "tree_spans",
    "unit_key_pieces", "unit_value_pieces", "unit_mask", "match", "goal_is_language",
)
HISTORY_INPUT_NAMES: tuple[str, ...] = (*PAGE_INPUT_NAMES, "acted", "history")
INPUT_NAMES: tuple[str, ...] = (*HISTORY_INPUT_NAMES, "order")
# The network outputs ``decode_action`` reads, by whether the goal is language. An exported policy's graph keeps
# only these for its goal kind: ONNX Runtime runs every node of a graph whatever is fetched, and the other typed
# value head and the critic are about 14% of a forward at 200 elements.
DECODE_OUTPUTS: dict[bool, tuple[str, ...]] = {
    False: ("element_logp", "type_logp", "field_logp"),
    True: ("element_logp", "type_logp", "span_logp"),
}


@dataclass(frozen=True)
class Features:
    """One page's arrays (unbatched; ``collate`` adds the batch axis) plus what decoding needs."""

    arrays: dict[str, np.ndarray]
    refs: np.ndarray  # [E] element ref of each embedded element
    goal: Goal
    unit_texts: tuple[str, ...]  # field values (structured) or utterance tokens as written (language)
    token_char_spans: tuple[tuple[int, int], ...]  # language goals: char span of each unit in the utterance

    @property
    def n_elements(self) -> int:
        return int(self.refs.shape[0])

    @property
    def n_units(self) -> int:
        return len(self.unit_texts)

    @property
    def is_language(self) -> bool:
        return bool(self.arrays["goal_is_language"])

    def index_of(self, ref: int) -> int | None:
        hits = np.flatnonzero(self.refs == ref)
        return int(hits[0]) if hits.size else None

    def tree_neighbour_mask(self, depth: int) -> np.ndarray:
        """[E, E] bool: e and e' have a least common ancestor of depth >= ``depth`` (self included when deep enough)."""
        spans = self.arrays["tree_spans"][:, TREE_DEPTHS.index(depth)]
        others = np.arange(self.n_elements)[None, :]
        return (spans[:, :1] <= others) & (others < spans[:, 1:])


# ----------------------------------------------------------------------------------------------------------------
# Hashed pieces


def _bucket(piece: str, n_buckets: int) -> int:
    return zlib.crc32(piece.encode("utf-8")) % (n_buckets - 1) + 1


@lru_cache(maxsize=65536)
def text_pieces(text: str, n_buckets: int, max_pieces: int) -> tuple[int, ...]:
    """Hashed word buckets of ``text``'s tokens, then their character 3-gram buckets, capped at ``max_pieces``."""
    words = [text[a:b].lower() for a, b in token_spans(text)]
    word_ids = [_bucket("w:" + w, n_buckets) for w in words]
    gram_ids = []
    for w in words:
        marked = f"<{w}>"
        gram_ids.extend(_bucket("g:" + marked[i : i + 3], n_buckets) for i in range(len(marked) - 2))
    return tuple((word_ids + gram_ids)[:max_pieces])


def _pad_rows(rows: Sequence[Sequence[int]], min_width: int = 1) -> np.ndarray:
    width = max([len(r) for r in rows] + [min_width])
    out = np.zeros((len(rows), width), dtype=np.int64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


# ----------------------------------------------------------------------------------------------------------------
# The featurizer


class Featurizer:
    def __init__(self, config: FeaturizerConfig | None = None) -> None:
        config = config or FeaturizerConfig()
        if config.goal_view == "auto":
            raise FeaturizationError("goal_view 'auto' is for a training run to resolve from the task's goals "
                                     "(webagent.training.task_probe); a featurizer needs 'as_given' or 'language'")
        folder = find_wordnet() if config.synonyms != "none" else None
        if config.synonyms == "wordnet" and folder is None:
            raise FeaturizationError(
                "this policy matches goal words to their synonyms with WordNet, and no WordNet database was found "
                f"(looked in {', '.join(str(d) for d in candidate_dirs())}). Install one: `apt install wordnet-base`, "
                "or `python -m nltk.downloader wordnet`, or point $WEBAGENT_WORDNET at a WordNet dict folder"
            )
        if config.synonyms == "auto":
            config = config.model_copy(update={"synonyms": "wordnet" if folder is not None else "none"})
        self.config = config
        self.wordnet = open_wordnet(folder) if folder is not None else None
        self._vocabulary = frozenset(config.instruction_words)

    def _pieces(self, text: str) -> tuple[int, ...]:
        return text_pieces(text, self.config.text_buckets, self.config.max_text_pieces)

    def _readings(self, goal: Goal, unit_texts: list[str]) -> Sequence[str]:
        """What each goal unit's word pieces are made of (``FeaturizerConfig.instruction_words``)."""
        if goal.kind == "structured" or not self._vocabulary or self.wordnet is None:
            return unit_texts
        return instruction_readings(goal.utterance or "", self._vocabulary, self.wordnet)[: len(unit_texts)]

    def _key_pieces(self, goal: Goal, keys: list[str], spans: list[tuple[int, int]], match: np.ndarray
                    ) -> list[tuple[int, ...]]:
        """Field names for a structured goal; for a language goal its tokens' word shapes (or nothing)."""
        if goal.kind == "structured" or self.config.utterance_keys == "none":
            return [self._pieces(k) for k in keys]
        on_page = match[:, :, MATCH_CHANNELS.index("text_mentions_unit")].any(axis=0)
        shapes = utterance_shapes(goal.utterance or "", spans, on_page, self.wordnet)
        return [tuple(_bucket("s:" + s, self.config.text_buckets) for s in shape) for shape in shapes]

    def _leaves(self, obs: Observation) -> tuple[np.ndarray, list[DOMElement]]:
        index = preorder_leaf_index(obs)
        if index.size > self.config.max_elements:
            if self.config.on_overflow == "error":
                raise FeaturizationError(
                    f"{obs.url or 'page'}: {index.size} leaf elements > max_elements={self.config.max_elements}"
                )
            index = index[: self.config.max_elements]
        return index, [obs.elements[i] for i in index]

    def featurize(self, obs: Observation) -> Features:
        cfg = self.config
        leaf_index, leaves = self._leaves(obs)
        goal = goal_view(obs.goal, cfg)
        keys, unit_texts, spans = goal_units(goal, cfg)
        spatial_idx, spatial_mask = spatial_neighbours(leaf_index, obs, cfg)
        match = match_features(leaves, unit_texts, self.wordnet, goal.utterance or "", spans)
        scale = cfg.position_scale
        arrays: dict[str, np.ndarray] = {
            "text_pieces": _pad_rows([self._pieces(e.text) for e in leaves]),
            "value_pieces": _pad_rows([self._pieces(e.value or "") for e in leaves]),
            "tag_ids": np.array([_bucket("t:" + e.tag, cfg.tag_buckets) for e in leaves], dtype=np.int64),
            "class_ids": _pad_rows([[_bucket("c:" + c, cfg.class_buckets) for c in e.classes[: cfg.max_classes]]
                                    for e in leaves]),
            "checked_ids": np.array([0 if e.checked is None else 1 + int(e.checked) for e in leaves], dtype=np.int64),
            "flags": np.array([[bool(e.value), bool(e.text.strip()), e.focused, e.tampered, e.is_text]
                               for e in leaves], dtype=np.float32).reshape(-1, len(FLAG_NAMES)),
            "geometry": np.array([[e.left / scale, e.top / scale, e.width / scale, e.height / scale]
                                  for e in leaves], dtype=np.float32).reshape(-1, 4),
            "colors": np.array([e.fg_color + e.bg_color for e in leaves], dtype=np.float32).reshape(-1, 8),
            "element_mask": np.ones(len(leaves), dtype=bool),
            "target_mask": np.array([not e.is_text for e in leaves], dtype=bool),
            "typeable_mask": np.array([e.is_typeable for e in leaves], dtype=bool),
            "spatial_idx": spatial_idx,
            "spatial_mask": spatial_mask,
            "tree_spans": tree_spans(leaves, obs),
            "unit_key_pieces": _pad_rows(self._key_pieces(goal, keys, spans, match)),
            "unit_value_pieces": _pad_rows([self._pieces(t) for t in self._readings(goal, unit_texts)]),
            "unit_mask": np.ones(len(unit_texts), dtype=bool),
            "match": match,
            "goal_is_language": np.array(goal.kind == "language"),
            **history_arrays(leaves, obs.history),
            "order": order_flags(leaves).reshape(-1, len(ORDER_NAMES)),
        }
        return Features(
            arrays=arrays,
            refs=np.array([e.ref for e in leaves], dtype=np.int64),
            goal=goal,
            unit_texts=tuple(unit_texts),
            token_char_spans=tuple(spans),
        )


def history_arrays(leaves: Sequence[DOMElement], history: Sequence[PastAction]) -> dict[str, np.ndarray]:
    """``acted`` [E, ACTED_WIDTH] and ``history`` [HISTORY_WIDTH] of an episode's earlier actions (refs are stable
    for the life of an element, so an element keeps its marks while it stays on the page)."""
    kinds = [HISTORY_KINDS.index(a.kind) for a in history if a.kind in HISTORY_KINDS]
    refs = [a.ref for a in history if a.kind in HISTORY_KINDS]
    row = {e.ref: i for i, e in enumerate(leaves)}
    acted = np.zeros((len(leaves), ACTED_WIDTH), dtype=np.float32)
    for kind, ref in zip(kinds, refs):
        if ref in row:
            acted[row[ref], kind] = 1.0
    if refs and refs[-1] in row:
        acted[row[refs[-1]], -1] = 1.0
    n_kinds = len(HISTORY_KINDS)
    summary = np.zeros(HISTORY_WIDTH, dtype=np.float32)
    summary[kinds[-1] if kinds else n_kinds] = 1.0
    summary[n_kinds + 1 + min(len(kinds), HISTORY_COUNT_BUCKETS - 1)] = 1.0
    counts = np.bincount(np.array(kinds, dtype=np.int64), minlength=n_kinds)[:n_kinds]
    summary[n_kinds + 1 + HISTORY_COUNT_BUCKETS:] = np.minimum(counts, HISTORY_KIND_CAP) / HISTORY_KIND_CAP
    return {"acted": acted, "history": summary}


# ----------------------------------------------------------------------------------------------------------------
# Batching

def collate(features: Sequence[Features]) -> dict[str, np.ndarray]:
    """Pad pages to common sizes and stack them: arrays [B, ...]. Padded elements/units are masked out
    (``element_mask``/``target_mask``/``unit_mask`` False, empty tree spans [0, 0), zero pieces). Every padded axis is
    at least 1 long, so an exported graph never sees an empty dimension."""
    if not features:
        raise FeaturizationError("collate: no pages to batch")
    batch: dict[str, np.ndarray] = {}
    for name in INPUT_NAMES:
        parts = [f.arrays[name] for f in features]
        shape = [max([p.shape[d] for p in parts] + [1]) for d in range(parts[0].ndim)]
        out = np.zeros((len(parts), *shape), dtype=parts[0].dtype)
        for b, p in enumerate(parts):
            out[(b, *[slice(0, s) for s in p.shape])] = p
        batch[name] = out
    return batch
