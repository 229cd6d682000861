"""Goal grounding: what goals a policy was trained on, and whether a new goal fits them before anything is done.

A policy trained on "Forward Bob's message to Alice" has no business acting on "Book a flight to Paris", on
"Delete the email" (whose email?) or on "Forward Zed's message to Alice" when no Zed is in the inbox: it would
still click the most likely element. So an exported policy carries a ``GoalProfile`` learned from the goals it
was trained on (the demos' and, from training, the episodes'), and the runtime checks each goal against it twice:

1. ``check_words`` (before a page is opened): the goal's form. A structured goal must have exactly the fields of
   some training goal. A language goal must follow a training phrasing: either one of the *templates* (a training
   utterance with its field values cut out: ``"Forward {by}'s message to {to}"``), which fills every slot, or,
   for a phrasing never seen, enough of the training phrasings' words (``min_known``) with the best-matching
   template's words (``min_overlap``), a run of other words for each of that template's slots, and, where the
   training goals are of several kinds, one of the words that tell the kinds apart ("Print the email from Pilar"
   has only words that every kind's phrasings use: it asks for none of them).
2. ``check_page`` (on the first observation, before the first action): the slots that every training goal
   found on its first page (the sender of the email to forward; not the recipient, who is typed) must be on this
   page too.

Fields whose values come from a small closed set (``task``: forward / reply / delete, each seen several times)
stay in the templates as words rather than slots: they are the goal's kind, not something to look up.

Everything here is learned from the training goals; nothing names a task. Pure Python (no numpy, no browser).
"""

from __future__ import annotations

import re
from functools import lru_cache
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.dom import DOMElement
from webagent.core.goal import Goal, closed_fields, tokenize
from webagent.core.observation import Observation
from webagent.core.text import CONTROL_CHARS

GOAL_PROFILE_FILE = "goal_profile.json"  # in a training run's folder, for `webagent export` to put in the manifest
MAX_TEMPLATES = 500  # distinct phrasings kept; beyond this a profile adds little and the manifest grows
MAX_WORDS = 5000
_SLOT = re.compile(r"\{([^{}]+)\}")
_QUOTES = frozenset('"\u201c\u201d')
_RUN_ENDS = frozenset(".,;:!?")


class GroundingThresholds(BaseModel):
    """How close an unseen phrasing must be to the training phrasings (fractions of words)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    min_known: float = Field(default=0.5, ge=0, le=1, description="share of the goal's words that training "
                             "phrasings use (the rest must fill slots)")
    min_overlap: float = Field(default=0.4, ge=0, le=1, description="Jaccard overlap of the goal's known words "
                               "with the best-matching template's words")


class GoalProfile(BaseModel):
    """What the goals a policy was trained on looked like (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_goals: int = Field(ge=0)
    key_sets: tuple[tuple[str, ...], ...] = Field(default=(), description="the field names of the training goals")
    closed_fields: dict[str, tuple[str, ...]] = Field(default_factory=dict,
                                                      description="fields with a small closed set of values")
    page_fields: dict[str, tuple[str, ...]] = Field(
        default_factory=dict, description="fields whose value was on every first page, with the kinds of element "
        "(tag and classes) that showed it")
    templates: tuple[str, ...] = Field(default=(), description="training utterances with slots cut out")
    words: tuple[str, ...] = Field(default=(), description="the templates' words")
    kind_words: tuple[str, ...] = Field(default=(), description="words only some goal kinds' phrasings use "
                                        "(an unseen phrasing must have one, or it names no kind it was trained for)")
    thresholds: GroundingThresholds = GroundingThresholds()


class GoalRefused(ValueError):
    """A goal the policy should not act on; the message says why."""


@dataclass(frozen=True)
class Grounding:
    """How a goal fits a profile: ``fields`` filled from its words (exact template) or None (unseen phrasing),
    and the slots that must be on the first page (values when known, else how many runs must be)."""

    template: str | None
    fields: dict[str, str] | None
    page_values: tuple[str, ...]
    page_runs: tuple[tuple[str, ...], ...]  # unseen phrasing: candidate word runs for the page slots
    page_slots: int
    known: float
    overlap: float
    page_kinds: tuple[str, ...] = ()  # the element kinds that showed page slots in training


# --- building a profile -----------------------------------------------------------------------------------


def words_of(text: str) -> list[str]:
    """The word tokens (lower-cased, punctuation dropped) the profile compares."""
    return [t for t in tokenize(text) if t[0].isalnum() or t[0] == "_"]


def _phrase(words: Sequence[str]) -> str:
    return " " + " ".join(words) + " "


MAX_ELEMENT_KINDS = 50


def element_kind(element: DOMElement) -> str:
    """What sort of element shows a value: its tag and class names ("span.sender"), not its text or place."""
    return ".".join([element.tag, *sorted(element.classes)])


def _texts(obs: Observation) -> list[tuple[str, str]]:
    """(padded words, kind) of every element with text, so ``" bob " in words`` means it mentions Bob."""
    return [(_phrase(words_of(e.text)), element_kind(e)) for e in obs.elements if e.text]


def kinds_showing(value: str, texts: Sequence[tuple[str, str]]) -> set[str]:
    """The kinds of the elements whose text mentions ``value`` (as whole words)."""
    words = words_of(value)
    if not words:
        return set()
    phrase = _phrase(words)
    return {kind for text, kind in texts if phrase in text}


def template_of(goal: Goal, closed: dict[str, tuple[str, ...]]) -> str | None:
    """The utterance with each open field's value replaced by ``{key}`` (longest values first, whole words)."""
    if not goal.utterance:
        return None
    text = goal.utterance.strip()
    for key, value in sorted(goal.fields.items(), key=lambda kv: -len(kv[1])):
        if key in closed or not value.strip():
            continue
        pattern = re.compile(rf"(?<!\w){re.escape(value.strip())}(?!\w)", re.IGNORECASE)
        text = pattern.sub("{" + key + "}", text)
    return text


def _kind_words(kinds_of_word: dict[str, set[tuple[str, ...]]]) -> tuple[str, ...]:
    """The words that tell goal kinds apart: used by the phrasings of some kinds but not of all. None when the
    training goals are of one kind (or have no closed field to tell kinds by)."""
    every = set().union(*kinds_of_word.values()) if kinds_of_word else set()
    if len(every) < 2:
        return ()
    return tuple(sorted(w for w, kinds in kinds_of_word.items() if len(kinds) < len(every)))[:MAX_WORDS]


def build_profile(examples: Iterable[tuple[Goal, Observation | None]],
                  thresholds: GroundingThresholds | None = None) -> GoalProfile:
    """A profile from training goals, each with its episode's first observation (None when unknown)."""
    pairs = list(examples)
    closed = closed_fields(goal for goal, _ in pairs)
    page_counts: Counter[str] = Counter()
    seen_counts: Counter[str] = Counter()
    kinds: dict[str, dict[str, None]] = {}
    templates: dict[str, None] = {}
    kinds_of_word: dict[str, set[tuple[str, ...]]] = {}  # which goal kinds' phrasings use each word
    for goal, obs in pairs:
        if obs is not None:
            texts = _texts(obs)
            for key, value in goal.fields.items():
                if key not in closed:
                    seen_counts[key] += 1
                    showing = kinds_showing(value, texts)
                    page_counts[key] += bool(showing)
                    for kind in sorted(showing):
                        if len(kinds.setdefault(key, {})) < MAX_ELEMENT_KINDS:
                            kinds[key].setdefault(kind, None)
        template = template_of(goal, closed)
        if template is not None and len(templates) < MAX_TEMPLATES:
            templates.setdefault(template, None)
            kind = tuple(goal.fields.get(key, "").strip().lower() for key in sorted(closed))
            for word in template_words(template):
                kinds_of_word.setdefault(word, set()).add(kind)
    words: dict[str, None] = {}
    for template in templates:
        for word in template_words(template):
            words.setdefault(word, None)
    for options in closed.values():
        for value in options:
            for word in words_of(value):
                words.setdefault(word, None)
    return GoalProfile(
        n_goals=len(pairs),
        key_sets=tuple(sorted({tuple(sorted(goal.fields)) for goal, _ in pairs if goal.fields})),
        closed_fields=closed,
        page_fields={k: tuple(kinds[k]) for k, n in sorted(seen_counts.items()) if n and page_counts[k] == n},
        templates=tuple(templates),
        words=tuple(list(words)[:MAX_WORDS]),
        kind_words=_kind_words(kinds_of_word),
        thresholds=thresholds or GroundingThresholds(),
    )


# --- checking a goal ----------------------------------------------------------------------------------------


def check_text(text: str, what: str = "goal") -> str:
    """``text`` stripped; GoalRefused when it is empty or holds control characters (leading and trailing
    whitespace, a pasted line's newline included, is dropped first)."""
    stripped = text.strip()
    if not stripped:
        raise GoalRefused(f"the {what} is empty")
    if CONTROL_CHARS.search(stripped):
        bad = sorted({f"U+{ord(c):04X}" for c in CONTROL_CHARS.findall(stripped)})
        raise GoalRefused(f"the {what} contains control characters ({', '.join(bad[:5])}); refusing it")
    return stripped


@lru_cache(maxsize=4 * MAX_TEMPLATES)  # every goal is matched against every template of its policy
def _template_regex(template: str) -> tuple[re.Pattern[str], tuple[str, ...]]:
    keys: list[str] = []
    parts: list[str] = []
    last = 0
    for match in _SLOT.finditer(template):
        parts.append(re.escape(template[last:match.start()]))
        parts.append(r"(.+?)")
        keys.append(match.group(1))
        last = match.end()
    parts.append(re.escape(template[last:].rstrip(".!?")))
    return re.compile("^" + "".join(parts) + r"\s*[.!?]?$", re.IGNORECASE | re.DOTALL), tuple(keys)


@lru_cache(maxsize=4 * MAX_TEMPLATES)
def template_words(template: str) -> tuple[str, ...]:
    """A template's words, its slots left out."""
    return tuple(words_of(_SLOT.sub(" ", template)))


def _slots(template: str) -> list[str]:
    return _SLOT.findall(template)


def check_words(goal: Goal, profile: GoalProfile) -> Grounding:
    """How ``goal`` fits the training goals, judged from its words alone; GoalRefused when it does not."""
    for key, value in goal.fields.items():
        check_text(key, "goal's field name")
        check_text(value, f"goal's field {key!r}")
    if goal.utterance is not None and goal.utterance.strip():
        check_text(goal.utterance)
    if goal.fields:
        return _check_fields(goal, profile)
    return _check_utterance(goal.utterance or "", profile)


def _check_fields(goal: Goal, profile: GoalProfile) -> Grounding:
    keys = tuple(sorted(goal.fields))
    if profile.key_sets and keys not in profile.key_sets:
        nearest = min(profile.key_sets, key=lambda ks: len(set(ks) ^ set(keys)))
        missing, extra = sorted(set(nearest) - set(keys)), sorted(set(keys) - set(nearest))
        raise GoalRefused(f"the goal's fields {list(keys)} are not those of any training goal (nearest "
                          f"{list(nearest)}: {'missing ' + str(missing) if missing else ''}"
                          f"{'; ' if missing and extra else ''}{'unknown ' + str(extra) if extra else ''})")
    for key, options in profile.closed_fields.items():
        if key in goal.fields and goal.fields[key].strip().lower() not in options:
            raise GoalRefused(f"the goal's {key} {goal.fields[key]!r} is none of the trained {list(options)}")
    page = tuple(goal.fields[k] for k in profile.page_fields if k in goal.fields)
    return Grounding(None, dict(goal.fields), page, (), len(page), 1.0, 1.0, _kinds(profile, profile.page_fields))


def _check_utterance(utterance: str, profile: GoalProfile) -> Grounding:
    text = check_text(utterance)
    if not profile.templates:
        return Grounding(None, None, (), (), 0, 1.0, 1.0)
    for template in profile.templates:
        pattern, keys = _template_regex(template)
        match = pattern.match(text)
        if match:
            fields = dict(zip(keys, (g.strip() for g in match.groups()), strict=True))
            page = tuple(fields[k] for k in keys if k in profile.page_fields)
            return Grounding(template, fields, page, (), len(page), 1.0, 1.0, _kinds(profile, keys))
    vocabulary = set(profile.words)
    known, runs = _split(text, vocabulary)
    if not known and not runs:
        raise GoalRefused(f"the goal {text!r} has no words")
    # Each run of other words may fill one slot, so it counts once: a long reply message is one filler.
    share = len(known) / (len(known) + len(runs))
    best, overlap = max(((t, _jaccard(set(known), set(template_words(t)))) for t in profile.templates),
                        key=lambda pair: pair[1])
    limits = profile.thresholds
    closest = best.replace("{", "<").replace("}", ">")
    if share < limits.min_known or overlap < limits.min_overlap:
        raise GoalRefused(f"the goal {text!r} is unlike the goals this policy was trained on ({share:.0%} of its "
                          f"words are theirs, {overlap:.0%} overlap with the closest phrasing {closest!r})")
    if profile.kind_words and not set(known) & set(profile.kind_words):
        raise GoalRefused(f"the goal {text!r} has none of the words that tell the kinds of goal this policy was "
                          f"trained on apart ({', '.join(_kinds_named(profile))})")
    slots = _slots(best)
    if len(runs) < len(slots):
        raise GoalRefused(f"the goal {text!r} leaves {len(slots) - len(runs)} of the {len(slots)} slots of its "
                          f"closest phrasing {closest!r} unfilled")
    page_slots = sum(1 for s in slots if s in profile.page_fields)
    return Grounding(None, None, (), tuple(runs), page_slots, share, overlap, _kinds(profile, slots))


def _kinds(profile: GoalProfile, keys: Iterable[str]) -> tuple[str, ...]:
    return tuple(sorted({kind for key in keys for kind in profile.page_fields.get(key, ())}))


def _kinds_named(profile: GoalProfile) -> list[str]:
    return [v for values in profile.closed_fields.values() for v in values] or ["its training goals"]


def _jaccard(a: set[str], b: set[str]) -> float:
    return len(a & b) / len(a | b) if a | b else 0.0


def _split(text: str, vocabulary: set[str]) -> tuple[list[str], list[tuple[str, ...]]]:
    """The goal's words that training phrasings use, and the runs of other words between them. A quoted span is
    one run whatever its words (a reply's message), and sentence punctuation ends a run."""
    known: list[str] = []
    runs: list[tuple[str, ...]] = []
    current: list[str] = []
    quoted = False

    def close() -> None:
        if current:
            runs.append(tuple(current))
            current.clear()

    for token in tokenize(text):
        if token in _QUOTES:
            close()
            quoted = not quoted
        elif not (token[0].isalnum() or token[0] == "_"):
            if token in _RUN_ENDS and not quoted:
                close()
        elif quoted or token not in vocabulary:
            current.append(token)
        else:
            close()
            known.append(token)
    close()
    return known, runs


def check_page(grounding: Grounding, obs: Observation) -> None:
    """GoalRefused when the slots that training goals always found on their first page are not on this one,
    shown by the same kinds of element (a sender's name in a sender line, not the word "Inbox" in a heading)."""
    if not grounding.page_slots:
        return
    texts = _texts(obs)
    kinds = set(grounding.page_kinds)
    missing = [v for v in grounding.page_values if not kinds_showing(v, texts) & kinds]
    if missing:
        raise GoalRefused(f"nothing on the page shows {', '.join(repr(m) for m in missing)} where this kind of "
                          "goal finds it on the page it starts from")
    if grounding.fields is None:
        found = sum(any(kinds_showing(w, texts) & kinds for w in run) for run in grounding.page_runs)
        if found < grounding.page_slots:
            raise GoalRefused(f"none of the goal's words {[' '.join(r) for r in grounding.page_runs]} is on the "
                              "page where this kind of goal finds what it names")
