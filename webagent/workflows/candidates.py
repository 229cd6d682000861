"""The workflow steps consistent with one demonstrated action on one state: the first half of workflow induction
(``webagent.workflows.induction`` builds the lattice from them).

Read top to bottom: ``string_pool`` and ``base_sets`` list the literals and element sets drawn from the
demonstration state; ``typed_strings`` the string constraints that type a demonstrated text; ``candidate_steps``
keeps the steps whose action set contains the demonstrated action (one level of Near/SameRow/SameCol, as in the
authors' code, and our InGroup, with an optional Class filter) and prunes to the ``max_candidates`` smallest action
sets. A DoubleClick, Hover or Press gives steps of its own kind over the same element sets a Click (or, for a
Press on a field, a Type) on that element would get; a Press keeps its key.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from webagent.core.actions import Click, DoubleClick, ElementAction, Hover, Press, Type
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.workflows.constraints import (
    After,
    And,
    AnyField,
    ClickStep,
    Colour,
    Day,
    DoubleClickStep,
    ElementSet,
    Field,
    HoverStep,
    InGroup,
    Key,
    Like,
    Lit,
    Near,
    OneElementStep,
    PressStep,
    SameCol,
    SameRow,
    Shade,
    StringExpr,
    Tag,
    Text,
    TypeStep,
    WorkflowStep,
    calendar_date,
    goal_reads,
    utterance_tokens,
)
from webagent.workflows.colours import unit_colour
from webagent.workflows.induction_config import InductionConfig
from webagent.workflows.scene import Scene, class_words, normalize_text, scene_of, text_tokens

# The step kind each one-element action induces.
_STEP_OF: dict[type, type[OneElementStep]] = {Click: ClickStep, DoubleClick: DoubleClickStep, Hover: HoverStep,
                                              Press: PressStep}


# ---------------------------------------------------------------- strings and element sets of one state


def _utterance_spans(goal: Goal, text: str, max_len: int) -> list[After]:
    """After(anchor, n) constraints that resolve to ``text`` on ``goal`` (anchor = the token before the span)."""
    tokens = utterance_tokens(goal)
    wanted = normalize_text(text)
    out: list[After] = []
    for length in range(1, max_len + 1):
        for start in range(1, len(tokens) - length + 1):
            if normalize_text("".join(tokens[start : start + length])) != wanted:
                continue
            candidate = After(tokens[start - 1], length)
            value = candidate.resolve(goal)
            if value is not None and normalize_text(value) == wanted and candidate not in out:
                out.append(candidate)
    return out


def string_pool(scene: Scene, config: InductionConfig) -> list[StringExpr]:
    """Goal fields (and the day of those that hold a date), then 1..3-grams of page text; for language goals,
    utterance spans that occur on the page."""
    goal = scene.goal
    pool: list[StringExpr] = [Field(k) for k, v in goal.fields.items() if normalize_text(v)]
    pool += [Day(k) for k, v in goal.fields.items() if calendar_date(v) is not None]
    literals: dict[str, None] = {}
    for element in scene.elements:
        tokens = text_tokens(element.text)
        for n in range(1, config.max_ngram + 1):
            for k in range(len(tokens) - n + 1):
                literals[" ".join(tokens[k : k + n])] = None
    # A page literal that spells a goal value ("lIGSrIb" when the goal says "Select lIGSrIb") is that goal value, not
    # a fixed part of the page: Field(k) already expresses it and the literal would only match the demo's goal. So
    # is the day cell "12" of a date picker when the goal's date is 11/12/2016: Day(Field(k)).
    goal_values = {normalize_text(v) for v in goal.fields.values()}
    goal_values |= {normalize_text(day.resolve(goal) or "") for day in pool if isinstance(day, Day)}
    pool += [Lit(s) for s in literals if normalize_text(s) not in goal_values]
    if goal.kind == "language":
        page_text = "\n".join(scene.norm_text)
        for n in range(1, config.max_ngram + 1):
            tokens = utterance_tokens(goal)
            for k in range(1, len(tokens) - n + 1):
                span = normalize_text("".join(tokens[k : k + n]))
                if span and span in page_text:
                    pool += [a for a in _utterance_spans(goal, span, n) if a.length == n and a not in pool]
    return pool


def base_sets(scene: Scene, config: InductionConfig) -> list[ElementSet]:
    tags = list(dict.fromkeys(e.tag for e in scene.elements if not e.is_text))
    out: list[ElementSet] = [Tag(t) for t in tags]
    for string in string_pool(scene, config):
        out += [Text(string), Like(string)]
        if isinstance(string, Field) and any(unit_colour(scene.goal.fields[string.name])):
            out += [Colour(string), Shade(string)]  # a goal colour: the shapes and swatches that show it
    return out


_TIME_12H = re.compile(r"^\s*(\d{1,2}):(\d{2})\s*([AaPp])\.?\s*[Mm]?\.?\s*$")
_TIME_24H = re.compile(r"^\s*(\d{1,2}):(\d{2})(?::\d{2}(?:\.\d+)?)?\s*$")


def time_of_day(text: str) -> tuple[int, int] | None:
    """(hour 0-23, minute) of "10:38PM", "10:38 pm" or "22:38" (what an <input type=time> holds); else None."""
    if m := _TIME_12H.match(text):
        hour, minute, half = int(m[1]), int(m[2]), m[3].lower()
        if not 1 <= hour <= 12 or minute > 59:
            return None
        return (hour % 12 + (12 if half == "p" else 0), minute)
    if m := _TIME_24H.match(text):
        hour, minute = int(m[1]), int(m[2])
        return (hour, minute) if hour <= 23 and minute <= 59 else None
    return None


# Inputs whose value is stored in the browser's own format, and how to read both that and a goal's phrasing.
_FORMATTED_VALUE_READERS = {"input_time": time_of_day, "input_date": calendar_date}


def goal_value_for_typed(goal: Goal, text: str, tag: str) -> str | None:
    """The goal field value a demo's Type meant when the input stores it in its own format.

    The importer records what a time or date input held ("22:38", "2019-02-08": the browser's value, not the
    keystrokes), while the goal says "10:38PM" or "02/08/2019". Typing the goal's text into the input sets the
    same value (the browser layer types key by key and the input parses it), so the demo's Type is
    ``Type(.., Field(k))``.
    """
    read = _FORMATTED_VALUE_READERS.get(tag)
    if text in goal.fields.values() or read is None:
        return None
    wanted = read(text)
    if wanted is None:
        return None
    return next((v for v in goal.fields.values() if read(v) == wanted), None)


# The shortest typed text taken for the start of a goal value (one letter is too often a coincidence).
MIN_TYPED_PREFIX = 2


def goal_value_begun(goal: Goal, text: str) -> str | None:
    """The goal field value a demo's Type began: people type the first letters into an autocomplete and pick the
    suggestion ("Bull" for "Bullhead City/Laughlin, AZ", "New York" for "New York, NY - La Guardia"). A literal
    "Bull" types the demo's city on every goal; the whole value brings up the goal's own suggestion. None unless
    ``text`` (case aside) begins exactly one distinct goal value and is shorter than it."""
    wanted = text.strip().casefold()
    if len(wanted) < MIN_TYPED_PREFIX or text in goal.fields.values():
        return None
    begun = {v for v in goal.fields.values()
             if v.strip().casefold().startswith(wanted) and len(v.strip()) > len(wanted)}
    return begun.pop() if len(begun) == 1 else None


def typed_strings(goal: Goal, text: str, config: InductionConfig) -> list[Lit | Field | After | AnyField]:
    """Every string constraint that types exactly ``text`` under ``goal``."""
    out: list[Lit | Field | After | AnyField] = [Field(k) for k, v in goal.fields.items() if v == text]
    if text in goal.fields.values():
        out.append(AnyField())
    if goal.kind == "language":  # structured goals type field values, as in the paper
        out += [a for a in _utterance_spans(goal, text, config.max_utterance_span) if a.resolve(goal) == text]
    if not out:  # as in the authors' code, typing reads the goal; a literal only when nothing in the goal fits
        out.append(Lit(text))
    return out


def _consistent_sets(scene: Scene, target_mask: np.ndarray, config: InductionConfig) -> list[ElementSet]:
    """Element sets (depth <= 2, plus a Class filter on spatial ones) that contain one of the target elements."""
    target_classes = sorted({c for k in np.flatnonzero(target_mask) for c in scene.elements[k].classes})
    target_words = frozenset().union(*(scene.class_words[k] for k in np.flatnonzero(target_mask)))
    # goal fields whose words a target's classes carry: Class(Field(...)) names the button the goal asks for
    named_fields = [Field(name) for name, value in scene.goal.fields.items()
                    if (words := frozenset(class_words(value))) and words <= target_words]
    # goal fields a target's id is named after: Key("from") is the From input, where nothing else tells it from To
    target_ids = frozenset().union(*(scene.id_words[k] for k in np.flatnonzero(target_mask)))
    named_keys = [Key(name) for name in scene.goal.fields
                  if (words := frozenset(class_words(name))) and words <= target_ids]
    relations: tuple[type[Near | SameRow | SameCol | InGroup], ...] = (Near, SameRow, SameCol)
    if config.group_relation:
        relations += (InGroup,)
    out: list[ElementSet] = []
    for base in base_sets(scene, config):
        mask = base.mask(scene)
        if not mask.any():
            continue
        if (mask & target_mask).any():
            out.append(base)
            out += [And(base, key) for key in named_keys]
        for make in relations:
            spatial = make(base)
            if not (spatial.mask(scene) & target_mask).any():  # the mask is memoised on the scene
                continue
            out.append(spatial)
            if target_classes:
                out.append(And(spatial, tuple(target_classes)))
            out += [And(spatial, field) for field in named_fields]
            out += [And(spatial, key) for key in named_keys]
    return out


def _rank(step: WorkflowStep, size: int) -> tuple[int, int, int, int]:
    """Smallest action set first; among equals prefer steps that read the goal more (they transfer:
    ``Class(Field("button"))`` over the demo's ``Class("like")``), then shallow ones."""
    return (size, -goal_reads(step), step.elements.depth, len(str(step)))


def _one_element_candidates(scene: Scene, actions: Sequence[ElementAction],
                            config: InductionConfig) -> dict[WorkflowStep, int]:
    """Steps of each action's kind (a Press with its key) whose set holds one of that kind's target elements."""
    groups: dict[tuple[type[OneElementStep], tuple[str, ...]], list[int]] = {}
    for a in actions:
        if type(a) in _STEP_OF:
            extra = (a.key,) if isinstance(a, Press) else ()
            groups.setdefault((_STEP_OF[type(a)], extra), []).append(a.ref)
    found: dict[WorkflowStep, int] = {}
    for (make, extra), refs in groups.items():
        target = scene.empty_mask()
        target[[scene.index_of[ref] for ref in refs if ref in scene.index_of]] = True
        target &= getattr(scene, make.targets)
        if not target.any():
            continue
        for elements in _consistent_sets(scene, target, config):
            step = make(elements, *extra)
            found[step] = step.size(scene)
    return found


def candidate_steps(obs: Observation, actions: Sequence[ElementAction],
                    config: InductionConfig) -> list[tuple[WorkflowStep, int]]:
    """(step, |step(obs)|) for every workflow step whose action set on ``obs`` contains one of ``actions``."""
    scene = scene_of(obs)
    found = _one_element_candidates(scene, actions, config)
    for a in actions:
        k = scene.index_of.get(a.ref) if isinstance(a, Type) else None
        if k is None or not scene.typeable[k]:
            continue
        meant = goal_value_for_typed(scene.goal, a.text, scene.elements[k].tag) or goal_value_begun(scene.goal, a.text)
        a = a if meant is None else Type(ref=a.ref, text=meant)
        target = scene.empty_mask()
        target[k] = True
        strings = typed_strings(scene.goal, a.text, config)
        for elements in _consistent_sets(scene, target, config):
            for string in strings:
                step = TypeStep(elements, string)
                if step.contains(scene, a):
                    found[step] = step.size(scene)
    ranked = sorted(found.items(), key=lambda item: _rank(*item))
    return ranked[: config.max_candidates]
