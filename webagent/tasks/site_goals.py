"""A site spec's own goal sampler, and the parser that turns a person's words back into the same goal.

A spec lists goal *kinds*. Each kind has field templates over the spec's value lists, phrasings split into the
ones training uses (``train``) and the ones kept for testing (``test``), and the *items* its set-up must put on the
page (a todo to complete, say). ``{name}`` in a template is a field of the goal where the goal has that field,
else a fresh draw from the value list ``name``; within one goal no value is drawn twice. Value lists may be split
like phrasings, so a test goal also names things training never saw::

    "goals": {
      "values": {"titles": {"train": ["buy milk", "walk the dog"], "test": ["water the plants"]}},
      "kinds": {
        "complete": {"fields": {"title": "{titles}"},
                     "phrasings": {"train": ["Mark \\"{title}\\" as done"], "test": ["Tick off \\"{title}\\""]},
                     "items": [{"title": "{title}", "completed": false}]}},
      "distractors": {"count": [1, 4], "item": {"title": "{titles}", "completed": 0.3}}}

An item is a record of templates (strings) and flags: ``true``/``false``, or a number, the chance that the flag
is set. The goal's fields also hold its kind (under ``kind_field``), which is what a success predicate switches on.

Parsing: every phrasing becomes a regular expression with one named group per field, matched case-insensitively,
with any kind of quote matching any other (or none) and runs of white space matching each other; where several
phrasings match, the one with the most literal text wins ("Add {title} to the list" over "Add {title}").
"""

from __future__ import annotations

import random
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from webagent.core import Goal
from webagent.core.errors import WebAgentError
from webagent.tasks.base import Split

PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
# People quote a title with whatever their keyboard gives them, or not at all: a phrasing's quote stands for any
# of these, or for none.
QUOTES = "\"'\u201c\u201d\u2018\u2019`"
_QUOTE_CLASS = "[" + re.escape(QUOTES) + "]?"
# A sentence's closing full stop or exclamation mark is optional in what a person types.
_END = r"\s*[.!]?\s*$"

Item = dict[str, str | bool]


class SiteGoalError(WebAgentError, ValueError):
    """A goal the spec's sampler cannot use (words that match no phrasing, a kind it does not have)."""


class SplitValues(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    train: list[str] = Field(min_length=1)
    test: list[str] = Field(min_length=1)

    def of(self, split: Split) -> list[str]:
        return self.train if split == "train" else self.test


class Distractors(BaseModel):
    """Other items the set-up enters besides the ones the goal needs, so the page is not the goal alone."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    count: tuple[int, int] = Field(description="[min, max] items, drawn uniformly")
    item: dict[str, str | bool | float] = Field(description="templates over value lists, and flags (see items)")

    @model_validator(mode="after")
    def _range(self) -> Distractors:
        low, high = self.count
        if not 0 <= low <= high:
            raise ValueError(f"distractors.count {list(self.count)}: need 0 <= min <= max")
        return self


class GoalKind(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    fields: dict[str, str] = Field(default_factory=dict, description="field -> template over value lists")
    phrasings: SplitValues = Field(description="templates over the fields; train and test ones")
    items: list[dict[str, str | bool | float]] = Field(
        default_factory=list, description="what the set-up enters for this goal: templates and flags")
    distractors: Distractors | None = Field(default=None, description="instead of the sampler's distractors")
    weight: float = Field(default=1.0, gt=0, description="how often this kind is drawn, relative to the others")


class GoalSampler(BaseModel):
    """``goals`` of a site spec (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    kind_field: str = Field(default="kind", description="the field naming the goal's kind")
    values: dict[str, list[str] | SplitValues] = Field(default_factory=dict, description="value lists")
    kinds: dict[str, GoalKind] = Field(min_length=1)
    distractors: Distractors | None = None
    _compiled: list[tuple[str, int, re.Pattern[str]]] | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _names_resolve(self) -> GoalSampler:
        lists = set(self.values)
        for name, kind in self.kinds.items():
            fields = set(kind.fields)
            if self.kind_field in fields:
                raise ValueError(f"goal kind {name!r}: field {self.kind_field!r} is the kind itself")
            if fields & lists:
                raise ValueError(f"goal kind {name!r}: {sorted(fields & lists)} name both a field and a value list")
            for field, template in kind.fields.items():
                _must_use(template, lists, f"goal kind {name!r}, field {field!r}", "value list")
            for phrasing in (*kind.phrasings.train, *kind.phrasings.test):
                _must_use(phrasing, fields, f"goal kind {name!r}, phrasing {phrasing!r}", "field")
                missing = fields - set(PLACEHOLDER.findall(phrasing))
                if missing:  # the words must say every field, or parsing cannot give it back
                    raise ValueError(f"goal kind {name!r}: phrasing {phrasing!r} does not say {sorted(missing)}")
            for item in kind.items:
                for value in item.values():
                    if isinstance(value, str):
                        _must_use(value, fields | lists, f"goal kind {name!r}, item {item}", "field or value list")
            for distractors in (kind.distractors, self.distractors):
                for value in (distractors.item.values() if distractors is not None else ()):
                    if isinstance(value, str):
                        _must_use(value, lists, f"distractor item {distractors.item}", "value list")
            self._enough_values(name, kind)
        return self

    def _enough_values(self, name: str, kind: GoalKind) -> None:
        """Every goal of the kind can be drawn: no value list runs out of distinct values in either split."""
        wanted: dict[str, int] = {}

        def count(template: str, fields: set[str], times: int = 1) -> None:
            for used in PLACEHOLDER.findall(template):
                if used not in fields:
                    wanted[used] = wanted.get(used, 0) + times

        for template in kind.fields.values():
            count(template, set())
        for item in kind.items:
            for value in item.values():
                if isinstance(value, str):
                    count(value, set(kind.fields))
        distractors = kind.distractors or self.distractors
        for value in (distractors.item.values() if distractors is not None else ()):
            if isinstance(value, str):
                count(value, set(), distractors.count[1])
        for list_name, n in wanted.items():
            for split in ("train", "test"):
                if len(set(self.values_of(list_name, split))) < n:
                    raise ValueError(f"goal kind {name!r} draws up to {n} values from {list_name!r}; its {split} "
                                     f"list has {len(set(self.values_of(list_name, split)))}")

    # --- drawing ---------------------------------------------------------------------------------------------

    def values_of(self, name: str, split: Split) -> list[str]:
        values = self.values[name]
        return values.of(split) if isinstance(values, SplitValues) else values

    def sample(self, rng: random.Random, split: Split) -> SiteGoal:
        names = list(self.kinds)
        kind = rng.choices(names, weights=[self.kinds[n].weight for n in names])[0]
        draw = _Draws(self, rng, split)
        fields = {field: draw.render(template, {}) for field, template in self.kinds[kind].fields.items()}
        utterance = _render(rng.choice(self.kinds[kind].phrasings.of(split)), fields.__getitem__)
        return self._with_items(kind, fields, utterance, draw)

    def for_fields(self, kind: str, fields: dict[str, str], utterance: str | None, rng: random.Random,
                   split: Split) -> SiteGoal:
        """The goal a person gave (its kind and fields known), with the items its set-up needs drawn by ``rng``."""
        if kind not in self.kinds:
            raise SiteGoalError(f"no goal kind {kind!r} (the spec has {sorted(self.kinds)})")
        missing = set(self.kinds[kind].fields) - set(fields)
        if missing:
            raise SiteGoalError(f"a {kind!r} goal needs the fields {sorted(missing)}")
        draw = _Draws(self, rng, split, taken=fields.values())
        return self._with_items(kind, {f: fields[f] for f in self.kinds[kind].fields}, utterance, draw)

    def _with_items(self, kind: str, fields: dict[str, str], utterance: str | None, draw: _Draws) -> SiteGoal:
        spec = self.kinds[kind]
        items = [draw.item(template, fields) for template in spec.items]
        distractors = spec.distractors or self.distractors
        if distractors is not None:
            low, high = distractors.count
            items += [draw.item(distractors.item, {}) for _ in range(draw.rng.randint(low, high))]
        draw.rng.shuffle(items)  # the goal's own item is not always first on the page
        goal = Goal(utterance=utterance, fields={self.kind_field: kind, **fields})
        return SiteGoal(goal=goal, items=items)

    # --- parsing ---------------------------------------------------------------------------------------------

    def parse(self, utterance: str) -> tuple[str, dict[str, str]] | None:
        """(kind, fields) of the phrasing ``utterance`` matches best, or None when it matches none."""
        best: tuple[int, str, dict[str, str]] | None = None
        for kind, literal, pattern in self._patterns():
            match = pattern.match(utterance)
            if match is not None and (best is None or literal > best[0]):
                fields = {k: _unquote(v) for k, v in match.groupdict().items()}
                if all(fields.values()):
                    best = (literal, kind, fields)
        return None if best is None else (best[1], best[2])

    def _patterns(self) -> list[tuple[str, int, re.Pattern[str]]]:
        if self._compiled is None:
            self._compiled = [(kind, len(PLACEHOLDER.sub("", p)), phrasing_pattern(p))
                              for kind, spec in self.kinds.items()
                              for p in (*spec.phrasings.train, *spec.phrasings.test)]
        return self._compiled

    def phrasings(self, split: Split | None = None) -> list[str]:
        return [p for spec in self.kinds.values()
                for p in (spec.phrasings.of(split) if split else (*spec.phrasings.train, *spec.phrasings.test))]


@dataclass(frozen=True)
class SiteGoal:
    """A drawn (or parsed) goal and the items the set-up enters for it."""

    goal: Goal
    items: list[Item]


class _Draws:
    """Values for one goal: drawn from the split's lists, never the same value twice."""

    def __init__(self, sampler: GoalSampler, rng: random.Random, split: Split, taken: Iterable[str] = ()) -> None:
        self.sampler, self.rng, self.split = sampler, rng, split
        self.used: set[str] = set(taken)

    def draw(self, name: str) -> str:
        left = [v for v in self.sampler.values_of(name, self.split) if v not in self.used]
        if not left:
            raise SiteGoalError(f"value list {name!r} ({self.split}) has too few values for one goal")
        value = self.rng.choice(left)
        self.used.add(value)
        return value

    def render(self, template: str, fields: dict[str, str]) -> str:
        return _render(template, lambda name: fields[name] if name in fields else self.draw(name))

    def item(self, template: dict[str, str | bool | float], fields: dict[str, str]) -> Item:
        item: Item = {}
        for key, value in template.items():
            if isinstance(value, str):
                item[key] = self.render(value, fields)
            elif isinstance(value, bool):
                item[key] = value
            else:  # a chance
                item[key] = self.rng.random() < value
        return item


def _render(template: str, value: Callable[[str], str]) -> str:
    return PLACEHOLDER.sub(lambda m: value(m.group(1)), template)


def _must_use(template: str, allowed: set[str], where: str, what: str) -> None:
    unknown = set(PLACEHOLDER.findall(template)) - allowed
    if unknown:
        raise ValueError(f"{where}: {sorted(unknown)} is no {what}")


def phrasing_pattern(phrasing: str) -> re.Pattern[str]:
    """The regular expression a phrasing's utterances match (one named group per field)."""
    parts, seen, at = [r"^\s*"], set(), 0
    for match in PLACEHOLDER.finditer(phrasing):
        parts.append(_literal(phrasing[at:match.start()]))
        name = match.group(1)
        parts.append(f"(?P={name})" if name in seen else f"(?P<{name}>.+?)")
        seen.add(name)
        at = match.end()
    parts.append(_literal(phrasing[at:].rstrip(" .!")))
    return re.compile("".join(parts) + _END, re.IGNORECASE | re.DOTALL)


def _literal(text: str) -> str:
    out = []
    for token in re.findall(r"\s+|.", text, re.DOTALL):
        out.append(r"\s+" if token.isspace() else _QUOTE_CLASS if token in QUOTES else re.escape(token))
    return "".join(out)


def _unquote(value: str) -> str:
    value = value.strip()
    while len(value) >= 2 and value[0] in QUOTES and value[-1] in QUOTES:
        value = value[1:-1].strip()
    return value
