"""Goals: a natural-language utterance, structured fields, or both (the paper's two goal kinds)."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

# The one tokenizer of goal utterances (word runs and single punctuation marks), the paper's code's; workflow
# constraints (After, utterance_tokens) read utterances with it too, so their tokens are the policy's.
TOKEN_PATTERN = re.compile(r"\w+|[^\w\s]")


def tokenize(text: str) -> list[str]:
    """Lower-cased word/punctuation tokens, the tokenizer the paper's code used (``\\w+|[^\\w\\s]``)."""
    return TOKEN_PATTERN.findall(text.lower())


def token_spans(text: str) -> list[tuple[int, int]]:
    """Character spans of the tokens ``tokenize`` finds, so a span of tokens maps back to the original (cased) text."""
    return [m.span() for m in TOKEN_PATTERN.finditer(text)]


class Goal(BaseModel):
    """What the agent should achieve.

    ``fields`` keep their order (``{"task": "forward", "by": "Bob", "to": "Alice"}``); ``utterance`` is the
    instruction as a person would say it ("Forward Bob's message to Alice"). At least one must be given.
    """

    model_config = ConfigDict(frozen=True)

    utterance: str | None = None
    fields: dict[str, str] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _not_empty(self) -> Goal:
        if not self.fields and not (self.utterance and self.utterance.strip()):
            raise ValueError("a Goal needs an utterance or at least one field")
        return self

    @property
    def kind(self) -> Literal["structured", "language"]:
        """``structured`` when fields are known, else ``language`` (only the utterance)."""
        return "structured" if self.fields else "language"

    @property
    def keys(self) -> frozenset[str]:
        return frozenset(self.fields)

    def tokens(self) -> list[str]:
        return tokenize(self.utterance or "")

    def __str__(self) -> str:
        if self.utterance:
            return self.utterance
        return ", ".join(f"{k}: {v}" for k, v in self.fields.items())


# A field is closed (its values name the goal's kind, e.g. forward / reply / delete) when it has few values that
# repeat: at most the square root of the number of goals that have it, each seen twice on average. Names drawn
# from a list of a hundred repeat in a few hundred goals too, but there are many of them; one goal per value never
# repeats.
CLOSED_FIELD_REPEATS = 2.0


def closed_fields(goals: Iterable[Goal]) -> dict[str, tuple[str, ...]]:
    """The closed fields of a set of goals, each with its values (stripped, lower-cased, sorted)."""
    values: dict[str, Counter[str]] = {}
    for goal in goals:
        for key, value in goal.fields.items():
            values.setdefault(key, Counter())[value.strip().lower()] += 1
    return {key: tuple(sorted(counts)) for key, counts in values.items()
            if len(counts) * CLOSED_FIELD_REPEATS <= sum(counts.values())
            and len(counts) ** 2 <= sum(counts.values())}
