"""Observation -> fixed-dtype numpy arrays for DOMnet, and the action <-> index mapping (numpy only, no torch).

The torch-free runtime reuses this module unchanged, so everything the network consumes or produces is defined
here: the input array names (``INPUT_NAMES``), how a page becomes arrays (``Featurizer``), how several pages are
padded into a batch (``collate``), and how a sampled index becomes a core ``Action`` again (``decode_action``).

What the network sees per page:
- the *embedded elements* are the page's leaf elements in document (tree pre-) order, text pseudo-elements (``t``)
  included: they are read (text, neighbours, goal matching) but masked out as targets (``target_mask``). Pre-order
  makes every subtree a contiguous run of elements, so tree neighbours are given as [start, end) runs;
- the *goal units* are the goal fields (structured goal: key tokens + value tokens) or the utterance tokens
  (language goal, when the goal has no fields), optionally keyed by their word shape (UTTERANCE_SHAPES).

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
from typing import Literal, NamedTuple, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from webagent.core.actions import Action, Click, Terminate, Type
from webagent.core.dom import DOMElement
from webagent.core.errors import WebAgentError
from webagent.core.goal import Goal, token_spans
from webagent.core.observation import Observation
from webagent.policies.wordnet import WordNet, candidate_dirs, find_wordnet, open_wordnet
from webagent.workflows.scene import class_words, normalize_text, scene_of

# Tree neighbours are grouped by the depth of the least common ancestor (root depth 1), as in the paper.
TREE_DEPTHS: tuple[int, ...] = (3, 4, 5, 6)
# Per-element scalar flags, in this order.
FLAG_NAMES: tuple[str, ...] = ("has_value", "has_text", "focused", "tampered", "is_text")
# Goal-match channels of ``match[e, u, c]``.
MATCH_CHANNELS: tuple[str, ...] = (
    "unit_contains_text",  # the reference code's rule: the goal value contains the element's normalised text
    "text_mentions_unit",  # the element's words contain the unit's words as a contiguous phrase
    "value_mentions_unit",  # the element's current value contains the unit's words (e.g. already typed)
    "names_mention_unit",  # the element's id and class names contain the unit's words: icon buttons such as
    #                        <span class="email-reply"> have no text, and "reply" in the goal names them
    "similar_to_unit",  # a word of a short element text and a word of the unit are WordNet-related ("huge" for
    #                     the goal's "big"); all zeros when the featurizer runs without WordNet (``synonyms``)
)
# Word shapes of utterance tokens, the keys of a language goal's units (``FeaturizerConfig.utterance_keys``).
# Hashed pieces say what a word is spelt like; these say what the paper's frozen GloVe vectors (and its random
# vectors for first names) told its DOMnet, and what unseen phrasings need: which tokens are names. A name is
# capitalised, usually not sentence-initial, unknown to WordNet, and the sender is on the page while the
# recipient is not; a reply's message is quoted.
UTTERANCE_SHAPES: tuple[str, ...] = (
    "capitalized", "upper", "lower", "number", "punctuation",  # at most one of these (none: a sentence's capital)
    "initial",  # first token, or first after . ! ? :
    "quoted",  # inside double quotes
    "known",  # WordNet has the word (only when the featurizer has WordNet, see ``synonyms``)
    "on_page",  # some element's text mentions it (the text_mentions_unit channel)
)
SENTENCE_ENDS = frozenset(".!?:")
UtteranceKeys = Literal["none", "shape"]  # FeaturizerConfig.utterance_keys
QUOTE_CHARS = frozenset('"\u201c\u201d')
SIMILAR_MAX_WORDS = 3  # texts and units longer than this are not compared word by word (body text, sentences)
SIMILAR_MIN_CHARS = 3  # shorter words ("to", "a") have too many unrelated senses
CLICK, TYPE = 0, 1

# Network input names, in the order DOMnet.forward and an exported ONNX graph take them.
INPUT_NAMES: tuple[str, ...] = (
    "text_pieces", "value_pieces", "tag_ids", "class_ids", "checked_ids", "flags", "geometry", "colors",
    "element_mask", "target_mask", "typeable_mask", "spatial_idx", "spatial_mask", "tree_spans",
    "unit_key_pieces", "unit_value_pieces", "unit_mask", "match", "goal_is_language",
)
# The network outputs ``decode_action`` reads, by whether the goal is language. An exported policy's graph keeps
# only these for its goal kind: ONNX Runtime runs every node of a graph whatever is fetched, and the other typed
# value head and the critic are about 14% of a forward at 200 elements.
DECODE_OUTPUTS: dict[bool, tuple[str, ...]] = {
    False: ("element_logp", "type_logp", "field_logp"),
    True: ("element_logp", "type_logp", "span_logp"),
}


class FeaturizationError(WebAgentError):
    """An observation the featurizer cannot turn into arrays (too many elements, a cycle in parent refs...)."""


class ActionNotRepresentableError(WebAgentError):
    """An action DOMnet cannot express: Terminate, a non-target element, or typed text not taken from the goal."""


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
    position_scale: float = Field(default=160.0, gt=0, description="pixels -> features (the task area is 160 wide)")
    max_elements: int = Field(default=1024, ge=1, description="leaf elements kept per page")
    max_goal_units: int = Field(default=64, ge=1, description="goal fields or utterance tokens kept")
    on_overflow: Literal["error", "truncate"] = Field(
        default="error", description="more elements/units than the caps: raise, or keep the first ones in order"
    )
    goal_view: Literal["as_given", "language"] = Field(
        default="as_given",
        description="'language': the network sees only the utterance even when fields are known (the paper's "
                    "email-inbox-nl setting: pi_w explores with fields, DOMnet learns from words alone)",
    )
    synonyms: Literal["auto", "wordnet", "none"] = Field(
        default="auto",
        description="the similar_to_unit channel: 'wordnet' needs a WordNet database (webagent.policies.wordnet "
                    "says where it looks), 'none' leaves it zero, 'auto' becomes one of the two when a Featurizer "
                    "is made, and the resolved value is what a checkpoint or manifest stores",
    )
    utterance_keys: UtteranceKeys = Field(
        default="none",
        description="the key of an utterance token's unit: 'none' = empty; 'shape' = its UTTERANCE_SHAPES (case, "
                    "sentence-initial, quoted, known word, on the page). Shapes took email-inbox-nl-turk's many "
                    "unseen human phrasings from 0.90 to 0.95 and email-inbox-forward-nl's single unseen phrasing "
                    "from 0.90 to 0.61, so a training run chooses (TrainConfig.utterance_keys)",
    )


class ActionIndex(NamedTuple):
    """An action in network coordinates. ``field`` is -1 unless a structured Type; ``start``/``end`` (inclusive
    token indices) are -1 unless a language-goal Type."""

    element: int
    kind: int  # CLICK or TYPE
    field: int = -1
    start: int = -1
    end: int = -1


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


@lru_cache(maxsize=65536)
def _words(text: str) -> str:
    """Space-joined lower-cased word tokens (punctuation dropped), padded with spaces for phrase containment."""
    words = [text[a:b].lower() for a, b in token_spans(text)]
    return " " + " ".join(w for w in words if w[0].isalnum() or w[0] == "_") + " "


@lru_cache(maxsize=65536)
def _normalized(text: str) -> str:
    return normalize_text(text)


def _pad_rows(rows: Sequence[Sequence[int]], min_width: int = 1) -> np.ndarray:
    width = max([len(r) for r in rows] + [min_width])
    out = np.zeros((len(rows), width), dtype=np.int64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


# ----------------------------------------------------------------------------------------------------------------
# Structure: ancestors, tree groups, spatial neighbours


def _ancestor_chain(element: DOMElement, by_ref: dict[int, DOMElement], url: str) -> list[int]:
    """Refs from ``element`` up to its root, following ``parent``. Depths are taken from this chain (root = 1)."""
    chain = [element.ref]
    seen = {element.ref}
    parent = element.parent
    while parent is not None and parent in by_ref:
        if parent in seen:
            raise FeaturizationError(f"{url or 'page'}: parent refs form a cycle through ref {parent}")
        chain.append(parent)
        seen.add(parent)
        parent = by_ref[parent].parent
    return chain


def preorder_leaf_index(obs: Observation) -> np.ndarray:
    """Indices into ``obs.elements`` of its leaves in document pre-order, which tree spans rely on."""
    order, _ = obs.document_order
    if len(order) < len(obs.elements):  # elements on a parent cycle are unreachable from a root
        reached = set(order)
        cycle = next(e for i, e in enumerate(obs.elements) if i not in reached)
        _ancestor_chain(cycle, obs.by_ref, obs.url)  # raises FeaturizationError naming the cycle
    return np.array([i for i in order if obs.elements[i].is_leaf], dtype=np.int64)


def tree_spans(leaves: Sequence[DOMElement], obs: Observation) -> np.ndarray:
    """[E, len(TREE_DEPTHS), 2] int64: for depth k, the run [start, end) of the (pre-ordered) leaves whose depth-k
    ancestor is the same as this leaf's; [e, e) (empty) for leaves shallower than k. Two leaves are depth-k tree
    neighbours iff they share a run, i.e. their least common ancestor has depth >= k. Runs let the network pool a
    group with a cumulative sum and two gathers instead of a scatter."""
    n = len(leaves)
    out = np.repeat(np.arange(n, dtype=np.int64)[:, None, None], 2, axis=2).repeat(len(TREE_DEPTHS), axis=1)
    chains = [_ancestor_chain(e, obs.by_ref, obs.url) for e in leaves]
    for col, k in enumerate(TREE_DEPTHS):
        runs: dict[int, list[int]] = {}
        for row, chain in enumerate(chains):
            if len(chain) >= k:
                run = runs.setdefault(chain[len(chain) - k], [row, row])  # chain[-1] is the root (depth 1)
                if run[1] != row - 1 and run[1] != row:
                    raise FeaturizationError(f"{obs.url or 'page'}: leaves are not in document order")
                run[1] = row
        for start, last in runs.values():
            out[start : last + 1, col] = (start, last + 1)
    return out


def spatial_neighbours(
    leaf_index: np.ndarray, obs: Observation, config: FeaturizerConfig
) -> tuple[np.ndarray, np.ndarray]:
    """[E, K] neighbour indices (into the embedded elements) and mask: the constraint language's 30 px rule
    (``Scene.near``), restricted to elements with text when configured, nearest (by centre distance) first."""
    scene = scene_of(obs)
    near = scene.near[np.ix_(leaf_index, leaf_index)]
    if config.spatial_neighbours_need_text:
        near = near & scene.has_text[leaf_index][None, :]
    centres = np.array([obs.elements[i].center for i in leaf_index], dtype=np.float64).reshape(-1, 2)
    rows, cols = np.nonzero(near)
    dist = np.hypot(*(centres[rows] - centres[cols]).T)
    order = np.lexsort((cols, dist, rows))  # by row, then nearest first (ties: page order)
    rows, cols = rows[order], cols[order]
    rank = np.arange(rows.size) - np.searchsorted(rows, rows)  # position within the row
    keep = rank < config.max_spatial_neighbours
    width = max(1, int(rank[keep].max()) + 1 if keep.any() else 1)
    idx = np.zeros((len(leaf_index), width), dtype=np.int64)
    mask = np.zeros((len(leaf_index), width), dtype=bool)
    idx[rows[keep], rank[keep]] = cols[keep]
    mask[rows[keep], rank[keep]] = True
    return idx, mask


# ----------------------------------------------------------------------------------------------------------------
# Goal units and matching


def goal_view(goal: Goal, config: FeaturizerConfig) -> Goal:
    """The goal as the network sees it (see ``FeaturizerConfig.goal_view``)."""
    if config.goal_view == "language" and goal.fields and goal.utterance:
        return Goal(utterance=goal.utterance)
    return goal


def goal_units(goal: Goal, config: FeaturizerConfig) -> tuple[list[str], list[str], list[tuple[int, int]]]:
    """(keys, unit texts, char spans): one unit per field for structured goals, per utterance token otherwise."""
    if goal.kind == "structured":
        keys, texts, spans = list(goal.fields), list(goal.fields.values()), []
    else:
        utterance = goal.utterance or ""
        spans = token_spans(utterance)
        keys, texts = [""] * len(spans), [utterance[a:b] for a, b in spans]
    if len(texts) > config.max_goal_units:
        if config.on_overflow == "error":
            raise FeaturizationError(
                f"goal {str(goal)[:60]!r}: {len(texts)} units > max_goal_units={config.max_goal_units}"
            )
        keys, texts, spans = keys[: config.max_goal_units], texts[: config.max_goal_units], spans[: config.max_goal_units]
    return keys, texts, spans


def utterance_shapes(utterance: str, spans: Sequence[tuple[int, int]], on_page: Sequence[bool],
                     wordnet: WordNet | None) -> list[list[str]]:
    """The UTTERANCE_SHAPES of each token of ``utterance`` (``spans`` from ``goal_units``)."""
    out, previous, quotes = [], "", 0
    for i, (a, b) in enumerate(spans):
        token = utterance[a:b]
        initial = i == 0 or previous in SENTENCE_ENDS
        if not token[0].isalnum():
            shape = ["punctuation"]
        elif any(ch.isdigit() for ch in token):
            shape = ["number"]
        elif token.isupper() and len(token) > 1:
            shape = ["upper"]
        elif token[0].isupper():
            # every sentence starts with a capital, so there it says nothing: a policy that read "Get" in
            # "Get NAME email ..." as capitalised took it for a name (0.31 on email-inbox-forward-nl's test
            # phrasing; lower-cased "get" 28 of 30)
            shape = [] if initial else ["capitalized"]
        else:
            shape = ["lower"]
        if initial:
            shape.append("initial")
        is_quote = token in QUOTE_CHARS
        if quotes % 2 and not is_quote:
            shape.append("quoted")
        if wordnet is not None and token.isalpha() and wordnet.senses(token.lower()):
            shape.append("known")
        if on_page[i]:
            shape.append("on_page")
        quotes += is_quote
        previous = token
        out.append(shape)
    return out


def match_features(leaves: Sequence[DOMElement], unit_texts: Sequence[str], wordnet: WordNet | None = None,
                   ) -> np.ndarray:
    """[E, U, len(MATCH_CHANNELS)] float32 of 0/1; see MATCH_CHANNELS."""
    out = np.zeros((len(leaves), len(unit_texts), len(MATCH_CHANNELS)), dtype=np.float32)
    unit_norm = [_normalized(u) for u in unit_texts]
    unit_words = [_words(u) for u in unit_texts]
    unit_similar = [_similar_words(u) for u in unit_texts]
    for e, el in enumerate(leaves):
        text_norm, text_words = _normalized(el.text), _words(el.text)
        value_words = _words(el.value) if el.value else ""
        name_words = _name_words(el.id, el.classes)
        text_similar = _similar_words(el.text) if wordnet is not None else ()
        for u in range(len(unit_texts)):
            if text_norm and text_norm in unit_norm[u]:
                out[e, u, 0] = 1.0
            if unit_words[u].strip():
                out[e, u, 1] = unit_words[u] in text_words
                out[e, u, 2] = bool(value_words) and unit_words[u] in value_words
                out[e, u, 3] = bool(name_words) and unit_words[u] in name_words
            if text_similar and unit_similar[u]:
                out[e, u, 4] = any(wordnet.related(a, b) for a in text_similar for b in unit_similar[u])
    return out


@lru_cache(maxsize=65536)
def _similar_words(text: str) -> tuple[str, ...]:
    """The words ``similar_to_unit`` compares: those of a text of at most SIMILAR_MAX_WORDS, alphabetic and long
    enough; none for longer texts."""
    words = _words(text).split()
    if len(words) > SIMILAR_MAX_WORDS:
        return ()
    return tuple(w for w in words if w.isalpha() and len(w) >= SIMILAR_MIN_CHARS)


@lru_cache(maxsize=65536)
def _name_words(element_id: str, classes: tuple[str, ...]) -> str:
    """An element's id and class words, as ``_words`` pads them ("email-reply" -> " email reply ")."""
    words = [w for name in (element_id, *classes) for w in class_words(name)]
    return " " + " ".join(words) + " " if words else ""


# ----------------------------------------------------------------------------------------------------------------
# The featurizer


class Featurizer:
    def __init__(self, config: FeaturizerConfig | None = None) -> None:
        config = config or FeaturizerConfig()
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

    def _pieces(self, text: str) -> tuple[int, ...]:
        return text_pieces(text, self.config.text_buckets, self.config.max_text_pieces)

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
        match = match_features(leaves, unit_texts, self.wordnet)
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
            "unit_value_pieces": _pad_rows([self._pieces(t) for t in unit_texts]),
            "unit_mask": np.ones(len(unit_texts), dtype=bool),
            "match": match,
            "goal_is_language": np.array(goal.kind == "language"),
        }
        return Features(
            arrays=arrays,
            refs=np.array([e.ref for e in leaves], dtype=np.int64),
            goal=goal,
            unit_texts=tuple(unit_texts),
            token_char_spans=tuple(spans),
        )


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


# ----------------------------------------------------------------------------------------------------------------
# Action <-> index


def _typed_target(text: str, features: Features) -> tuple[int, int, int]:
    """(field, start, end) of typed ``text``: the field whose value it is, or the utterance token span it spells."""
    if not features.is_language:
        for exact in (True, False):
            for i, value in enumerate(features.unit_texts):
                if value == text if exact else value.strip().casefold() == text.strip().casefold():
                    return i, -1, -1
        raise ActionNotRepresentableError(f"typed text {text!r} is no goal field value of {features.goal}")
    wanted = [text[a:b].lower() for a, b in token_spans(text)]
    tokens = [t.lower() for t in features.unit_texts]
    utterance = features.goal.utterance or ""
    fallback = None
    for s in range(len(tokens) - len(wanted) + 1):
        if wanted and tokens[s : s + len(wanted)] == wanted:
            e = s + len(wanted) - 1
            if utterance[features.token_char_spans[s][0] : features.token_char_spans[e][1]] == text:
                return -1, s, e
            fallback = fallback or (-1, s, e)
    if fallback is None:
        raise ActionNotRepresentableError(f"typed text {text!r} is no token span of the utterance {utterance!r}")
    return fallback


def encode_action(action: Action, features: Features) -> ActionIndex:
    """The network's coordinates of ``action`` on the page ``features`` came from."""
    if not isinstance(action, (Click, Type)):  # Terminate, or a demo's Unresolved placeholder
        raise ActionNotRepresentableError(f"{action}: DOMnet outputs clicks and typing only")
    element = features.index_of(action.ref)
    if element is None or not features.arrays["target_mask"][element]:
        raise ActionNotRepresentableError(f"{action}: ref {action.ref} is not a leaf, non-text element of the page")
    if isinstance(action, Click):
        return ActionIndex(element, CLICK)
    if not features.arrays["typeable_mask"][element]:
        raise ActionNotRepresentableError(f"{action}: ref {action.ref} does not accept typed text")
    field, start, end = _typed_target(action.text, features)
    return ActionIndex(element, TYPE, field, start, end)


def span_text(features: Features, start: int, end: int) -> str:
    """The utterance text of the inclusive token span [start, end]: what typing that span types."""
    spans = features.token_char_spans
    return (features.goal.utterance or "")[spans[start][0] : spans[end][1]]


def same_text_spans(features: Features, start: int, end: int) -> list[tuple[int, int]]:
    """Every token span that types exactly the text of [start, end] (itself included): a quoted name or a
    repeated word occurs at several places, and the policy types the same string from any of them."""
    text, length = span_text(features, start, end), end - start
    return [(s, s + length) for s in range(features.n_units - length) if span_text(features, s, s + length) == text]


def stack_action_indices(indices: Sequence[ActionIndex], features: Sequence[Features]) -> dict[str, np.ndarray]:
    """[N] int64 arrays per ActionIndex field, for batched log-probabilities, plus ``spans`` [N, U, U] bool:
    for a language-goal Type, every span typing the same text (log pi(text) sums over them). U is the padded
    unit count of ``collate(features)``."""
    out = {name: np.array([getattr(i, name) for i in indices], dtype=np.int64) for name in ActionIndex._fields}
    n_units = max([f.n_units for f in features] + [1])
    spans = np.zeros((len(indices), n_units, n_units), dtype=bool)
    for row, (index, page) in enumerate(zip(indices, features, strict=True)):
        if index.kind == TYPE and page.is_language and index.start >= 0:
            for s, e in same_text_spans(page, index.start, index.end):
                spans[row, s, e] = True
    out["spans"] = spans
    return out


def _pick(logp: np.ndarray, rng: np.random.Generator | None) -> int:
    """argmax (rng None) or a sample from log-probabilities that may contain -inf."""
    flat = logp.reshape(-1)
    if rng is None:
        return int(np.argmax(flat))
    p = np.exp(flat - flat.max())
    return int(rng.choice(flat.size, p=p / p.sum()))


def decode_action(
    outputs: dict[str, np.ndarray], features: Features, rng: np.random.Generator | None = None
) -> tuple[Action, ActionIndex]:
    """Choose an action from one page's network outputs (no batch axis): greedy when ``rng`` is None, else sampled
    step by step (element, then click/type, then field or span). Terminate when the page has no target."""
    n, u = features.n_elements, features.n_units
    element_logp = outputs["element_logp"][:n]
    if n == 0 or not np.isfinite(element_logp).any():
        return Terminate(), ActionIndex(-1, CLICK)
    e = _pick(element_logp, rng)
    ref = int(features.refs[e])
    if _pick(outputs["type_logp"][e], rng) == CLICK or u == 0:
        return Click(ref=ref), ActionIndex(e, CLICK)
    if not features.is_language:
        f = _pick(outputs["field_logp"][e, :u], rng)
        return Type(ref=ref, text=features.unit_texts[f]), ActionIndex(e, TYPE, field=f)
    s, t = divmod(_pick(outputs["span_logp"][e, :u, :u], rng), u)
    return Type(ref=ref, text=span_text(features, s, t)), ActionIndex(e, TYPE, start=s, end=t)
