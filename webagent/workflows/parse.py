"""Read workflow steps written in the paper's notation (the inverse of ``str(step)``).

Canonical form is what ``str`` prints and round-trips exactly. Two shorthands of the paper's appendix B are
also accepted: a bare string where an element set is expected means ``Like(string)`` (``Near("Subject")``,
``Near(Field("by"))``), and ``Click(set, Class(...))`` means ``Click(And(set, Class(...)))`` (so do
``DoubleClick(set, Class(...))`` and ``Hover(set, Class(...))``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

from webagent.core.actions import PRESS_KEYS
from webagent.core.errors import WebAgentError
from webagent.workflows.constraints import (
    After, And, AnyField, ClickStep, Colour, Day, DoubleClickStep, ElementSet, Field, HoverStep, InGroup, Key, Like,
    Lit, Near, PressStep, SameCol, SameRow, Shade, StringExpr, Tag, Text, TypeStep, WorkflowStep,
)


_ONE_ELEMENT_STEPS: dict[str, type[ClickStep | DoubleClickStep | HoverStep]] = {
    "Click": ClickStep, "DoubleClick": DoubleClickStep, "Hover": HoverStep,
}


class ConstraintSyntaxError(WebAgentError, ValueError):
    """A workflow step that does not parse; names the position and what was expected."""


_TOKEN = re.compile(r'\s*(?:(?P<str>"(?:[^"\\]|\\.)*")|(?P<int>\d+)|(?P<name>[A-Za-z_]\w*)|(?P<sym>[(),\[\]*]))')


@dataclass
class _Token:
    kind: str
    text: str
    pos: int


def _tokenize(source: str) -> list[_Token]:
    tokens: list[_Token] = []
    pos = 0
    while pos < len(source):
        if source[pos:].strip() == "":
            break
        match = _TOKEN.match(source, pos)
        if match is None or match.end() == pos:
            raise ConstraintSyntaxError(f"unexpected character {source[pos:pos + 1]!r} at {pos} in {source!r}")
        kind = match.lastgroup or "sym"
        tokens.append(_Token(kind, match.group(kind), match.start(kind)))
        pos = match.end()
    return tokens


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source
        self.tokens = _tokenize(source)
        self.k = 0

    def _fail(self, expected: str) -> ConstraintSyntaxError:
        where = self.tokens[self.k].pos if self.k < len(self.tokens) else len(self.source)
        found = self.tokens[self.k].text if self.k < len(self.tokens) else "end of input"
        return ConstraintSyntaxError(f"expected {expected} at {where} in {self.source!r}, found {found!r}")

    def peek(self, text: str | None = None, kind: str | None = None) -> bool:
        if self.k >= len(self.tokens):
            return False
        token = self.tokens[self.k]
        return (text is None or token.text == text) and (kind is None or token.kind == kind)

    def take(self, text: str | None = None, kind: str | None = None) -> _Token:
        if not self.peek(text, kind):
            raise self._fail(repr(text) if text else kind or "a token")
        token = self.tokens[self.k]
        self.k += 1
        return token

    def string_literal(self) -> str:
        return json.loads(self.take(kind="str").text)

    def step(self) -> WorkflowStep:
        name = self.take(kind="name").text
        self.take("(")
        elements = self.element_set()
        if name in _ONE_ELEMENT_STEPS:
            if self.peek(","):  # paper shorthand Click(set, Class(...))
                self.take(",")
                elements = And(elements, self.classes())
            self.take(")")
            return _ONE_ELEMENT_STEPS[name](elements)
        if name == "Type":
            self.take(",")
            string = AnyField() if self._peek_any_field() else self.string()
            self.take(")")
            return TypeStep(elements, string)
        if name == "Press":
            self.take(",")
            key = self.string_literal()
            if key not in PRESS_KEYS:
                raise ConstraintSyntaxError(f"unknown key {key!r} in {self.source!r} (expected one of "
                                            f"{', '.join(PRESS_KEYS)})")
            self.take(")")
            return PressStep(elements, key)
        raise ConstraintSyntaxError(f"unknown step {name!r} in {self.source!r} (expected "
                                    f"{', '.join([*_ONE_ELEMENT_STEPS, 'Type', 'Press'])})")

    def _peek_any_field(self) -> bool:
        if self.peek("Field") and self.k + 2 < len(self.tokens) and self.tokens[self.k + 2].text == "*":
            self.take("Field"), self.take("("), self.take("*"), self.take(")")
            return True
        return False

    def string(self) -> StringExpr:
        if self.peek(kind="str"):
            return Lit(self.string_literal())
        name = self.take(kind="name").text
        self.take("(")
        if name == "Field":
            out: StringExpr = Field(self.string_literal())
        elif name == "After":
            anchor = self.string_literal()
            length = 1
            if self.peek(","):
                self.take(",")
                length = int(self.take(kind="int").text)
            out = After(anchor, length)
        elif name == "Day":  # Day(Field("date"))
            self.take("Field")
            self.take("(")
            out = Day(self.string_literal())
            self.take(")")
        else:
            raise ConstraintSyntaxError(f"unknown string constraint {name!r} in {self.source!r}")
        self.take(")")
        return out

    def classes(self) -> tuple[str, ...] | Field | Key:
        if self.peek("Key"):  # Key("from"): the elements whose id names the goal field
            self.take("Key")
            self.take("(")
            key = Key(self.string_literal())
            self.take(")")
            return key
        self.take("Class")
        self.take("(")
        if self.peek("Field"):  # Class(Field("button")): the classes that name the goal field's value
            self.take("Field")
            self.take("(")
            field = Field(self.string_literal())
            self.take(")")
            self.take(")")
            return field
        if self.peek("["):
            self.take("[")
            names = [self.string_literal()]
            while self.peek(","):
                self.take(",")
                names.append(self.string_literal())
            self.take("]")
        else:
            names = [self.string_literal()]
        self.take(")")
        return tuple(names)

    def element_set(self) -> ElementSet:
        if self.peek(kind="str") or self.peek("Field") or self.peek("After") or self.peek("Day"):
            return Like(self.string())  # paper shorthand: a bare string means Like(string)
        name = self.take(kind="name").text
        self.take("(")
        out: ElementSet
        if name == "Tag":
            out = Tag(self.string_literal())
        elif name in ("Text", "Like", "Colour", "Shade"):
            out = {"Text": Text, "Like": Like, "Colour": Colour, "Shade": Shade}[name](self.string())
        elif name in ("Near", "SameRow", "SameCol", "InGroup"):
            out = {"Near": Near, "SameRow": SameRow, "SameCol": SameCol, "InGroup": InGroup}[name](self.element_set())
        elif name == "And":
            inner = self.element_set()
            self.take(",")
            out = And(inner, self.classes())
        else:
            raise ConstraintSyntaxError(f"unknown element set {name!r} in {self.source!r}")
        self.take(")")
        return out

    def done(self) -> None:
        if self.k != len(self.tokens):
            raise self._fail("end of input")


def parse_step(source: str) -> WorkflowStep:
    """Parse ``Click(...)``, ``Type(...)``, ``DoubleClick(...)``, ``Hover(...)`` or ``Press(...)``; raises
    ConstraintSyntaxError with the position on bad input."""
    parser = _Parser(source)
    out = parser.step()
    parser.done()
    return out


def parse_element_set(source: str) -> ElementSet:
    parser = _Parser(source)
    out = parser.element_set()
    parser.done()
    return out
