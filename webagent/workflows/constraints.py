"""The constraint language of workflow steps (paper, appendix A), as typed frozen objects.

    step       ::= Click(elementSet) | Type(elementSet, string) | Type(elementSet, Field(*))
                 | DoubleClick(elementSet) | Hover(elementSet) | Press(elementSet, key)
    key        ::= "Enter" | "Escape" | "Tab" | "ArrowDown" | "ArrowUp"
    elementSet ::= Tag(tag) | Text(string) | Like(string) | Colour(string) | Shade(string)
                 | Near(elementSet) | SameRow(elementSet)
                 | SameCol(elementSet) | InGroup(elementSet) | And(elementSet, Class(classes))
                 | And(elementSet, Class(Field(name))) | And(elementSet, Key(name))
    string     ::= "literal" | Field(name) | After(anchor[, n]) | Day(Field(name))

``After("to", 2)`` is our string constraint for natural-language goals that have no structured fields: the
``n`` utterance tokens right after the first token ``anchor`` ("Forward Bob's email to Alice" ->
``After("to")`` = "Alice"). An anchor word survives paraphrase-free template changes in a way a token position
would not, and it needs no field extractor. It is resolved on the original utterance so case and inner
punctuation ("a.b@c.com") are kept.

``Key("from")`` is ours too: the elements whose id names the goal field ``from`` (``id="flight-from"``: its words,
split like class names, contain the field name's words). Two inputs that look alike and sit side by side
(From and To) differ by nothing the paper's sets can say, so ``Type(.., Field("from"))`` typed into either.

``Day(Field("date"))`` is ours too: the day of the month ("1", "12") of a goal field that holds a calendar date
("12/01/2016"), the number a date picker's day cell shows. Without it the click on that cell can only name the
demo's own day (``Text("12")``), right for one goal in thirty.

``InGroup(es)`` is our tree relation (the paper has only spatial ones): the elements in the same group as an
element of ``es``, a group being the subtree two levels above it (``scene.GROUP_LEVELS``). It says "the Retweet
button of @emile's tweet" where no 30 px rule, row or column does.

``Colour(Field("color"))`` and ``Shade(Field("color"))`` are ours too: the elements that show the colour a goal
value names (``workflows.colours``), exactly for a CSS name ("olive") or any shade of a basic colour term's hue
("the shades of green"). Shapes and swatches have no text, so no other set can tell the goal's colour.

``DoubleClick``, ``Hover`` and ``Press`` are ours, for the input real apps need beside the paper's clicks and
typing (a double click opens an editor, hovering a row shows its delete button, Enter submits what was typed).
Click and DoubleClick act on leaf, non-text elements, as the paper's Click does; Hover and Press on any non-text
element, since what they reach is often a container (the hovered row, the page a key goes to). A Press's key is a
literal: the key a demonstration pressed, never read from the goal.

``str(x)`` prints the paper's notation; ``webagent.workflows.parse.parse_step`` reads it back.
Semantics follow the authors' code (see the notes): Like/Text compare punctuation- and space-free lower-cased
text and consider only elements that have text; Near is the 30 px rule of ``scene.Scene.near``; the Class
filter keeps elements sharing at least one class.

``Class(Field("button"))`` is ours too: the elements whose class names, split at ``-`` and ``_``, contain the
goal field's words ("Like" -> ``class="like"``, "reply" -> ``class="email-reply"``). Icon buttons have no text,
so without it a workflow can only name the demo's own button (``Class("like")``), which is wrong for every goal
that asks for another one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar, Union

import numpy as np

from webagent.core.actions import PRESS_KEYS, Click, DoubleClick, ElementAction, Hover, Press, Type
from webagent.core.dom import DOMElement
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.workflows.colours import colour_matches, unit_colour
from webagent.workflows.scene import Scene, class_words, normalize_text, scene_of
from webagent.workflows.strings import (  # noqa: F401  (re-exported: the language is one import)
    After, AnyField, Day, Field, Key, Lit, StringExpr, _quote, calendar_date, utterance_tokens,
)

# ---------------------------------------------------------------- element sets


class ElementSetBase:
    """Shared evaluation: ``mask(scene)`` is memoised per scene; ``select(obs)`` returns the elements."""

    def compute(self, scene: Scene) -> np.ndarray:
        raise NotImplementedError

    def mask(self, scene: Scene) -> np.ndarray:
        cached = scene.memo.get(self)
        if cached is None:
            cached = self.compute(scene)
            scene.memo[self] = cached
        return cached

    def select(self, obs: Observation) -> list[DOMElement]:
        scene = scene_of(obs)
        return scene.pick(self.mask(scene))

    @cached_property
    def depth(self) -> int:
        """Number of nested elementSet applications (Tag/Text/Like = 1)."""
        inner = getattr(self, "inner", None)
        return 1 if inner is None else 1 + inner.depth


def _text_match(scene: Scene, string: StringExpr, exact: bool) -> np.ndarray:
    value = string.resolve(scene.goal)
    if value is None:
        return scene.empty_mask()
    wanted = normalize_text(value)
    if not wanted:
        return scene.empty_mask()
    if exact:
        return np.array([t == wanted for t in scene.norm_text], dtype=bool)
    return np.array([bool(t) and wanted in t for t in scene.norm_text], dtype=bool)


@dataclass(frozen=True, eq=True)
class Tag(ElementSetBase):
    tag: str

    def compute(self, scene: Scene) -> np.ndarray:
        return scene.tag_mask(self.tag)

    def __str__(self) -> str:
        return f"Tag({_quote(self.tag)})"


@dataclass(frozen=True, eq=True)
class Text(ElementSetBase):
    """Elements whose normalised text equals the string (the reference code's ``Exact``)."""

    string: StringExpr

    def compute(self, scene: Scene) -> np.ndarray:
        return _text_match(scene, self.string, exact=True)

    def __str__(self) -> str:
        return f"Text({self.string})"


@dataclass(frozen=True, eq=True)
class Like(ElementSetBase):
    """Elements whose normalised text contains the normalised string."""

    string: StringExpr

    def compute(self, scene: Scene) -> np.ndarray:
        return _text_match(scene, self.string, exact=False)

    def __str__(self) -> str:
        return f"Like({self.string})"


@dataclass(frozen=True, eq=True)
class _Coloured(ElementSetBase):
    """Elements that show the colour the string names (``colours.colour_matches``), read as ``shades`` says."""

    string: StringExpr
    shades: ClassVar[bool]

    def compute(self, scene: Scene) -> np.ndarray:
        value = self.string.resolve(scene.goal)
        rgb, family = unit_colour(value) if value else (None, None)
        if rgb is None and (family is None or not self.shades):
            return scene.empty_mask()
        matches = [colour_matches(e, rgb, family) for e in scene.elements]
        return np.array([exact or (self.shades and shade) for exact, shade in matches], dtype=bool)

    def __str__(self) -> str:
        return f"{type(self).__name__}({self.string})"


@dataclass(frozen=True, eq=True)
class Colour(_Coloured):
    """Elements that show the colour the string names as a CSS colour name."""

    shades: ClassVar[bool] = False


@dataclass(frozen=True, eq=True)
class Shade(_Coloured):
    """Elements that show a shade of the basic colour term the string is (or its exact CSS colour)."""

    shades: ClassVar[bool] = True


@dataclass(frozen=True, eq=True)
class _Related(ElementSetBase):
    """Elements in a pairwise relation (a [n, n] Scene matrix named by ``relation``) with an element of ``inner``."""

    inner: ElementSet
    relation: ClassVar[str]

    def compute(self, scene: Scene) -> np.ndarray:
        return getattr(scene, self.relation)[self.inner.mask(scene)].any(axis=0)

    def __str__(self) -> str:
        return f"{type(self).__name__}({self.inner})"


@dataclass(frozen=True, eq=True)
class Near(_Related):
    relation: ClassVar[str] = "near"


@dataclass(frozen=True, eq=True)
class SameRow(_Related):
    relation: ClassVar[str] = "same_row"


@dataclass(frozen=True, eq=True)
class SameCol(_Related):
    relation: ClassVar[str] = "same_col"


@dataclass(frozen=True, eq=True)
class InGroup(_Related):
    relation: ClassVar[str] = "same_group"


@dataclass(frozen=True, eq=True)
class And(ElementSetBase):
    """``And(inner, Class(classes))``: elements of ``inner`` that carry at least one of ``classes``;
    ``And(inner, Class(Field(name)))``: those whose class words contain the words of goal field ``name``;
    ``And(inner, Key(name))``: those whose id words contain the words of the goal field's name."""

    inner: ElementSet
    classes: tuple[str, ...] | Field | Key

    def __post_init__(self) -> None:
        if not self.classes:
            raise ValueError("And(..., Class(...)) needs at least one class name")

    def compute(self, scene: Scene) -> np.ndarray:
        if isinstance(self.classes, Key):
            name = self.classes.name
            wanted = frozenset(class_words(name)) if name in scene.goal.fields else frozenset()
            named = np.array([bool(wanted) and wanted <= words for words in scene.id_words], dtype=bool)
            return self.inner.mask(scene) & named
        if isinstance(self.classes, Field):
            value = self.classes.resolve(scene.goal)
            wanted = frozenset(class_words(value)) if value else frozenset()
            named = np.array([bool(wanted) and wanted <= words for words in scene.class_words], dtype=bool)
            return self.inner.mask(scene) & named
        return self.inner.mask(scene) & scene.class_mask(frozenset(self.classes))

    def __str__(self) -> str:
        if isinstance(self.classes, Key):
            return f"And({self.inner},{self.classes})"
        if isinstance(self.classes, Field):
            classes = str(self.classes)
        elif len(self.classes) == 1:
            classes = _quote(self.classes[0])
        else:
            classes = "[" + ",".join(map(_quote, self.classes)) + "]"
        return f"And({self.inner},Class({classes}))"


ElementSet = Union[Tag, Text, Like, Colour, Shade, Near, SameRow, SameCol, InGroup, And]
SpatialSet = (Near, SameRow, SameCol, InGroup)  # relations to other elements (the ones a Class filter attaches to)


# ---------------------------------------------------------------- steps


@dataclass(frozen=True)
class OneElementStep:
    """A step whose actions are one action per target element of its set (all but Type)."""

    elements: ElementSet
    targets: ClassVar[str]  # the Scene mask of elements the action can apply to
    action: ClassVar[type]

    def target_mask(self, scene: Scene) -> np.ndarray:
        return self.elements.mask(scene) & getattr(scene, self.targets)

    def _make(self, ref: int) -> ElementAction:
        return self.action(ref=ref)

    def actions(self, obs: Observation) -> list[ElementAction]:
        scene = scene_of(obs)
        return [self._make(e.ref) for e in scene.pick(self.target_mask(scene))]

    def size(self, scene: Scene) -> int:
        return int(self.target_mask(scene).sum())

    def contains(self, scene: Scene, action: Any) -> bool:
        k = scene.index_of.get(action.ref) if isinstance(action, self.action) and self._matches(action) else None
        return k is not None and bool(self.target_mask(scene)[k])

    def _matches(self, action: Any) -> bool:
        """Whatever besides the target the action must agree with (a Press's key)."""
        return True

    def __str__(self) -> str:
        return f"{self.action.__name__}({self.elements})"


@dataclass(frozen=True)
class ClickStep(OneElementStep):
    """``Click(elementSet)``: a click on any leaf, non-text element of the set."""

    targets: ClassVar[str] = "clickable"
    action: ClassVar[type] = Click


@dataclass(frozen=True)
class DoubleClickStep(OneElementStep):
    """``DoubleClick(elementSet)``: a double click on any leaf, non-text element of the set."""

    targets: ClassVar[str] = "clickable"
    action: ClassVar[type] = DoubleClick


@dataclass(frozen=True)
class HoverStep(OneElementStep):
    """``Hover(elementSet)``: the mouse moved onto any non-text element of the set (a row, to show its controls)."""

    targets: ClassVar[str] = "targetable"
    action: ClassVar[type] = Hover


@dataclass(frozen=True)
class PressStep(OneElementStep):
    """``Press(elementSet, "Enter")``: the key pressed on any non-text element of the set."""

    key: str
    targets: ClassVar[str] = "targetable"
    action: ClassVar[type] = Press

    def __post_init__(self) -> None:
        if self.key not in PRESS_KEYS:
            raise ValueError(f"Press key {self.key!r} is not one of {', '.join(PRESS_KEYS)}")

    def _make(self, ref: int) -> ElementAction:
        return Press(ref=ref, key=self.key)

    def _matches(self, action: Any) -> bool:
        return action.key == self.key

    def __str__(self) -> str:
        return f"Press({self.elements},{_quote(self.key)})"


@dataclass(frozen=True)
class TypeStep:
    """``Type(elementSet, string)``: typing the resolved string into any leaf typeable element of the set."""

    elements: ElementSet
    string: Lit | Field | After | AnyField

    def target_mask(self, scene: Scene) -> np.ndarray:
        return self.elements.mask(scene) & scene.typeable

    def texts(self, goal: Goal) -> list[str]:
        if isinstance(self.string, AnyField):
            return self.string.values(goal)
        value = self.string.resolve(goal)
        return [] if value is None else [value]

    def actions(self, obs: Observation) -> list[Type]:
        scene = scene_of(obs)
        texts = self.texts(obs.goal)
        return [Type(ref=e.ref, text=t) for e in scene.pick(self.target_mask(scene)) for t in texts]

    def size(self, scene: Scene) -> int:
        return int(self.target_mask(scene).sum()) * len(self.texts(scene.goal))

    def contains(self, scene: Scene, action: Any) -> bool:
        if not isinstance(action, Type):
            return False
        k = scene.index_of.get(action.ref)
        return k is not None and bool(self.target_mask(scene)[k]) and action.text in self.texts(scene.goal)

    def __str__(self) -> str:
        return f"Type({self.elements},{self.string})"


WorkflowStep = Union[ClickStep, TypeStep, DoubleClickStep, HoverStep, PressStep]


def goal_reads(node: object) -> int:
    """How many places of a step/set/string read the goal (Field, Field(*), After, Day): steps that read it transfer
    across goals, and more reads pin the step to the goal more tightly."""
    if isinstance(node, (Field, AnyField, After, Day)):  # not Key: it names a field, it does not read its value
        return 1
    return sum(goal_reads(getattr(node, name)) for name in ("elements", "string", "inner", "classes")
               if hasattr(node, name))
