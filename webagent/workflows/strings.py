"""The string constraints of the workflow constraint language (``constraints`` has the grammar): literals, goal
fields, utterance spans, the day of a date field and the ``Key`` a field names an element by."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Union

from webagent.core.goal import TOKEN_PATTERN, Goal


def _quote(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)


# ---------------------------------------------------------------- strings


@dataclass(frozen=True)
class Lit:
    """A string literal taken from the demonstration's page."""

    value: str

    def resolve(self, goal: Goal) -> str | None:
        return self.value

    def __str__(self) -> str:
        return _quote(self.value)


@dataclass(frozen=True)
class Field:
    """The value of goal field ``name``; unresolvable (None) when the goal lacks that field."""

    name: str

    def resolve(self, goal: Goal) -> str | None:
        return goal.fields.get(self.name)

    def __str__(self) -> str:
        return f"Field({_quote(self.name)})"


@dataclass(frozen=True)
class After:
    """The ``length`` utterance tokens following the first token equal (case-insensitively) to ``anchor``."""

    anchor: str
    length: int = 1

    def resolve(self, goal: Goal) -> str | None:
        utterance = goal.utterance or ""
        tokens = list(TOKEN_PATTERN.finditer(utterance))
        for k, token in enumerate(tokens):
            if token.group().lower() == self.anchor:
                last = k + self.length
                if last >= len(tokens):
                    return None
                return utterance[tokens[k + 1].start() : tokens[last].end()]
        return None

    def __str__(self) -> str:
        return f"After({_quote(self.anchor)})" if self.length == 1 else f"After({_quote(self.anchor)},{self.length})"


_DATE_ISO = re.compile(r"^\s*(\d{4})-(\d{2})-(\d{2})\s*$")
_DATE_US = re.compile(r"^\s*(\d{1,2})/(\d{1,2})/(\d{4})\s*$")


def calendar_date(text: str) -> tuple[int, int, int] | None:
    """(year, month, day) of "2019-02-08" (what an <input type=date> holds) or "02/08/2019" (the US order that
    MiniWoB's goals and Chromium's en-US date input use); else None."""
    if m := _DATE_ISO.match(text):
        year, month, day = int(m[1]), int(m[2]), int(m[3])
    elif m := _DATE_US.match(text):
        year, month, day = int(m[3]), int(m[1]), int(m[2])
    else:
        return None
    return (year, month, day) if 1 <= month <= 12 and 1 <= day <= 31 else None


MONTHS = ("january", "february", "march", "april", "may", "june", "july", "august", "september", "october",
          "november", "december")
# Month names and their abbreviations -> month number (read in short texts only: see text_months).
MONTH_WORDS = {**{m: i for i, m in enumerate(MONTHS, 1)}, **{m[:3]: i for i, m in enumerate(MONTHS, 1)}, "sept": 9}
MONTH_TEXT_MAX_WORDS = 3  # longer texts (body text) mention months in passing


def value_month(value: str) -> int | None:
    """The month a goal value names: a month number 1-12 ("09"), a month name, or a calendar date's month."""
    text = value.strip().lower()
    if text.isdigit() and len(text) <= 2 and 1 <= int(text) <= 12:
        return int(text)
    if text in MONTH_WORDS:
        return MONTH_WORDS[text]
    date = calendar_date(text)
    return date[1] if date is not None else None


def text_months(words: list[str]) -> frozenset[int]:
    """The months a short text's lower-cased words name ("december 2016", "dec"); none past MONTH_TEXT_MAX_WORDS."""
    if not words or len(words) > MONTH_TEXT_MAX_WORDS:
        return frozenset()
    return frozenset(MONTH_WORDS[w] for w in words if w in MONTH_WORDS)


@dataclass(frozen=True)
class Day:
    """``Day(Field(name))``: the day of the month, without a leading zero, of goal field ``name`` when its value is
    a calendar date ("12/01/2016" -> "1"); unresolvable (None) otherwise."""

    name: str

    def resolve(self, goal: Goal) -> str | None:
        value = goal.fields.get(self.name)
        date = calendar_date(value) if value is not None else None
        return None if date is None else str(date[2])

    def __str__(self) -> str:
        return f"Day({Field(self.name)})"


@dataclass(frozen=True)
class Key:
    """``Key(name)`` in ``And(elementSet, Key(name))``: the elements whose id names goal field ``name`` (the id's
    words contain the name's words); none when the goal has no field ``name``."""

    name: str

    def __str__(self) -> str:
        return f"Key({_quote(self.name)})"


@dataclass(frozen=True)
class AnyField:
    """``Field(*)``: any goal field value (only as the string of a Type step)."""

    def values(self, goal: Goal) -> list[str]:
        return list(dict.fromkeys(goal.fields.values()))

    def __str__(self) -> str:
        return "Field(*)"


StringExpr = Union[Lit, Field, After, Day]


def utterance_tokens(goal: Goal) -> list[str]:
    """Lower-cased utterance tokens as After() sees them."""
    # Tokens of the utterance as written, then lower-cased (not core.goal.tokenize, which lower-cases first: a
    # few letters lower-case to two characters, "İ" to "i" + a combining dot, which the pattern splits).
    return [m.group().lower() for m in TOKEN_PATTERN.finditer(goal.utterance or "")]
