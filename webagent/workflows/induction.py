"""Workflow induction: from one demonstration, every workflow step consistent with each demonstrated action.

``webagent.workflows.candidates`` lists the steps consistent with one demonstrated action on one state (the
literals and element sets drawn from it, pruned to the ``max_candidates`` smallest action sets); this module
turns each demonstrated action into the actions the agent can take (``equivalent_actions``) and builds the
lattice: a vertex per demo step, the candidates as edges, and the shortcut and skip edges ``induce_lattice`` adds.

A demonstrated DoubleClick, Hover or Press gives steps of its own kind over the same element sets a Click (or, for
a Press on a field, a Type) on that element would get; a Press keeps its key.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from webagent.core.actions import Click, DoubleClick, ElementAction, Hover, Press, Type
from webagent.core.observation import Observation
from webagent.demos.format import Demo, Unresolved
from webagent.workflows.candidates import (  # noqa: F401 - defined here before the split: still importable from here
    base_sets,
    calendar_date,
    candidate_steps,
    goal_value_for_typed,
    string_pool,
    time_of_day,
    typed_strings,
)
from webagent.workflows.constraints import ElementSet, Near, SameCol, SameRow, goal_reads
from webagent.workflows.induction_config import InductionConfig
from webagent.workflows.lattice import Edge, EdgeKind, WorkflowLattice, dom_diff
from webagent.workflows.scene import scene_of


def equivalent_actions(obs: Observation, action: ElementAction | Unresolved,
                       config: InductionConfig) -> list[ElementAction]:
    """The demonstrated action as actions the agent can take; a click (or double click) on a non-leaf = the same on
    any leaf under it. A Hover or Press stays on its element, a container included (the row hovered, the page a key
    went to)."""
    if action.ref is None or obs.element(action.ref) is None:
        return []
    element = obs.element(action.ref)
    if opens_select(obs, action):
        # A recording holds the click that opened a <select>'s native option list, never the choice made in it
        # (the list is not part of the page). The choice was one of the goal's values: type it into the select.
        return [Type(ref=action.ref, text=v) for v in dict.fromkeys(obs.goal.fields.values())]
    if element.is_text:
        return []
    if isinstance(action, (Hover, Press)):
        return [action]
    if isinstance(action, Unresolved):
        # The importer leaves clicks on non-leaf targets (a <label> around a checkbox) unresolved, ref kept.
        make = None if element.is_leaf else unresolved_click(action)
    elif element.is_leaf:
        return [action]
    else:  # typing into a non-leaf means nothing
        make = type(action) if isinstance(action, (Click, DoubleClick)) else None
    if make is None:
        return []
    leaves = [e for e in obs.descendants(action.ref) if e.is_leaf and not e.is_text]
    if not 1 <= len(leaves) <= config.max_leaf_expansion:
        return []
    return [make(ref=e.ref) for e in leaves]


def unresolved_click(action: Unresolved) -> type[Click] | type[DoubleClick] | None:
    """The kind of click an Unresolved step recorded, read from its reason ("double-click on non-leaf <span>")."""
    if action.reason.startswith("double-click"):
        return DoubleClick
    return Click if "click" in action.reason else None


def opens_select(obs: Observation, action: ElementAction | Unresolved) -> bool:
    """A demonstrated click (resolved or not: the importer calls a <select> with <option>s a non-leaf) on a select."""
    clicked = isinstance(action, Click) or (isinstance(action, Unresolved) and "click" in action.reason)
    element = obs.element(action.ref) if clicked and action.ref is not None else None
    return element is not None and element.tag == "select"


def _action_from_diff(before: Observation, after: Observation, ref: int) -> ElementAction | None:
    """The single action that turns ``before`` into ``after`` when only element ``ref`` changed."""
    old, new = before.element(ref), after.element(ref)
    if old is None or new is None or not old.is_leaf:
        return None
    if old.tag in ("input_checkbox", "input_radio") and old.checked != new.checked:
        return Click(ref=ref)
    if old.is_typeable and old.value != new.value and new.value:
        return Type(ref=ref, text=new.value)
    return None


def set_by_picker(obs: Observation, action: ElementAction, span: Sequence[ElementAction | Unresolved]) -> bool:
    """A value that a pop-up wrote into a field: no key went to the field in the span, and a click in it chose
    an element that was not on the page when the span began (a date picker's day cell, a suggestion). The demo
    shows that choosing sets it; typing it is a guess that a read-only, picker-owned input ignores. A field set
    by clicks on controls that were there all along (a spinner's arrows) keeps its shortcut."""
    if not isinstance(action, Type):
        return False
    if any(getattr(a, "ref", None) == action.ref and isinstance(a, (Type, Press, Unresolved)) for a in span):
        return False
    return any(isinstance(a, (Click, DoubleClick)) and obs.element(a.ref) is None for a in span)


def _edges(obs: Observation, actions: Sequence[ElementAction], target: int, kind: EdgeKind,
           config: InductionConfig) -> list[Edge]:
    ranked = candidate_steps(obs, actions, config)
    if not ranked:
        return []
    best = ranked[0][1]
    return [Edge(target, step, initial_logit(size, best, config), kind) for step, size in ranked]


def _same_action(before: Observation, a: ElementAction | Unresolved, after: Observation,
                 b: ElementAction | Unresolved) -> bool:
    """The same kind of action (and key) on the same-looking element in the same place: a date picker redraws its
    header on every Prev click, so the Prev the person clicked again is a new element with a new ref."""
    if type(a) is not type(b) or not isinstance(a, (Click, DoubleClick, Press)) or getattr(a, "key", None) != \
            getattr(b, "key", None):
        return False
    x, y = before.by_ref.get(a.ref), after.by_ref.get(b.ref)
    return x is not None and y is not None and (x.tag, x.text, x.classes, x.left, x.top, x.width, x.height) == \
        (y.tag, y.text, y.classes, y.left, y.top, y.width, y.height)


def _until_edges(demo: Demo, states: Sequence[Observation], i: int, out: Sequence[Edge],
                 config: InductionConfig) -> list[Edge]:
    """Action ``i`` and the same action right after it (Prev, Prev) as one step repeated until the page shows a
    goal field: when before them the page showed another value of the field's kind (the picker on December for a
    goal in October, ``Scene.shows_another``) and after them the field's value, the count was the goal's, not the
    demo's. The step's candidates each get an ``until`` edge past the run. A click that opened the picker showed
    no month before it, so it is no such step."""
    action = demo.steps[i].action
    if not isinstance(action, (Click, DoubleClick, Press)):
        return []
    end = i + 1
    while end < len(demo.steps) and _same_action(demo.steps[i].observation, action, demo.steps[end].observation,
                                                 demo.steps[end].action):
        end += 1
    if end >= len(states):
        return []
    before, after = scene_of(states[i]), scene_of(states[end])
    shown = [name for name in demo.goal.fields if before.shows_another(name) and after.shows(name)]
    if not shown:
        return []
    return [Edge(end, edge.step, edge.init_logit + config.until_logit, "until", until=shown[0])
            for edge in out if edge.kind == "step" and edge.step is not None]


def _each_edges(demo: Demo, states: Sequence[Observation], i: int, out: Sequence[Edge],
                config: InductionConfig) -> list[Edge]:
    """Action ``i`` and the clicks right after it on other elements (no-op steps between them aside) as one step
    taken once on each element it selects: when a candidate step of action ``i`` selects exactly the first few
    elements of the run on the page before it (every shade of the goal's colour, then Submit), the count was the
    goal's, not the demo's. Those candidates each get an ``each`` edge past those clicks."""
    action = demo.steps[i].action
    if not isinstance(action, (Click, DoubleClick)):
        return []
    refs, ends, j = [action.ref], [i + 1], i + 1  # ends[k]: the vertex after the run's (k+1)-th click
    while j < len(demo.steps):
        a = demo.steps[j].action
        if type(a) is type(action) and a.ref not in refs:
            refs.append(a.ref)
            ends.append(j + 1)
        elif not (isinstance(a, Unresolved) and j + 1 < len(states)
                  and not dom_diff(states[j], states[j + 1], config.diff_tampered)):
            break
        j += 1
    edges = []
    for edge in out:
        if edge.kind != "step" or edge.step is None or not _names_by_goal(edge.step.elements):
            continue
        selected = {a.ref for a in edge.step.actions(states[i])}
        if 2 <= len(selected) <= len(refs) and set(refs[:len(selected)]) == selected:
            edges.append(Edge(ends[len(selected) - 1], edge.step, edge.init_logit + config.each_logit, "each"))
    return edges


def _names_by_goal(elements: ElementSet) -> bool:
    """Whether a set picks its elements by what the goal says about them (its colour, the group of a name), not by
    where they sit: a row or column around a goal value's label holds other values' checkboxes too, and a set that
    reads no goal at all ("the buttons") was clicked in the order the goal gave, which a step for each would lose."""
    if isinstance(elements, (Near, SameRow, SameCol)):
        return False
    inner = getattr(elements, "inner", None)
    return goal_reads(elements) > 0 and (inner is None or _names_by_goal(inner) or goal_reads(inner) == 0)


def initial_logit(size: int, best: int, config: InductionConfig) -> float:
    """Authors: best_logit for the smallest action sets, 0 otherwise; plus our prior -size_prior * log(size)."""
    return (config.best_logit if size == best else 0.0) - config.size_prior * math.log(max(size, 1))


def induce_lattice(demo: Demo, config: InductionConfig = InductionConfig()) -> WorkflowLattice:
    states = demo.states()  # states[i] is before action i; states[n] (if known) after the last one
    n = len(demo.steps)
    edges: list[tuple[Edge, ...]] = []
    for i, demo_step in enumerate(demo.steps):
        obs = demo_step.observation
        actions = equivalent_actions(obs, demo_step.action, config)
        if isinstance(demo_step.action, Unresolved) and i + 1 < len(states) and not opens_select(obs, demo_step.action):
            # What the page did says more than the leaves under a non-leaf target: a click on a <label> that flipped
            # one checkbox is a click on that checkbox, and one that changed nothing (a click on a container
            # <div>) is no action at all, not a click on any of its leaves (which would toggle a checkbox).
            # Also a hotkey that changed one input becomes a Type of its new value.
            changed = dom_diff(obs, states[i + 1], config.diff_tampered)
            single = _action_from_diff(obs, states[i + 1], changed[0]) if len(changed) == 1 else None
            if single is not None or not changed:
                actions = [single] if single is not None else []
        out = _edges(obs, actions, i + 1, "step", config)
        last = n - 1 if config.keep_last_action else n  # shortcuts and skips may end at vertex `last` at most
        unchanged = i + 1 <= last and i + 1 < len(states) and not dom_diff(obs, states[i + 1], config.diff_tampered)
        if isinstance(demo_step.action, Unresolved) or unchanged:
            out.append(Edge(i + 1, None, config.skip_logit, "skip"))
        for j in range(i + 2, min(i + config.max_shortcut_span, last) + 1):
            if j >= len(states):
                break
            span = [s.action for s in demo.steps[i:j]]
            if any(isinstance(a, Press) for a in span):
                # A key's effect (a form submitted, an edit committed) need not show in the DOM: no diff says it can
                # go, so typing then Enter stays a Type and a Press, and no longer span jumps over the Press either.
                break
            if all(isinstance(a, Type) and a.ref == span[0].ref for a in span):  # split typing -> one Type
                out += _edges(obs, [Type(ref=span[0].ref, text="".join(a.text for a in span))], j, "shortcut", config)
                continue
            changed = dom_diff(obs, states[j], config.diff_tampered)
            if not changed:
                out.append(Edge(j, None, config.skip_logit, "skip"))
            elif len(changed) == 1:
                single = _action_from_diff(obs, states[j], changed[0])
                if single is not None and not set_by_picker(obs, single, span):
                    out += _edges(obs, [single], j, "shortcut", config)
        out += _until_edges(demo, states, i, out, config) + _each_edges(demo, states, i, out, config)
        if not out:  # nothing expresses this action: let the policy move past it rather than stop here
            out.append(Edge(i + 1, None, config.skip_logit, "skip"))
        edges.append(tuple(out))
    return WorkflowLattice(demo.goal, demo.task, demo.provenance.source, n, tuple(edges))
