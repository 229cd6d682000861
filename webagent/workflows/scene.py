"""Per-observation arrays that constraint evaluation needs, computed once and shared by every workflow step.

Evaluating 50 candidate steps on one page would otherwise recompute the same box geometry and text
normalisation 50 times. A ``Scene`` holds numpy views of an ``Observation`` (boxes, normalised texts, masks of
action targets) and lazily the three pairwise spatial relations of the constraint language.
"""

from __future__ import annotations

import re
from functools import cached_property, lru_cache
from typing import Any, Sequence

import numpy as np

from webagent.core.cache import IdentityCache
from webagent.core.dom import DOMElement
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.workflows.strings import text_months, value_month

# InGroup's group of an element: the subtree of its ancestor this many levels up (a tweet, an email row, a card).
GROUP_LEVELS = 2

# The reference code's spatial rule: same row and a horizontal gap of at most 30 px, or same column and a
# vertical gap of at most 10 px (it scales vertical gaps by 3 before comparing with 30).
NEAR_PIXELS = 30.0
NEAR_VERTICAL_SCALE = 3.0

# Punctuation, except a number's sign: "-5" is not "5" (a spinner at -5 does not show the goal's 5), while the
# hyphens of "email-reply", "2016-09-15" and "5 - 3" stay separators. U+2212 is the typographic minus.
_PUNCTUATION = re.compile(r"(?<=[\w.])[-\u2212]|[-\u2212](?!\d)|[^\w\s\-\u2212]")
# Word tokens with that sign kept: the words of a text for phrase containment.
_SIGNED_WORD = re.compile(r"(?<![\w.])-\d\w*|\w+")
_WHITESPACE = re.compile(r"\s+")
_CAMEL_CASE = re.compile(r"([a-z0-9])([A-Z])")


@lru_cache(maxsize=65536)
def normalize_text(text: str) -> str:
    """Like/Text normalisation: punctuation but a number's sign -> spaces, then every space removed, lower-cased."""
    return _WHITESPACE.sub("", _PUNCTUATION.sub(" ", _minus(text))).lower()


def _minus(text: str) -> str:
    return text.replace("\u2212", "-")


def signed_words(text: str) -> list[str]:
    """Lower-cased word tokens of ``text``, punctuation dropped but a number's sign kept ("-5")."""
    return _SIGNED_WORD.findall(_minus(text).lower())


def class_words(name: str) -> list[str]:
    """Lower-cased words of a class name, an id or a goal value, split at camelCase, ``-``, ``_`` and punctuation
    ("email-reply" -> email, reply; "sendButton" -> send, button)."""
    return _PUNCTUATION.sub(" ", _CAMEL_CASE.sub(r"\1 \2", name).replace("_", " ")).lower().split()


def near_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[i, j]: the 30 px rule between boxes ``a[i]`` and ``b[j]`` (rows of left, top, right, bottom): same row and a
    horizontal gap of at most NEAR_PIXELS, or same column and NEAR_VERTICAL_SCALE x the vertical gap at most
    NEAR_PIXELS. A box is near itself; callers drop the diagonal."""
    a_left, a_top, a_right, a_bottom = (column[:, None] for column in a.T)
    b_left, b_top, b_right, b_bottom = (column[None, :] for column in b.T)
    h_gap = np.maximum(a_left, b_left) - np.minimum(a_right, b_right)  # <= 0: the horizontal intervals overlap
    v_gap = np.maximum(a_top, b_top) - np.minimum(a_bottom, b_bottom)
    return ((v_gap <= 0) & (h_gap <= NEAR_PIXELS)) | ((h_gap <= 0) & (NEAR_VERTICAL_SCALE * v_gap <= NEAR_PIXELS))


def visually_hidden(element: DOMElement) -> bool:
    """Screen-reader text: a box one pixel wide or high (the "visually hidden" pattern, e.g. jQuery UI's live region
    "1 result is available, use up and down arrow keys"). A mouse cannot hit it, and a click step that picks it
    ends the episode with a failed action. A box with no size at all is one nobody measured, not a hidden one."""
    return 0 < min(element.width, element.height) <= 1


def boxes_of(elements: Sequence[DOMElement]) -> np.ndarray:
    """[N, 4] float64 left, top, right, bottom."""
    return np.array([[e.left, e.top, e.right, e.bottom] for e in elements], dtype=float).reshape(-1, 4)


def text_tokens(text: str) -> list[str]:
    """Punctuation-stripped tokens of an element's text (a number keeps its sign), original case kept (they become
    string literals)."""
    return _PUNCTUATION.sub(" ", _minus(text)).split()


class Scene:
    """Arrays over ``obs.elements`` in page order; index ``k`` is ``obs.elements[k]``."""

    def __init__(self, obs: Observation) -> None:
        self.obs = obs
        self.goal: Goal = obs.goal
        self.elements: tuple[DOMElement, ...] = obs.elements
        self.n = len(self.elements)
        self.index_of: dict[int, int] = {e.ref: k for k, e in enumerate(self.elements)}
        self.norm_text: list[str] = [normalize_text(e.text) for e in self.elements]
        self.has_text = np.array([bool(t) for t in self.norm_text], dtype=bool)
        self.clickable = np.array([e.is_leaf and not e.is_text and not visually_hidden(e) for e in self.elements],
                                  dtype=bool)
        self.targetable = np.array([not e.is_text for e in self.elements], dtype=bool)  # Hover and Press targets
        self.typeable = np.array([e.is_leaf and e.is_typeable for e in self.elements], dtype=bool)
        self.class_sets: list[frozenset[str]] = [frozenset(e.classes) for e in self.elements]
        self._boxes = boxes_of(self.elements)
        self._left, self._top, self._right, self._bottom = self._boxes.T
        # Memo of element-set masks on this scene (keys are frozen constraint objects).
        self.memo: dict[Any, np.ndarray] = {}

    def empty_mask(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def tag_mask(self, tag: str) -> np.ndarray:
        return np.array([e.tag == tag for e in self.elements], dtype=bool)

    def class_mask(self, classes: frozenset[str]) -> np.ndarray:
        return np.array([not s.isdisjoint(classes) for s in self.class_sets], dtype=bool)

    @cached_property
    def class_words(self) -> list[frozenset[str]]:
        """Per element, the words of its class names (for Class(Field(...)); only scenes that ask pay for it)."""
        return [frozenset(w for c in e.classes for w in class_words(c)) for e in self.elements]

    @cached_property
    def id_words(self) -> list[frozenset[str]]:
        """Per element, the words of its id (for Key(...): the input a goal field is named after)."""
        return [frozenset(class_words(e.id)) for e in self.elements]

    @cached_property
    def _row_overlap(self) -> np.ndarray:
        return np.maximum.outer(self._top, self._top) <= np.minimum.outer(self._bottom, self._bottom)

    @cached_property
    def _col_overlap(self) -> np.ndarray:
        return np.maximum.outer(self._left, self._left) <= np.minimum.outer(self._right, self._right)

    def _not_self(self, relation: np.ndarray) -> np.ndarray:
        out = relation.copy()
        np.fill_diagonal(out, False)
        return out

    @cached_property
    def same_row(self) -> np.ndarray:
        """[i, j]: vertical intervals [top, bottom] overlap, i != j."""
        return self._not_self(self._row_overlap)

    @cached_property
    def same_col(self) -> np.ndarray:
        """[i, j]: horizontal intervals [left, right] overlap, i != j."""
        return self._not_self(self._col_overlap)

    @cached_property
    def near(self) -> np.ndarray:
        """[i, j]: the 30 px rule (``near_pairs``), i != j."""
        return self._not_self(near_pairs(self._boxes, self._boxes))

    @cached_property
    def same_group(self) -> np.ndarray:
        """[i, j]: j is in the subtree of i's ancestor GROUP_LEVELS levels up (the root if i is shallower), i != j.
        Computed from pre-order positions: j is in a's subtree iff pos[a] <= pos[j] < end[a]."""
        order, end = self.obs.document_order
        pos = np.full(self.n, -1, dtype=np.int64)
        pos[list(order)] = np.arange(len(order))
        anchor = np.arange(self.n)
        for _ in range(GROUP_LEVELS):
            parents = np.array([self.index_of.get(self.elements[a].parent, a) if self.elements[a].parent is not None
                                else a for a in anchor], dtype=np.int64).reshape(-1)
            anchor = parents
        start, stop = pos[anchor], np.asarray(end, dtype=np.int64)[anchor]
        inside = (start[:, None] <= pos[None, :]) & (pos[None, :] < stop[:, None]) & (pos[None, :] >= 0)
        return self._not_self(inside)

    def pick(self, mask: np.ndarray) -> list[DOMElement]:
        return [self.elements[k] for k in np.flatnonzero(mask)]

    def shows(self, field: str) -> bool:
        """Whether the page shows goal field ``field``'s value where a repeated action brings it: a short text
        names its month when it names one and the page names months (a date picker's header, "December 2016", for
        "11/16/2016"), else an input holds it (a spinner's "5"). Texts are not searched for other values: the
        instruction itself is often on the page."""
        return self._showing(field)[0]

    def shows_another(self, field: str) -> bool:
        """Whether the page shows a value of the kind of goal field ``field``'s, but not its value (the picker is on
        another month, the spinner at another number): where stepping on can reach it."""
        shown, other = self._showing(field)
        return other and not shown

    def _showing(self, field: str) -> tuple[bool, bool]:
        # every until edge of a vertex asks about the same field on the same page, several times per step
        key = ("shows", field)
        if key not in self.memo:
            self.memo[key] = self._read_showing(field)
        return self.memo[key]

    def _read_showing(self, field: str) -> tuple[bool, bool]:
        value = self.goal.fields.get(field)
        if value is None or not value.strip():
            return False, False
        month = value_month(value)
        if month is not None:
            # "5" is a month only on a page that names months: a spinner's goal of 5 is a number
            named = set().union(*(text_months(text_tokens(e.text.lower())) for e in self.elements if e.text))
            if named:
                return month in named, bool(named - {month})
        wanted = normalize_text(value)
        held = {normalize_text(e.value) for e in self.elements if e.value is not None and e.is_typeable}
        held.discard("")
        return wanted in held, bool(held - {wanted})


_scenes: IdentityCache[Observation, Scene] = IdentityCache(maxsize=256)


def scene_of(obs: Observation) -> Scene:
    """The (cached) Scene of ``obs``."""
    return _scenes.get(obs, Scene)
