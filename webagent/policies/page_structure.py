"""Page structure for DOMnet's neighbours: leaves in document order, tree-neighbour runs by the depth of the least
common ancestor, and the 30 px spatial neighbours (numpy only)."""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Sequence

import numpy as np

from webagent.core.dom import DOMElement
from webagent.core.observation import Observation
from webagent.policies.featurizer_config import FeaturizationError, FeaturizerConfig
from webagent.workflows.scene import NEAR_PIXELS, NEAR_VERTICAL_SCALE, boxes_of, near_pairs, normalize_text

# Tree neighbours are grouped by the depth of the least common ancestor (root depth 1), as in the paper.
TREE_DEPTHS: tuple[int, ...] = (3, 4, 5, 6)


def ancestor_chain(element: DOMElement, by_ref: dict[int, DOMElement], url: str) -> list[int]:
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
        ancestor_chain(cycle, obs.by_ref, obs.url)  # raises FeaturizationError naming the cycle
    return np.array([i for i in order if obs.elements[i].is_leaf], dtype=np.int64)


def tree_spans(leaves: Sequence[DOMElement], obs: Observation) -> np.ndarray:
    """[E, len(TREE_DEPTHS), 2] int64: for depth k, the run [start, end) of the (pre-ordered) leaves whose depth-k
    ancestor is the same as this leaf's; [e, e) (empty) for leaves shallower than k. Two leaves are depth-k tree
    neighbours iff they share a run, i.e. their least common ancestor has depth >= k. Runs let the network pool a
    group with a cumulative sum and two gathers instead of a scatter."""
    n = len(leaves)
    out = np.repeat(np.arange(n, dtype=np.int64)[:, None, None], 2, axis=2).repeat(len(TREE_DEPTHS), axis=1)
    chains = [ancestor_chain(e, obs.by_ref, obs.url) for e in leaves]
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
    (``near_pairs``, as ``Scene.near``), restricted to elements with text when configured, nearest (by centre
    distance) first."""
    leaves = [obs.elements[i] for i in leaf_index]
    boxes = boxes_of(leaves)
    candidates = np.arange(len(leaves))
    if config.spatial_neighbours_need_text:
        candidates = np.flatnonzero([bool(normalize_text(e.text)) for e in leaves]).astype(np.int64)
    rows, cols = _near_pair_indices(boxes, candidates)
    other = rows != cols
    rows, cols = rows[other], cols[other]
    centres = np.array([e.center for e in leaves], dtype=np.float64).reshape(-1, 2)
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


# Rows compared at once against the candidates within vertical reach of them: the synthetic 1,000-element page
# compares 132,000 box pairs instead of a million.
NEAR_CHUNK = 128
# A near pair's vertical gap is at most NEAR_PIXELS / NEAR_VERTICAL_SCALE; the margin keeps the pruning a
# superset whatever the rounding (near_pairs decides).
VERTICAL_REACH = NEAR_PIXELS / NEAR_VERTICAL_SCALE + 1.0


def _near_pair_indices(boxes: np.ndarray, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols): every pair (i, j), j in ``candidates``, that ``near_pairs`` accepts (i == j included). Rows
    go in chunks by their top edge, each against the candidates that reach its vertical band."""
    candidate_boxes = boxes[candidates]
    by_top = np.argsort(boxes[:, 1], kind="stable")
    rows, cols = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    for start in range(0, len(by_top), NEAR_CHUNK):
        chunk = by_top[start : start + NEAR_CHUNK]
        band_top, band_bottom = boxes[chunk, 1].min() - VERTICAL_REACH, boxes[chunk, 3].max() + VERTICAL_REACH
        reach = np.flatnonzero((candidate_boxes[:, 1] <= band_bottom) & (candidate_boxes[:, 3] >= band_top))
        r, c = np.nonzero(near_pairs(boxes[chunk], candidate_boxes[reach]))
        rows.append(chunk[r])
        cols.append(candidates[reach[c]])
    return np.concatenate(rows), np.concatenate(cols)


# ----------------------------------------------------------------------------------------------------------------
# Elements of one kind: where each stands among them, and which holds the least or greatest quantity

# Per-element order flags (DOMnet's ``order`` input), in this order. A kind is the elements that look alike to a
# person scanning the page: the same tag, classes and depth (list items, result rows, a result's price button).
# Goals pick among them by place ("the last item", "the 2nd input") or by what they show ("the cheapest flight",
# "the shortest one"), and neither can be read off one element alone: whether $123 is the cheapest depends on the
# other prices. A kind of one element has no flags set.
ORDER_NAMES: tuple[str, ...] = ("first_of_kind", "last_of_kind", "least_of_kind", "greatest_of_kind")
QUANTITY_MAX_WORDS = 6  # longer texts (sentences, body text) mention numbers in passing
_DURATION_UNITS = {"d": 1440.0, "day": 1440.0, "days": 1440.0, "h": 60.0, "hr": 60.0, "hrs": 60.0, "hour": 60.0,
                   "hours": 60.0, "m": 1.0, "min": 1.0, "mins": 1.0, "minute": 1.0, "minutes": 1.0,
                   "s": 1 / 60, "sec": 1 / 60, "secs": 1 / 60, "second": 1 / 60, "seconds": 1 / 60}
_QUANTITY_PART = re.compile(r"(\d+(?:[.,]\d+)*)\s*([a-z]*)")


def _kind(element: DOMElement) -> tuple[object, ...]:
    return (element.tag, element.classes, element.depth)


def kind_positions(leaves: Sequence[DOMElement]) -> tuple[np.ndarray, np.ndarray]:
    """([E] 1-based place of each leaf among the leaves of its kind in document order, [E] how many there are)."""
    kinds = [_kind(e) for e in leaves]
    counts: dict[tuple, int] = {}
    position = np.zeros(len(leaves), dtype=np.int64)
    for i, kind in enumerate(kinds):
        counts[kind] = position[i] = counts.get(kind, 0) + 1
    return position, np.array([counts[k] for k in kinds], dtype=np.int64)


@lru_cache(maxsize=65536)
def quantity(text: str) -> float | None:
    """The one quantity a short text shows: a number ("$1,234", "12.5 kg"), or a duration of several units
    ("5h 23m" -> 323 minutes); None for texts with no number, with numbers that do not add up to one quantity
    ("3 of 10", "12/01/2016"), or longer than QUANTITY_MAX_WORDS words."""
    lowered = text.strip().lower()
    if not lowered or len(lowered.split()) > QUANTITY_MAX_WORDS:
        return None
    parts = _QUANTITY_PART.findall(lowered)
    if parts and all(unit in _DURATION_UNITS for _, unit in parts):  # "1h" and "45m" compare in minutes
        return sum(_number(value) * _DURATION_UNITS[unit] for value, unit in parts)
    return _number(parts[0][0]) if len(parts) == 1 else None


def _number(digits: str) -> float:
    # A comma groups thousands ("1,234"); a decimal comma ("12,5") reads as grouping too, which keeps the order of
    # prices written alike on one page, the only thing the flags compare.
    whole, _, fraction = digits.replace(",", "").partition(".")
    return float(f"{whole}.{fraction.replace('.', '')}" if fraction else whole)


def order_flags(leaves: Sequence[DOMElement]) -> np.ndarray:
    """[E, len(ORDER_NAMES)] float32 of 0/1 (see ORDER_NAMES). Least and greatest are set on every leaf that ties
    for them, and only when at least two of the kind show a quantity and they are not all equal."""
    position, count = kind_positions(leaves)
    out = np.zeros((len(leaves), len(ORDER_NAMES)), dtype=np.float32)
    several = count >= 2
    out[:, 0] = several & (position == 1)
    out[:, 1] = several & (position == count)
    groups: dict[tuple, list[tuple[int, float]]] = {}
    for i, e in enumerate(leaves):
        amount = quantity(e.text)
        if several[i] and amount is not None:
            groups.setdefault(_kind(e), []).append((i, amount))
    for members in groups.values():
        amounts = [a for _, a in members]
        if len(members) >= 2 and min(amounts) < max(amounts):
            for i, amount in members:
                out[i, 2] = amount == min(amounts)
                out[i, 3] = amount == max(amounts)
    return out
