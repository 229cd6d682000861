"""Actions <-> network coordinates: a demo's or explorer's action as indices DOMnet can score (``encode_action``),
and one page's network outputs back into a core Action (``decode_action``); numpy only.

DOMnet chooses an element, then the kind of action on it (one of ``ACTION_KINDS``), then for Type the typed field
or utterance span. Separately, its stop head says whether the task is already done on the page
(``stop_probability``).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from webagent.core.actions import PRESS_KEYS, Action, Click, DoubleClick, ElementAction, Hover, Press, Terminate, Type
from webagent.core.errors import WebAgentError
from webagent.core.goal import token_spans
from webagent.core.observation import Observation
from webagent.policies.featurize import Features
from webagent.policies.goal_units import QUOTE_CHARS

# The columns of DOMnet's per-element action-type head (``type_logp``), in order. Only ever appended to: a network
# trained with an older tuple scores a prefix of this one, so its outputs still decode by column.
ACTION_KINDS: tuple[str, ...] = ("click", "type", "double_click", "hover", *(f"press:{key}" for key in PRESS_KEYS))
CLICK, TYPE = ACTION_KINDS.index("click"), ACTION_KINDS.index("type")
# What DOMnet 3 and older networks (and the graphs exported from them) score: a 2-wide head.
LEGACY_ACTION_KINDS: tuple[str, ...] = ACTION_KINDS[:2]

# The stop head's two columns (``stop_logp``): the task is not done yet / the task is done on this page.
CONTINUE, STOP = 0, 1
STOP_THRESHOLD = 0.5  # p(stop) above which a run ends before acting


class ActionNotRepresentableError(WebAgentError):
    """An action DOMnet cannot express: Terminate, a non-target element, or typed text not taken from the goal."""


class ActionIndex(NamedTuple):
    """An action in network coordinates. ``kind`` indexes ``ACTION_KINDS``; ``field`` is -1 unless a structured
    Type; ``start``/``end`` (inclusive token indices) are -1 unless a language-goal Type."""

    element: int
    kind: int
    field: int = -1
    start: int = -1
    end: int = -1


def kind_of(action: ElementAction) -> str:
    """The ``ACTION_KINDS`` name of an element action (a Press is one kind per key)."""
    return f"press:{action.key}" if isinstance(action, Press) else action.kind


def untyped_action(kind: str, ref: int) -> ElementAction:
    """The action of ``kind`` on ``ref`` for every kind but type (which also needs its text)."""
    if kind.startswith("press:"):
        return Press(ref=ref, key=kind.removeprefix("press:"))  # type: ignore[arg-type]  # a PRESS_KEYS key
    return {"click": Click, "double_click": DoubleClick, "hover": Hover}[kind](ref=ref)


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


def on_target_leaf(action: Action, obs: Observation) -> Action:
    """A pointer action (click, double click, hover) on a container as DOMnet can express it: the same action on the
    innermost target leaf under the container's centre. The mouse goes to that centre (``Acting.act_steps``), so the
    page gets the same events. pi_w hovers the rows its demos hovered (a row's hover reveals its delete button), and
    a network that only scores leaves could otherwise never learn those steps. Anything else is returned as is."""
    if not isinstance(action, (Click, DoubleClick, Hover)):
        return action
    element = obs.element(action.ref)
    if element is None or element.is_leaf:
        return action
    leaf = obs.target_under(element.ref, *element.center)
    return action if leaf is None else type(action)(ref=leaf.ref)


def encode_action(action: Action, features: Features) -> ActionIndex:
    """The network's coordinates of ``action`` on the page ``features`` came from."""
    if not isinstance(action, (Click, Type, DoubleClick, Hover, Press)):  # Terminate, or a demo's Unresolved
        raise ActionNotRepresentableError(f"{action}: DOMnet outputs actions on one element only")
    element = features.index_of(action.ref)
    if element is None or not features.arrays["target_mask"][element]:
        raise ActionNotRepresentableError(f"{action}: ref {action.ref} is not a leaf, non-text element of the page")
    if not isinstance(action, Type):
        return ActionIndex(element, ACTION_KINDS.index(kind_of(action)))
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


def _within_quotes(span_logp: np.ndarray, features: Features) -> np.ndarray:
    """``span_logp`` [U, U] without the spans that hold a quotation mark: a quoted value is typed from inside its
    quotes, and words outside them from outside, never a stretch across a quote from one to the next. Unchanged
    when no other span is possible."""
    quotes = np.array([text in QUOTE_CHARS for text in features.unit_texts[: span_logp.shape[0]]], dtype=np.int64)
    before = np.concatenate([[0], np.cumsum(quotes)])  # quotes among the first i tokens
    crossing = (before[1:][None, :] - before[:-1][:, None]) > 0  # [start, end] holds one
    kept = np.where(crossing, -np.inf, span_logp)
    return kept if np.isfinite(kept).any() else span_logp


def _pick(logp: np.ndarray, rng: np.random.Generator | None) -> int:
    """argmax (rng None) or a sample from log-probabilities that may contain -inf."""
    flat = logp.reshape(-1)
    if rng is None:
        return int(np.argmax(flat))
    p = np.exp(flat - flat.max())
    return int(rng.choice(flat.size, p=p / p.sum()))


def decode_action(
    outputs: dict[str, np.ndarray], features: Features, rng: np.random.Generator | None = None,
    kinds: Sequence[str] | None = None,
) -> tuple[Action, ActionIndex]:
    """Choose an action from one page's network outputs (no batch axis): greedy when ``rng`` is None, else sampled
    step by step (element, then the kind of action, then for Type the field or span). Terminate when the page has
    no target. ``kinds`` names the columns of ``type_logp`` (a manifest's ``action_kinds``); by default the first
    ones of ``ACTION_KINDS``, as many as the head is wide. ``ActionIndex.kind`` is a column of that head."""
    n, u = features.n_elements, features.n_units
    element_logp = outputs["element_logp"][:n]
    if n == 0 or not np.isfinite(element_logp).any():
        return Terminate(), ActionIndex(-1, CLICK)
    kind_logp = outputs["type_logp"]
    kinds = ACTION_KINDS[: kind_logp.shape[-1]] if kinds is None else tuple(kinds)
    if len(kinds) != kind_logp.shape[-1]:
        raise ValueError(f"type_logp scores {kind_logp.shape[-1]} action kinds, {len(kinds)} named: {kinds}")
    e = _pick(element_logp, rng)
    ref = int(features.refs[e])
    k = _pick(kind_logp[e], rng)
    if kinds[k] != "type":
        return untyped_action(kinds[k], ref), ActionIndex(e, k)
    if u == 0:  # nothing to type: a goal with no units (the head does not see that), as a click
        return Click(ref=ref), ActionIndex(e, kinds.index("click"))
    if not features.is_language:
        f = _pick(outputs["field_logp"][e, :u], rng)
        return Type(ref=ref, text=features.unit_texts[f]), ActionIndex(e, k, field=f)
    s, t = divmod(_pick(_within_quotes(outputs["span_logp"][e, :u, :u], features), rng), u)
    return Type(ref=ref, text=span_text(features, s, t)), ActionIndex(e, k, start=s, end=t)


def stop_probability(outputs: dict[str, np.ndarray], acted: bool) -> float | None:
    """p(the task is done) from one page's ``stop_logp`` (no batch axis), 0 before the episode has ``acted``; None
    for a network without a stop head.

    Why 0 before any action: the stop head's "done" labels are the pages after the last action of a demo or of a
    successful episode, so on a page where nothing was done yet it was only ever told "continue". A "done" there
    is a guess about a page unlike the ones it learned from (the first page of an implementation it never saw),
    and stopping on it gives the task up without trying."""
    stop_logp = outputs.get("stop_logp")
    if stop_logp is None:
        return None
    return float(np.exp(stop_logp[STOP])) if acted else 0.0
