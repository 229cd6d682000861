"""The constraint language: printer/parser round trip and each constraint's semantics on hand-built pages."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from webagent.core import PRESS_KEYS, Click, DOMElement, DoubleClick, Goal, Hover, Observation, Press, Type
from webagent.workflows.constraints import (
    After, And, AnyField, ClickStep, Colour, DoubleClickStep, Field, HoverStep, InGroup, Like, Lit, Near, PressStep,
    SameCol, SameRow, Shade, Tag, Text, TypeStep,
)
from webagent.workflows.parse import ConstraintSyntaxError, parse_step
from webagent.workflows.scene import scene_of

GOAL = Goal(utterance="Forward Bob's email to Alice Smith", fields={"by": "Bob", "to": "Alice"})


def el(ref: int, tag: str, left: float, top: float, width: float = 20, height: float = 10, **kw: object) -> DOMElement:
    return DOMElement(ref=ref, parent=0, tag=tag, left=left, top=top, width=width, height=height, depth=2, **kw)


def page(*elements: DOMElement, goal: Goal = GOAL) -> Observation:
    root = DOMElement(ref=0, tag="body", width=160, height=210, is_leaf=False)
    return Observation(goal=goal, elements=(root, *elements))


def refs(elements: list[DOMElement]) -> list[int]:
    return sorted(e.ref for e in elements)


# ---------------------------------------------------------------- printer / parser

_names = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1, max_size=8)
_strings = st.one_of(st.builds(Lit, st.text(max_size=8)), st.builds(Field, _names),
                     st.builds(After, _names.map(str.lower), st.integers(1, 4)))
_bases = st.one_of(st.builds(Tag, _names), st.builds(Text, _strings), st.builds(Like, _strings),
                   st.builds(Colour, _strings), st.builds(Shade, _strings))


def _extend(inner: st.SearchStrategy) -> st.SearchStrategy:
    classes = st.one_of(st.lists(_names, min_size=1, max_size=3).map(tuple), st.builds(Field, _names))
    return st.one_of(st.builds(Near, inner), st.builds(SameRow, inner), st.builds(SameCol, inner), st.builds(InGroup, inner),
                     st.builds(And, inner, classes))


_sets = st.recursive(_bases, _extend, max_leaves=4)
_steps = st.one_of(st.builds(ClickStep, _sets),
                   st.builds(TypeStep, _sets, st.one_of(_strings, st.just(AnyField()))),
                   st.builds(DoubleClickStep, _sets), st.builds(HoverStep, _sets),
                   st.builds(PressStep, _sets, st.sampled_from(PRESS_KEYS)))


@settings(max_examples=300, deadline=None)
@given(_steps)
def test_print_parse_round_trip(step: ClickStep | TypeStep) -> None:
    assert parse_step(str(step)) == step


@pytest.mark.parametrize("step", [
    DoubleClickStep(Like(Lit("Buy milk"))), HoverStep(InGroup(Text(Field("by")))),
    *(PressStep(Tag("input_text"), key) for key in PRESS_KEYS),
])
def test_each_new_step_kind_round_trips(step) -> None:
    text = str(step)
    assert text.startswith(("DoubleClick(", "Hover(", "Press(")) and parse_step(text) == step
    assert type(parse_step(text)) is type(step) and parse_step(text) != ClickStep(step.elements)


@pytest.mark.parametrize(
    ("paper", "canonical"),
    [
        ('Click(InGroup(Text(Field("user"))), Class(Field("button")))',
         'Click(And(InGroup(Text(Field("user"))),Class(Field("button"))))'),
        ('Type(And(Near("Subject"),Class("forward-sender")),Field("to"))',
         'Type(And(Near(Like("Subject")),Class("forward-sender")),Field("to"))'),
        ('Click(Near(Field("by")))', 'Click(Near(Like(Field("by"))))'),
        ('Click(And(SameRow(Tag("label")),Class(["input-selection","last"])))',
         'Click(And(SameRow(Tag("label")),Class(["input-selection","last"])))'),
        ('Type(Near(Tag("button")),Field(*))', 'Type(Near(Tag("button")),Field(*))'),
        ('Click(Text(Field("target")))', 'Click(Text(Field("target")))'),
        ('Click(Near(Like("Return")),Class(["calbg","text-input"]))',
         'Click(And(Near(Like("Return")),Class(["calbg","text-input"])))'),
        ('Press(Near("Username"), "Enter")', 'Press(Near(Like("Username")),"Enter")'),
        ('DoubleClick(Tag("label"), Class("title"))', 'DoubleClick(And(Tag("label"),Class("title")))'),
        ('Hover( InGroup(Text(Field("title"))) )', 'Hover(InGroup(Text(Field("title"))))'),
    ],
)
def test_paper_notation_parses(paper: str, canonical: str) -> None:
    assert str(parse_step(paper)) == canonical


@pytest.mark.parametrize("bad", ['Click(Tag("a")', 'Drag(Tag("a"))', 'Click(Foo("a"))', 'Type(Tag("a"))',
                                 'Click(Tag("a")) x', 'Click(And(Tag("a"),Class([])))', 'Press(Tag("a"))',
                                 'Press(Tag("a"),"Space")', 'Press(Tag("a"),Field("key"))', 'Hover(Tag("a"),"Enter")'])
def test_bad_syntax_is_a_typed_error(bad: str) -> None:
    with pytest.raises(ConstraintSyntaxError):
        parse_step(bad)


# ---------------------------------------------------------------- semantics


def test_near_30px_rule() -> None:
    anchor = el(1, "span", 50, 50, text="Bob")
    obs = page(
        anchor,
        el(2, "button", 100, 52),  # same row, gap 30 -> near
        el(3, "button", 101, 52),  # same row, gap 31 -> not near
        el(4, "button", 52, 70),  # same column, vertical gap 10 -> near (3 x 10 <= 30)
        el(5, "button", 52, 71),  # same column, vertical gap 11 -> not near
        el(6, "button", 75, 65),  # diagonal: neither row nor column overlap
    )
    assert refs(Near(Text(Lit("Bob"))).select(obs)) == [0, 2, 4]  # 0 is the body that contains everything
    assert 1 not in refs(Near(Text(Lit("Bob"))).select(obs))  # never itself


def test_same_row_and_column() -> None:
    obs = page(el(1, "span", 10, 100, text="Name"), el(2, "input_text", 100, 105), el(3, "input_text", 12, 150),
               el(4, "input_text", 100, 111))
    assert refs(SameRow(Text(Lit("Name"))).select(obs)) == [0, 2]  # 4 starts at 111 > bottom 110
    assert refs(SameCol(Text(Lit("Name"))).select(obs)) == [0, 3]


def _tweets() -> Observation:
    """Two tweets (body > feed > tweet > {details > name, controls > retweet}), listed in a scrambled order."""
    def box(ref: int, parent: int, depth: int, tag: str = "div", **kw: object) -> DOMElement:
        return DOMElement(ref=ref, parent=parent, tag=tag, depth=depth, width=100, height=10, **kw)
    elements = [box(1, 0, 2, is_leaf=False)]
    for t, user in enumerate(("@emile", "@kenda")):
        tweet, details, controls = 10 * (t + 1), 10 * (t + 1) + 1, 10 * (t + 1) + 2
        elements += [box(controls + 5, controls, 5, "span", classes=("retweet",)),  # child before its parent
                     box(tweet, 1, 3, is_leaf=False), box(details, tweet, 4, is_leaf=False),
                     box(controls, tweet, 4, is_leaf=False), box(details + 5, details, 5, "span", text=user)]
    root = DOMElement(ref=0, tag="body", width=160, height=210, is_leaf=False)
    return Observation(goal=GOAL, elements=(root, *elements))


def test_in_group_is_the_subtree_two_levels_up() -> None:
    obs = _tweets()
    # @emile (16) -> details (11) -> tweet (10): the tweet's subtree, without the anchor itself
    assert refs(InGroup(Text(Lit("@emile"))).select(obs)) == [10, 11, 12, 17]
    assert refs(And(InGroup(Text(Lit("@kenda"))), ("retweet",)).select(obs)) == [27]
    assert ClickStep(And(InGroup(Text(Lit("@emile"))), ("retweet",))).actions(obs) == [Click(ref=17)]
    # an anchor less than two levels deep groups with the whole page
    assert 27 in refs(InGroup(Tag("div")).select(obs))


def test_like_and_text_normalisation() -> None:
    obs = page(el(1, "span", 0, 0, text="Log-in, now!"), el(2, "span", 0, 20, text="login"), el(3, "div", 0, 40))
    assert refs(Like(Lit("LOG IN")).select(obs)) == [1, 2]
    assert refs(Text(Lit("login")).select(obs)) == [2]
    assert refs(Text(Lit("log in now")).select(obs)) == [1]
    assert Like(Lit("!!")).select(obs) == []  # nothing left after normalisation selects nothing
    assert refs(Like(Field("by")).select(page(el(1, "span", 0, 0, text="From: bob")))) == [1]
    assert Like(Field("missing")).select(obs) == []


def test_class_filter_keeps_any_shared_class() -> None:
    obs = page(el(1, "span", 0, 0, classes=("a", "x")), el(2, "span", 0, 20, classes=("b",)), el(3, "span", 0, 40))
    assert refs(And(Tag("span"), ("b", "a")).select(obs)) == [1, 2]
    assert refs(And(Tag("span"), ("z",)).select(obs)) == []


def test_class_field_keeps_the_classes_that_name_the_goal_value() -> None:
    """Class(Field("button")): class words split at - and _, compared with the goal value's words."""
    goal = Goal(fields={"button": "Reply", "task": "forward", "none": "!!"})
    obs = page(el(1, "span", 0, 0, classes=("email-reply",)), el(2, "span", 0, 20, classes=("reply_all", "x")),
               el(3, "span", 0, 40, classes=("email-forward",)), el(4, "span", 0, 60, classes=("replyall",)), goal=goal)
    assert refs(And(Tag("span"), Field("button")).select(obs)) == [1, 2]  # "replyall" is one word, not "reply"
    assert refs(And(Tag("span"), Field("task")).select(obs)) == [3]
    assert And(Tag("span"), Field("none")).select(obs) == [] and And(Tag("span"), Field("gone")).select(obs) == []
    tweets = _tweets()
    ask = Observation(goal=Goal(fields={"user": "@kenda", "button": "Retweet"}), elements=tweets.elements)
    assert ClickStep(And(InGroup(Text(Field("user"))), Field("button"))).actions(ask) == [Click(ref=27)]


def test_click_targets_only_leaf_non_text() -> None:
    obs = page(el(1, "t", 0, 0, text="Bob"), el(2, "button", 0, 0, text="Bob"),
               DOMElement(ref=3, parent=0, tag="div", text="Bob", is_leaf=False, width=10, height=10, depth=2))
    assert ClickStep(Like(Lit("bob"))).actions(obs) == [Click(ref=2)]


def test_new_steps_act_on_their_kind_of_target() -> None:
    """DoubleClick on leaves like Click; Hover and Press on any non-text element, containers included; a Press
    contains only presses of its own key."""
    row = DOMElement(ref=3, parent=0, tag="li", is_leaf=False, width=100, height=20, depth=2)
    obs = page(el(1, "t", 0, 0, text="Bob"), el(2, "label", 0, 0, text="Bob"), row,
               el(4, "input_text", 0, 40), DOMElement(ref=5, parent=3, tag="button", width=9, height=9, depth=3))
    scene = scene_of(obs)
    assert DoubleClickStep(Like(Lit("bob"))).actions(obs) == [DoubleClick(ref=2)]
    assert HoverStep(Tag("li")).actions(obs) == [Hover(ref=3)] and ClickStep(Tag("li")).actions(obs) == []
    assert PressStep(Tag("body"), "Escape").actions(obs) == [Press(ref=0, key="Escape")]
    enter = PressStep(Tag("input_text"), "Enter")
    assert enter.actions(obs) == [Press(ref=4, key="Enter")] and enter.size(scene) == 1
    assert enter.contains(scene, Press(ref=4, key="Enter")) and not enter.contains(scene, Press(ref=4, key="Tab"))
    assert not enter.contains(scene, Click(ref=4))
    assert not ClickStep(Tag("input_text")).contains(scene, Press(ref=4, key="Enter"))
    assert not DoubleClickStep(Tag("label")).contains(scene, Click(ref=2))
    with pytest.raises(ValueError, match="Space"):
        PressStep(Tag("input_text"), "Space")


def test_type_resolves_fields_and_utterance_spans() -> None:
    obs = page(el(1, "input_text", 0, 0), el(2, "button", 0, 30, text="Send"), el(3, "textarea", 0, 60))
    assert TypeStep(Tag("input_text"), Field("to")).actions(obs) == [Type(ref=1, text="Alice")]
    assert TypeStep(Tag("input_text"), After("to", 2)).actions(obs) == [Type(ref=1, text="Alice Smith")]
    assert TypeStep(Tag("input_text"), After("from")).actions(obs) == []  # anchor absent: empty set
    assert TypeStep(Tag("button"), Lit("x")).actions(obs) == []  # not typeable
    any_field = TypeStep(Tag("textarea"), AnyField()).actions(obs)
    assert any_field == [Type(ref=3, text="Bob"), Type(ref=3, text="Alice")]


def test_after_keeps_case_and_inner_punctuation() -> None:
    goal = Goal(utterance="Send it to Ann.Lee@mail.com now")
    assert After("to", 7).resolve(goal) == "Ann.Lee@mail.com"
    assert After("now").resolve(goal) is None  # nothing after the last token
