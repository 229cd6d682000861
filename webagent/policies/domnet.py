"""DOMnet, the paper's neural policy pi_n (section 4 and appendix C), in torch.

Reads top to bottom as the paper describes it:
  1. base element embedding: text, value, tag, classes, checked state, flags, position, colours, and what the
     episode already did to the element (``acted``), and where it stands among the elements of its kind (``order``:
     first, last, least or greatest quantity, which a goal's "last" or "cheapest" picks by);
  2. goal units: structured fields = [key; value] bags, language goals = [word shape; token] bags + a width-3
     convolution for local word context (the optional shape stands in for the paper's GloVe vectors:
     capitalised, sentence-initial, quoted, a dictionary word, on the page); goal-matching embedding of each
     element from the featurizer's match features;
  3. neighbours see each other through one learned affine map of the aligned embedding (the paper's tree map, shared
     so the wide aligned vectors are never gathered); spatial neighbours (30 px rule): the mean of their maps;
  4. tree neighbours for LCA depth k = 3..6: mean pooling of the same map over each element's depth-k
     group (the paper max-pools, the reference code summed). The featurizer orders elements in document order, so a
     group is a contiguous run and its mean is two gathers from a cumulative sum: O(E), and no scatter, which ONNX
     Runtime runs as a slow serial loop (it was the costliest node of the graph);
  5. DOM context: attention over elements queried by their max-pool;
  6. two goal contexts: sentinel attention over goal units (a learned NULL unit) queried by the DOM context;
     the episode so far: ReLU(Linear(history summary)) (the last action's kind, how many of each);
  7. element selection: two attention heads queried by [goal ctx 1; goal ctx 2; DOM ctx; episode], mixed by
     softmax(Linear(goal ctxs)), restricted to targets;
  8. per element: ReLU(Linear(element) + Linear(goal ctxs; episode)) -> the kind of action (``ACTION_KINDS``: click,
     type, double click, hover, press of a key; type only into typeable elements), a field distribution
     (structured goals) and a joint start <= end span distribution over utterance tokens (language goals);
  9. stop: log p(continue), log p(stop) = log_softmax(Linear([query; max over elements of
     ReLU(Linear(element) + Linear(goal ctxs; episode))])). The paper's tasks end with the environment's reward; a
     real app sends none, so the policy itself says when the goal is done. Whether it is done is mostly whether
     some element shows it ("buy milk" is on the list, its box is checked) or none does any more; a pooled DOM
     context barely moves when one row of a hundred elements changes, a max over goal-conditioned elements does.
     What the page cannot show (an open editor before or after typing) the episode's history does;
 10. critic V(s) = Linear(query).

Text encoder choice: a mean over hashed word + 3-gram piece embeddings followed by a Linear+ReLU (a bag, like
fastText). It is order-free but a few gathers and one matmul per string, which keeps a forward at a few ms for
hundreds of elements on 2 CPU cores and exports to ONNX as plain Gather/ReduceSum; the goal convolution restores
local word order where it matters (which utterance span to type).

All outputs are normalised log-probabilities with -inf on impossible choices, so sampling, log-likelihoods and an
exported graph share one definition. The forward has no data-dependent Python control flow: it traces to ONNX
(opset 18) with dynamic batch, element, unit and piece axes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from webagent.policies.action_coding import ACTION_KINDS, TYPE
from webagent.policies.domnet_config import NETWORKS, DOMnetConfig  # noqa: F401 - NETWORKS: part of this module's API
from webagent.policies.featurize import ACTED_WIDTH, FLAG_NAMES, HISTORY_WIDTH, INPUT_NAMES
from webagent.policies.featurizer_config import FeaturizerConfig
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.page_structure import ORDER_NAMES, TREE_DEPTHS

# 1: scatter-max tree pooling over tree_groups; 2: run means over tree_spans, one shared neighbour map;
# 3: a fourth goal-match channel (id / class names) and narrower default widths. (Word-shape keys for utterance
# tokens, FeaturizerConfig.utterance_keys, are a setting a policy's config records, off by default: no new version.)
# 4: the action-type head scores every kind of ACTION_KINDS (not just click / type), and a stop head.
# 5: the episode's history (``acted`` per element, a ``history`` summary per page).
# 6: a sixth goal-match channel, names_unit_date (a date picker's month and day).
# 7: the order flags (``order``: first / last / least / greatest of its kind) and a goal-match channel for places
#    (unit_is_place: "the 3rd").
# 8: a goal-match channel for what the utterance says as written (said_with_unit: "(2,-1)").
# 9: two goal-match channels for colours (colour_is_unit: a CSS colour name; shade_of_unit: a hue family).
# 10: two goal-match channels for a text's beginning and end (starts_with_unit, ends_with_unit).
DOMNET_VERSION = 10
NEG = -1e9  # masked score before a softmax (finite, so an all-masked row gives no NaN)
# p(stop) of an untrained stop head (its bias starts there, as a rare class's does in detection): a network that has
# not learned what "done" looks like goes on acting, and the runtime's other limits end its runs as before.
STOP_PRIOR = 0.01
ONNX_OPSET = 18


class DOMnetOutput(NamedTuple):
    """The network's outputs. ``type_logp`` (the action-type head) keeps the name it had when its only kinds were
    click and type, so graphs exported then and now name their outputs alike; a manifest's ``action_kinds`` says
    what its columns are."""

    element_logp: Tensor  # [B, E] log pi(element); -inf on non-targets and padding
    type_logp: Tensor  # [B, E, K] log pi(kind | e) over ACTION_KINDS; type is -inf on non-typeable elements
    field_logp: Tensor  # [B, E, U] log pi(field | e, type) for structured goals
    span_logp: Tensor  # [B, E, U, U] log pi(start, end | e, type) for language goals; -inf unless start <= end
    stop_logp: Tensor  # [B, 2] log p(continue), log p(stop): whether the goal is done on this page
    value: Tensor  # [B] critic V(s)


OUTPUT_NAMES: tuple[str, ...] = DOMnetOutput._fields

# Axes that vary between pages, for torch.onnx.export(dynamic_axes=...): every axis but the per-element feature widths.
_E, _U = "elements", "units"
DYNAMIC_AXES: dict[str, dict[int, str]] = {
    "text_pieces": {0: "batch", 1: _E, 2: "text_pieces"},
    "value_pieces": {0: "batch", 1: _E, 2: "value_pieces"},
    "tag_ids": {0: "batch", 1: _E},
    "class_ids": {0: "batch", 1: _E, 2: "classes"},
    "checked_ids": {0: "batch", 1: _E},
    "flags": {0: "batch", 1: _E},
    "geometry": {0: "batch", 1: _E},
    "colors": {0: "batch", 1: _E},
    "element_mask": {0: "batch", 1: _E},
    "target_mask": {0: "batch", 1: _E},
    "typeable_mask": {0: "batch", 1: _E},
    "spatial_idx": {0: "batch", 1: _E, 2: "neighbours"},
    "spatial_mask": {0: "batch", 1: _E, 2: "neighbours"},
    "tree_spans": {0: "batch", 1: _E},
    "unit_key_pieces": {0: "batch", 1: _U, 2: "key_pieces"},
    "unit_value_pieces": {0: "batch", 1: _U, 2: "unit_pieces"},
    "unit_mask": {0: "batch", 1: _U},
    "match": {0: "batch", 1: _E, 2: _U},
    "goal_is_language": {0: "batch"},
    "acted": {0: "batch", 1: _E},
    "history": {0: "batch"},
    "order": {0: "batch", 1: _E},
    "element_logp": {0: "batch", 1: _E},
    "type_logp": {0: "batch", 1: _E},
    "field_logp": {0: "batch", 1: _E, 2: _U},
    "span_logp": {0: "batch", 1: _E, 2: _U, 3: _U},
    "stop_logp": {0: "batch"},
    "value": {0: "batch"},
}


def masked_log_softmax(scores: Tensor, mask: Tensor, dim: int = -1) -> Tensor:
    """log_softmax over the True entries of ``mask``; -inf elsewhere (and everywhere when nothing is allowed)."""
    logp = torch.log_softmax(scores.masked_fill(~mask, NEG), dim=dim)
    return logp.masked_fill(~mask, float("-inf"))


def scores_of(memory: Tensor, queries: Tensor) -> Tensor:
    """Dot products of every memory row [B, N, D] with each query [B, Q, D]: [B, N, Q]. A batched MatMul:
    ONNX Runtime's generic Einsum kernel is several times slower for these shapes."""
    return torch.matmul(memory, queries.transpose(1, 2))


def masked_attention(memory: Tensor, scores: Tensor, mask: Tensor) -> Tensor:
    """Softmax-weighted sums of ``memory`` [B, N, D], one per column of ``scores`` [B, N, Q], over the True
    entries of ``mask`` [B, N]: [B, Q, D]."""
    weights = torch.softmax(scores.masked_fill(~mask.unsqueeze(-1), NEG), dim=1) * mask.unsqueeze(-1)
    return torch.matmul(weights.transpose(1, 2), memory)


class PieceBag(nn.Module):
    """Mean of hashed piece embeddings (0 = padding) -> Linear -> ReLU."""

    def __init__(self, table: nn.Embedding, out_dim: int) -> None:
        super().__init__()
        self.table = table
        self.proj = nn.Linear(table.embedding_dim, out_dim)

    def forward(self, pieces: Tensor) -> Tensor:
        count = (pieces > 0).sum(-1, keepdim=True).clamp(min=1).to(self.table.weight.dtype)
        return F.relu(self.proj(self.table(pieces).sum(-2) / count))


def gather_rows(values: Tensor, index: Tensor) -> Tensor:
    """out[b, i...] = values[b, index[b, i...]] for values [B, N, D] and any integer index [B, ...]. Done as one
    row gather on the flattened batch (ONNX Gather, a memcpy per row) rather than ``Tensor.gather`` with an index
    expanded over D (GatherElements, element by element, several times slower in ONNX Runtime)."""
    b, n, d = values.shape
    offset = (torch.arange(b) * n).view(b, *([1] * (index.dim() - 1)))
    return values.reshape(b * n, d).index_select(0, (index + offset).reshape(-1)).reshape(*index.shape, d)


def run_mean(values: Tensor, spans: Tensor) -> Tensor:
    """Mean of ``values`` [B, E, D] over element runs: out[b, e, k] = mean of values[b, start:end] for
    (start, end) = spans[b, e, k], 0 for an empty run. spans [B, E, K, 2] with 0 <= start <= end <= E."""
    prefix = F.pad(values.cumsum(1), (0, 0, 1, 0))  # [B, E + 1, D]; prefix[:, i] = sum of the first i rows
    at = gather_rows(prefix, spans)  # [B, E, K, 2, D]
    count = (spans[..., 1] - spans[..., 0]).clamp(min=1).unsqueeze(-1).to(values.dtype)
    return (at[..., 1, :] - at[..., 0, :]) / count


class DOMnet(nn.Module):
    def __init__(self, featurizer: FeaturizerConfig | None = None, config: DOMnetConfig | None = None) -> None:
        super().__init__()
        fz = featurizer or FeaturizerConfig()
        c = config or DOMnetConfig()
        self.featurizer_config, self.config = fz, c
        # 1. base embedding
        self.pieces = nn.Embedding(fz.text_buckets, c.piece_dim, padding_idx=0)  # shared by page and goal text
        self.text_bag = PieceBag(self.pieces, c.text_dim)
        self.value_bag = PieceBag(self.pieces, c.value_dim)
        self.tag = nn.Embedding(fz.tag_buckets, c.tag_dim)
        self.classes = nn.Embedding(fz.class_buckets, c.class_dim, padding_idx=0)
        self.checked = nn.Embedding(3, c.checked_dim)
        base_dim = (c.text_dim + c.value_dim + c.tag_dim + c.class_dim + c.checked_dim + len(FLAG_NAMES) + 4 + 8
                    + ACTED_WIDTH + len(ORDER_NAMES))
        # 2. goal units and matching
        self.key_bag = PieceBag(self.pieces, c.goal_dim)
        self.unit_bag = PieceBag(self.pieces, c.goal_dim)
        self.unit_proj = nn.Linear(2 * c.goal_dim, c.goal_dim)
        self.utterance_conv = nn.Conv1d(c.goal_dim, c.goal_dim, kernel_size=3, padding=1)
        n_match = len(MATCH_CHANNELS)
        self.match_index = nn.Parameter(torch.randn(n_match, c.match_index_slots, c.match_dim) * 0.1)
        self.match_proj = nn.Linear(n_match * c.goal_dim + c.match_dim, c.match_dim)
        aligned_dim = base_dim + c.match_dim
        # 3-4. neighbours
        self.neighbour_affine = nn.Linear(aligned_dim, c.tree_dim)
        self.element_proj = nn.Linear(aligned_dim + (1 + len(TREE_DEPTHS)) * c.tree_dim, c.hidden_dim)
        # 5-6. contexts
        self.dom_query = nn.Linear(c.hidden_dim, c.hidden_dim, bias=False)
        self.goal_sentinel = nn.Parameter(torch.zeros(1, 1, c.goal_dim))
        self.goal_queries = nn.Linear(c.hidden_dim, 2 * c.goal_dim, bias=False)  # two heads, one MatMul
        self.episode = nn.Linear(HISTORY_WIDTH, c.history_dim)
        query_dim = 2 * c.goal_dim + c.hidden_dim + c.history_dim
        instruction_dim = c.goal_dim if c.read_instruction else 0
        situation_dim = 2 * c.goal_dim + c.history_dim + instruction_dim
        if c.read_instruction and c.instruction_query:
            self.instruction_score = nn.Linear(c.goal_dim, 1)  # the learned, page-independent query
            query_dim += instruction_dim
        # 7. element selection
        self.select_queries = nn.Linear(query_dim, 2 * c.hidden_dim, bias=False)  # two heads, one MatMul
        self.select_mix = nn.Linear(2 * c.goal_dim, 2)
        # 8. per-element action heads
        self.head = nn.Linear(c.hidden_dim, c.head_dim)
        self.head_goal = nn.Linear(situation_dim, c.head_dim, bias=False)  # once per page, not per element
        self.action_type = nn.Linear(c.head_dim, len(ACTION_KINDS))
        self.value_queries = nn.Linear(c.head_dim, 3 * c.goal_dim)  # field, span start, span end
        # 9. stop
        self.stop_element = nn.Linear(c.hidden_dim, c.head_dim)
        self.stop_goal = nn.Linear(situation_dim, c.head_dim, bias=False)
        self.stop = nn.Linear(query_dim + c.head_dim, 2)
        with torch.no_grad():
            self.stop.bias.copy_(torch.tensor([0.0, float(np.log(STOP_PRIOR / (1 - STOP_PRIOR)))]))
        # 10. critic
        self.critic = nn.Linear(query_dim, 1)

    def forward(
        self,
        text_pieces: Tensor, value_pieces: Tensor, tag_ids: Tensor, class_ids: Tensor, checked_ids: Tensor,
        flags: Tensor, geometry: Tensor, colors: Tensor, element_mask: Tensor, target_mask: Tensor,
        typeable_mask: Tensor, spatial_idx: Tensor, spatial_mask: Tensor, tree_spans: Tensor,
        unit_key_pieces: Tensor, unit_value_pieces: Tensor, unit_mask: Tensor, match: Tensor,
        goal_is_language: Tensor, acted: Tensor, history: Tensor, order: Tensor,
    ) -> DOMnetOutput:  # fmt: skip
        c = self.config
        batch, n_elements = tag_ids.shape
        n_units = unit_mask.shape[1]
        element_mask, target_mask, unit_mask = element_mask.bool(), target_mask.bool(), unit_mask.bool()
        target_mask = target_mask & element_mask
        if not c.read_history:
            acted, history = acted * 0.0, history * 0.0

        # 1. base element embedding
        class_count = (class_ids > 0).sum(-1, keepdim=True).clamp(min=1).float()
        base = torch.cat(
            [
                self.text_bag(text_pieces), self.value_bag(value_pieces), self.tag(tag_ids),
                self.classes(class_ids).sum(-2) / class_count, self.checked(checked_ids), flags, geometry, colors,
                acted, order,
            ],
            dim=-1,
        )  # fmt: skip

        # 2. goal units: [key; value] -> goal_dim; language goals add local word context
        units = F.relu(self.unit_proj(torch.cat([self.key_bag(unit_key_pieces), self.unit_bag(unit_value_pieces)], -1)))
        units = units * unit_mask.unsqueeze(-1)
        context = F.relu(self.utterance_conv(units.transpose(1, 2))).transpose(1, 2)
        is_language = goal_is_language.to(units.dtype).view(batch, 1, 1)
        units = (units + is_language * context) * unit_mask.unsqueeze(-1)
        #    goal matching: ReLU(match_proj([per channel, the sum of matched units' embeddings; the sum of learned
        #    vectors by field index])). match_proj is linear, so it is applied to each (unit, channel) once per
        #    page and the elements take match-weighted sums of those: [E, U*C] @ [U*C, D] instead of a wide
        #    [E, C*D + D] projection per element.
        n_channels = len(MATCH_CHANNELS)
        match = match * unit_mask.view(batch, 1, n_units, 1)
        w_units, w_index = self.match_proj.weight.split([n_channels * c.goal_dim, c.match_dim], dim=1)
        unit_terms = torch.matmul(units.unsqueeze(1), w_units.reshape(c.match_dim, n_channels, c.goal_dim).permute(1, 2, 0))
        slot = torch.arange(n_units).clamp(max=c.match_index_slots - 1)
        index_terms = torch.matmul(self.match_index.index_select(1, slot), w_index.t())  # [C, U, match_dim]
        terms = unit_terms + index_terms.unsqueeze(0) * (1.0 - is_language).unsqueeze(1)  # [B, C, U, match_dim]
        terms = terms.transpose(1, 2).reshape(batch, n_units * n_channels, c.match_dim)  # row u * C + c
        matched = torch.matmul(match.reshape(batch, n_elements, n_units * n_channels), terms) + self.match_proj.bias
        aligned = torch.cat([base, F.relu(matched)], -1)

        # 3. spatial neighbours: mean of the neighbour maps of the 30 px neighbours
        mapped = self.neighbour_affine(aligned)
        neigh_mask = spatial_mask.to(aligned.dtype).unsqueeze(-1)
        gathered = gather_rows(mapped, spatial_idx) * neigh_mask  # [B, E, neighbours, tree_dim]
        spatial = gathered.sum(2) / neigh_mask.sum(2).clamp(min=1.0)

        # 4. tree neighbours: mean of the neighbour maps over each depth-k group, k = 3..6
        tree = run_mean(mapped, tree_spans).reshape(batch, n_elements, -1)

        elements = F.relu(self.element_proj(torch.cat([aligned, spatial, tree], -1)))
        elements = elements * element_mask.unsqueeze(-1)  # >= 0, so a masked max-pool may fill with 0

        # 5. DOM context
        pooled = elements.max(dim=1).values
        dom_query = self.dom_query(pooled).unsqueeze(1)
        dom_ctx = masked_attention(elements, scores_of(elements, dom_query), element_mask)[:, 0]

        # 6. two goal contexts by sentinel attention
        memory = torch.cat([self.goal_sentinel.expand(batch, 1, -1), units], 1)
        memory_mask = torch.cat([torch.ones(batch, 1, dtype=torch.bool), unit_mask], 1)
        goal_queries = self.goal_queries(dom_ctx).reshape(batch, 2, c.goal_dim)
        goal_both = masked_attention(memory, scores_of(memory, goal_queries), memory_mask).reshape(batch, -1)
        episode = F.relu(self.episode(history))
        situation = torch.cat([goal_both, episode], -1)  # goal contexts; episode; (the whole instruction)
        query = torch.cat([goal_both, dom_ctx, episode], -1)
        if c.read_instruction and c.instruction_query:
            weights = masked_log_softmax(self.instruction_score(units)[..., 0], unit_mask).exp()
            instruction = torch.matmul(weights.unsqueeze(1), units)[:, 0]
            situation = torch.cat([situation, instruction], -1)
            query = torch.cat([query, instruction], -1)
        elif c.read_instruction:
            count = unit_mask.sum(1, keepdim=True).clamp(min=1).to(units.dtype)
            situation = torch.cat([situation, units.sum(1) / count], -1)

        # 7. element selection: mixture of two attention heads over targets
        select_queries = self.select_queries(query).reshape(batch, 2, c.hidden_dim)
        head_logp = masked_log_softmax(scores_of(elements, select_queries), target_mask.unsqueeze(-1), dim=1)
        mix = torch.log_softmax(self.select_mix(goal_both), -1).unsqueeze(1)
        element_logp = torch.logsumexp(head_logp.masked_fill(~target_mask.unsqueeze(-1), NEG) + mix, -1)
        element_logp = element_logp.masked_fill(~target_mask, float("-inf"))

        # 8. per-element heads: the kind of action, typed field, typed span
        hidden = F.relu(self.head(elements) + self.head_goal(situation).unsqueeze(1))
        is_type = torch.tensor([kind == "type" for kind in ACTION_KINDS])  # a constant of the graph
        type_allowed = ~is_type | typeable_mask.bool().unsqueeze(-1)  # [B, E, K]: typing into typeables only
        type_logp = masked_log_softmax(self.action_type(hidden), type_allowed)
        unit_allowed = unit_mask.unsqueeze(1).expand(-1, n_elements, -1)
        #    (W hidden + b) . unit for the field, span start and span end queries, computed as hidden . (W^T unit)
        #    + b . unit: the projection is applied to the few units instead of to every element
        w_queries = self.value_queries.weight.reshape(3, c.goal_dim, c.head_dim)
        unit_keys = torch.matmul(units.unsqueeze(1), w_queries)  # [B, 3, U, head_dim]
        unit_bias = torch.matmul(units, self.value_queries.bias.reshape(3, c.goal_dim).t())  # [B, U, 3]
        unit_scores = torch.matmul(hidden, unit_keys.transpose(1, 2).reshape(batch, 3 * n_units, c.head_dim).transpose(1, 2))
        unit_scores = unit_scores.reshape(batch, n_elements, n_units, 3) + unit_bias.unsqueeze(1)
        field, start, end = unit_scores.unbind(-1)
        field_logp = masked_log_softmax(field, unit_allowed)
        positions = torch.arange(n_units)
        length = positions.view(1, -1) - positions.view(-1, 1)  # [start, end] -> end - start
        span_ok = (length >= 0) & (length < c.max_span_tokens)
        span_ok = span_ok.view(1, 1, n_units, n_units) & unit_allowed.unsqueeze(-1) & unit_allowed.unsqueeze(-2)
        span_scores = (start.unsqueeze(-1) + end.unsqueeze(-2)).reshape(batch, n_elements, -1)
        span_logp = masked_log_softmax(span_scores, span_ok.reshape(batch, n_elements, -1))
        span_logp = span_logp.reshape(batch, n_elements, n_units, n_units)

        # 9. stop: is the goal done on this page? The page/goal query, and the strongest goal-conditioned evidence
        #    of any element (>= 0 after the ReLU, so masked elements may count as 0)
        evidence = F.relu(self.stop_element(elements) + self.stop_goal(situation).unsqueeze(1))
        evidence = (evidence * element_mask.unsqueeze(-1)).max(dim=1).values
        stop_logp = torch.log_softmax(self.stop(torch.cat([query, evidence], -1)), -1)

        # 10. critic
        value = self.critic(query)[:, 0]  # not squeeze: that exports as an If on the batch size
        return DOMnetOutput(element_logp, type_logp, field_logp, span_logp, stop_logp, value)

    def run(self, batch: dict[str, Tensor]) -> DOMnetOutput:
        """Forward from a dict keyed by INPUT_NAMES (what ``collate`` + ``to_tensors`` give)."""
        return self(*[batch[name] for name in INPUT_NAMES])


def to_tensors(batch: dict[str, np.ndarray]) -> dict[str, Tensor]:
    """numpy batch (from ``collate``) -> torch tensors, without copies where possible."""
    return {name: torch.as_tensor(batch[name]) for name in INPUT_NAMES}


def action_log_probs(out: DOMnetOutput, targets: dict[str, Tensor], goal_is_language: Tensor,
                     rows: Tensor | None = None) -> Tensor:
    """[N] log pi(a) of encoded actions (``stack_action_indices``): element + kind + (typed) field, or for language
    goals the log of the summed probability of every span typing the same text. Action i was taken on batch row
    ``rows[i]`` (default: row i), so pages scored only for the stop head can share the forward."""
    rows = torch.arange(targets["element"].shape[0]) if rows is None else rows
    element, kind = targets["element"], targets["kind"]
    logp = out.element_logp[rows, element] + out.type_logp[rows, element, kind]
    field = out.field_logp[rows, element, targets["field"].clamp(min=0)]
    span_logp = out.span_logp[rows, element]  # [N, U, U]
    # NEG, not -inf: rows that type no span (clicks, structured goals) stay finite, so their discarded branch of
    # the torch.where below passes no NaN gradient
    span = torch.logsumexp(span_logp.masked_fill(~targets["spans"], NEG).flatten(1), -1)
    typed = torch.where(goal_is_language.bool(), span, field)
    return logp + torch.where(kind == TYPE, typed, torch.zeros_like(typed))
