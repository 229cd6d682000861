"""Induction and pi_w with the actions beyond Click and Type, on hand-built pages: typing then Enter is a Type step
then a Press step (never merged), pi_w presses the key on the field the demo pressed it on, and double clicks
and hovers induce steps of their own kind over the same element sets a click would get."""

from __future__ import annotations

import numpy as np

from webagent.core import Click, DOMElement, DoubleClick, Goal, Hover, Observation, Press, Terminate, Type
from webagent.demos.format import Demo, DemoStep, Provenance, Unresolved
from webagent.workflows.constraints import ClickStep, DoubleClickStep, Field, HoverStep, PressStep, Tag, TypeStep
from webagent.workflows.induction import InductionConfig, candidate_steps, equivalent_actions, induce_lattice
from webagent.workflows.policy import WorkflowPolicy
from webagent.workflows.scene import scene_of

GOAL = Goal(utterance='Add "milk" to the list, then delete it.', fields={"title": "milk"})


def todo_page(value: str = "", rows: tuple[str, ...] = (), hovered: int | None = None) -> Observation:
    """A new-todo field (ref 4) over a list (ref 6) of rows (li 10k, label 10k+1, destroy 10k+2 while hovered)."""
    elements = [
        DOMElement(ref=1, tag="body", is_leaf=False, width=400, height=300),
        DOMElement(ref=3, parent=1, tag="h1", text="todos", left=0, top=0, width=400, height=40, depth=2),
        DOMElement(ref=4, parent=1, tag="input_text", value=value, left=5, top=50, width=300, height=20, depth=2),
        DOMElement(ref=5, parent=1, tag="button", text="Clear", left=320, top=50, width=50, height=20, depth=2),
    ]
    if rows:
        elements.append(DOMElement(ref=6, parent=1, tag="ul", is_leaf=False, left=0, top=80, width=400,
                                   height=40 * len(rows), depth=2))
    for k, title in enumerate(rows, start=1):
        top = 80 + 40 * (k - 1)
        elements += [
            DOMElement(ref=10 * k, parent=6, tag="li", is_leaf=False, left=0, top=top, width=320, height=40, depth=3),
            DOMElement(ref=10 * k + 1, parent=10 * k, tag="label", text=title, left=0, top=top, width=200,
                       height=40, depth=4),
        ]
        if hovered == k:
            elements.append(DOMElement(ref=10 * k + 2, parent=10 * k, tag="button", text="x", classes=("destroy",),
                                       left=290, top=top + 8, width=24, height=24, depth=4))
    return Observation(goal=GOAL, elements=tuple(elements))


def make_demo(steps: list[tuple[Observation, object]], final: Observation) -> Demo:
    return Demo(task="file:///todo.html", goal=GOAL, reward=1.0, final_observation=final,
                steps=tuple(DemoStep(observation=o, action=a) for o, a in steps),
                provenance=Provenance(recorder="hand-built test"))


def typed_then_entered() -> Demo:
    """Type "milk", Enter (adds the row), hover the row, click its destroy button."""
    return make_demo([(todo_page(), Type(ref=4, text="milk")),
                      (todo_page("milk"), Press(ref=4, key="Enter")),
                      (todo_page(rows=("milk",)), Hover(ref=10)),
                      (todo_page(rows=("milk",), hovered=1), Click(ref=12))], todo_page())


def test_type_then_enter_is_a_type_step_then_a_press_step() -> None:
    lattice = induce_lattice(typed_then_entered())
    steps = [[e.step for e in out if e.target == i + 1 and e.step is not None] for i, out in enumerate(lattice.edges)]
    assert TypeStep(Tag("input_text"), Field("title")) in steps[0]
    assert steps[1] and all(isinstance(s, PressStep) and s.key == "Enter" for s in steps[1])
    assert PressStep(Tag("input_text"), "Enter") in steps[1]
    assert HoverStep(Tag("li")) in steps[2] and all(isinstance(s, HoverStep) for s in steps[2])
    assert steps[3] and all(isinstance(s, ClickStep) for s in steps[3])
    # No edge jumps over the Press: Enter's effect is not a DOM diff that a shortcut could stand for.
    assert all(e.target <= 1 for e in lattice.edges[0])


def test_enter_that_changes_nothing_visible_still_is_not_merged_into_the_type() -> None:
    # The page's answer to Enter is not in the DOM (a submit): the diff from before the typing to after the Enter
    # is the field's value alone, which without the Press rule would be a Type shortcut 0 -> 2.
    demo = make_demo([(todo_page(), Type(ref=4, text="milk")), (todo_page("milk"), Press(ref=4, key="Enter")),
                      (todo_page("milk"), Click(ref=5))], todo_page())
    lattice = induce_lattice(demo)
    assert all(e.target == 1 for e in lattice.edges[0])
    assert {e.kind for e in lattice.edges[1]} == {"step", "skip"}  # nothing visible changed: it may be skipped


def test_pi_w_presses_enter_on_the_field_the_demo_pressed_it_on() -> None:
    policy = WorkflowPolicy([induce_lattice(typed_then_entered())])
    greedy = policy.greedy().start(GOAL, np.random.default_rng(0))
    assert greedy.act(todo_page()) == Type(ref=4, text="milk")
    assert greedy.act(todo_page("milk")) == Press(ref=4, key="Enter")
    assert greedy.act(todo_page(rows=("milk",))) == Hover(ref=10)
    assert greedy.act(todo_page(rows=("milk",), hovered=1)) == Click(ref=12)
    assert isinstance(greedy.act(todo_page()), Terminate)

    rng = np.random.default_rng(1)
    pressed = []
    for _ in range(100):
        actor = policy.start(GOAL, rng)
        actor.act(todo_page())
        pressed.append(actor.act(todo_page("milk")))
    assert all(isinstance(a, Press) and a.key == "Enter" for a in pressed)
    assert sum(a.ref == 4 for a in pressed) > 50  # the small sets (the field alone) start most probable
    # The trace's likelihoods are over Press steps too: an update moves the scores and keeps them finite.
    actor = policy.start(GOAL, rng)
    actor.act(todo_page())
    actor.act(todo_page("milk"))
    policy.update(actor.trace, 1.0)
    assert all(np.isfinite(v).all() for v in policy.logits[0])


def test_press_on_a_field_gets_the_element_sets_a_type_into_it_gets() -> None:
    obs = todo_page("milk")
    config = InductionConfig(max_candidates=1000)
    pressed = {s.elements for s, _ in candidate_steps(obs, [Press(ref=4, key="Enter")], config)}
    typed = {s.elements for s, _ in candidate_steps(obs, [Type(ref=4, text="milk")], config)}
    clicked = {s.elements for s, _ in candidate_steps(obs, [Click(ref=4)], config)}
    assert pressed == typed == clicked


def test_double_clicks_and_hovers_get_the_element_sets_of_a_click() -> None:
    obs = todo_page(rows=("milk", "eggs"))
    config = InductionConfig(max_candidates=1000)
    clicked = {s.elements for s, _ in candidate_steps(obs, [Click(ref=11)], config)}
    double = dict(candidate_steps(obs, [DoubleClick(ref=11)], config))
    assert {s.elements for s in double} == clicked and all(isinstance(s, DoubleClickStep) for s in double)
    assert DoubleClickStep(Tag("label")) in double
    hovered = dict(candidate_steps(obs, [Hover(ref=20)], config))
    assert HoverStep(Tag("li")) in hovered and hovered[HoverStep(Tag("li"))] == 2  # a row, not a leaf
    assert all(s.contains(scene_of(obs), Hover(ref=20)) for s in hovered)


def test_double_click_on_a_container_means_one_on_a_leaf_under_it() -> None:
    obs = todo_page(rows=("milk",))
    config = InductionConfig()
    assert equivalent_actions(obs, DoubleClick(ref=10), config) == [DoubleClick(ref=11)]
    unresolved = Unresolved(reason="double-click on non-leaf <li>", ref=10)
    assert equivalent_actions(obs, unresolved, config) == [DoubleClick(ref=11)]
    assert equivalent_actions(obs, Unresolved(reason="click on non-leaf <li>", ref=10), config) == [Click(ref=11)]
    assert equivalent_actions(obs, Hover(ref=10), config) == [Hover(ref=10)]  # a hover stays on the row
    assert equivalent_actions(obs, Press(ref=1, key="Escape"), config) == [Press(ref=1, key="Escape")]
