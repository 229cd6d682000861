"""Page structure for DOMnet's neighbours: leaves in document order, tree-neighbour runs by the depth of the least
common ancestor, and the 30 px spatial neighbours (numpy only)."""

from __future__ import annotations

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
