"""Goal units (one per field of a structured goal, one per token of an utterance), the word shapes of utterance
tokens, and the goal-match features of each element against each unit (numpy only)."""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Iterable, Sequence

import numpy as np

from webagent.core.dom import DOMElement
from webagent.core.goal import Goal, token_spans
from webagent.policies.featurizer_config import FeaturizationError, FeaturizerConfig
from webagent.policies.page_structure import kind_positions
from webagent.policies.wordnet import WordNet
from webagent.workflows.colours import colour_matches, unit_colour
from webagent.workflows.scene import class_words, normalize_text, signed_words
from webagent.workflows.strings import calendar_date, text_months, value_month

# Goal-match channels of ``match[e, u, c]``.
MATCH_CHANNELS: tuple[str, ...] = (
    "unit_contains_text",  # the reference code's rule: the goal value contains the element's normalised text
    "text_mentions_unit",  # the element's words contain the unit's words as a contiguous phrase
    "value_mentions_unit",  # the element's current value contains the unit's words (e.g. already typed)
    "names_mention_unit",  # the element's id and class names contain the unit's words: icon buttons such as
    #                        <span class="email-reply"> have no text, and "reply" in the goal names them
    "similar_to_unit",  # a word of a short element text and a word of the unit are WordNet-related ("huge" for
    #                     the goal's "big"); all zeros when the featurizer runs without WordNet (``synonyms``)
    "names_unit_date",  # a short element text names the month of a unit that is a month number ("09") or a date
    #                     ("09/15/2016"), or is the day of a date unit ("15") on a page that names the unit's month
    #                     or none: a date picker's header and, once it shows the goal's month, the day cell.
    #                     Without it "December" and the goal's "09" share nothing, and whether the picker shows the
    #                     goal's month (click the day) or not (go to the previous one) cannot be read off the page
    "unit_is_place",  # the unit is an ordinal ("3rd", "third", "last") and the element stands there among the
    #                   elements of its kind (page_structure.kind_positions): "the 2nd input", "the last item"
    "said_with_unit",  # the utterance says the element's text or id, of two or more words, as written, and the
    #                    unit is part of what it says: "(2,-1)" names the circle with id "(2,-1)" and its fields x
    #                    and y, where matching each number alone also names "(-1,2)"
    "colour_is_unit",  # the unit is a CSS colour name and the element shows that colour (colours.element_colours):
    #                    "a red circle", an "olive" swatch, which no word of the page names
    "shade_of_unit",  # the unit is a basic colour term and the element shows a colour of its hue family, or the
    #                   term's own colour: "the shades of green", pale and dark
    "starts_with_unit",  # the element's short text begins with the unit and is longer: "starts with 'Ma'"
    "ends_with_unit",  # the element's short text ends with the unit and is longer: "and ends with 'te'" (whole
    #                    words are text_mentions_unit's)
)
# Word shapes of utterance tokens, the keys of a language goal's units (``FeaturizerConfig.utterance_keys``).
# Hashed pieces say what a word is spelt like; these say what the paper's frozen GloVe vectors (and its random
# vectors for first names) told its DOMnet, and what unseen phrasings need: which tokens are names. A name is
# capitalised, usually not sentence-initial, unknown to WordNet, and the sender is on the page while the
# recipient is not; a reply's message is quoted.
UTTERANCE_SHAPES: tuple[str, ...] = (
    "capitalized", "upper", "lower", "number", "punctuation",  # at most one of these (none: a sentence's capital)
    "initial",  # first token, or first after . ! ? :
    "quoted",  # inside double quotes
    "known",  # WordNet has the word (only when the featurizer has WordNet, see ``synonyms``)
    "on_page",  # some element's text mentions it (the text_mentions_unit channel)
)
SENTENCE_ENDS = frozenset(".!?:")
QUOTE_CHARS = frozenset('"\u201c\u201d')
# Single quotes around a title read as the double quote: people write 'buy milk' as often as "buy milk", and
# training goals tend to use one of the two. Between two letters or digits one is an apostrophe ("Bob's").
SINGLE_QUOTES = frozenset("'\u2018\u2019")
SIMILAR_MAX_WORDS = 3  # texts and units longer than this are not compared word by word (body text, sentences)
SIMILAR_MIN_CHARS = 3  # shorter words ("to", "a") have too many unrelated senses


@lru_cache(maxsize=65536)
def _words(text: str) -> str:
    """Space-joined lower-cased word tokens (punctuation dropped, a number's sign kept), padded with spaces for
    phrase containment."""
    return " " + " ".join(signed_words(text)) + " "


def goal_view(goal: Goal, config: FeaturizerConfig) -> Goal:
    """The goal as the network sees it (see ``FeaturizerConfig.goal_view``)."""
    if config.goal_view == "language" and goal.fields and goal.utterance:
        return Goal(utterance=goal.utterance)
    return goal


def goal_units(goal: Goal, config: FeaturizerConfig) -> tuple[list[str], list[str], list[tuple[int, int]]]:
    """(keys, unit texts, char spans): one unit per field for structured goals, per utterance token otherwise."""
    if goal.kind == "structured":
        keys, texts, spans = list(goal.fields), list(goal.fields.values()), []
    else:
        utterance = goal.utterance or ""
        spans = token_spans(utterance)
        keys, texts = [""] * len(spans), [unit_token(utterance, a, b) for a, b in spans]
    if len(texts) > config.max_goal_units:
        if config.on_overflow == "error":
            raise FeaturizationError(
                f"goal {str(goal)[:60]!r}: {len(texts)} units > max_goal_units={config.max_goal_units}"
            )
        keys, texts, spans = keys[: config.max_goal_units], texts[: config.max_goal_units], spans[: config.max_goal_units]
    return keys, texts, spans


def unit_token(utterance: str, start: int, end: int) -> str:
    """The token at ``utterance[start:end]`` as a unit reads it: any quotation mark is '"' (see SINGLE_QUOTES)."""
    token = utterance[start:end]
    if token in QUOTE_CHARS:
        return '"'
    if token in SINGLE_QUOTES:
        before = utterance[start - 1] if start else " "
        after = utterance[end] if end < len(utterance) else " "
        if not (before.isalnum() and after.isalnum()):
            return '"'
    return token


def utterance_shapes(utterance: str, spans: Sequence[tuple[int, int]], on_page: Sequence[bool],
                     wordnet: WordNet | None) -> list[list[str]]:
    """The UTTERANCE_SHAPES of each token of ``utterance`` (``spans`` from ``goal_units``)."""
    out, previous, quotes = [], "", 0
    for i, (a, b) in enumerate(spans):
        token = unit_token(utterance, a, b)
        initial = i == 0 or previous in SENTENCE_ENDS
        if not token[0].isalnum():
            shape = ["punctuation"]
        elif any(ch.isdigit() for ch in token):
            shape = ["number"]
        elif token.isupper() and len(token) > 1:
            shape = ["upper"]
        elif token[0].isupper():
            # every sentence starts with a capital, so there it says nothing: a policy that read "Get" in
            # "Get NAME email ..." as capitalised took it for a name (0.31 on email-inbox-forward-nl's test
            # phrasing; lower-cased "get" 28 of 30)
            shape = [] if initial else ["capitalized"]
        else:
            shape = ["lower"]
        if initial:
            shape.append("initial")
        is_quote = token in QUOTE_CHARS
        if quotes % 2 and not is_quote:
            shape.append("quoted")
        if wordnet is not None and token.isalpha() and wordnet.senses(token.lower()):
            shape.append("known")
        if on_page[i]:
            shape.append("on_page")
        quotes += is_quote
        previous = token
        out.append(shape)
    return out


@lru_cache(maxsize=4096)
def instruction_readings(utterance: str, vocabulary: frozenset[str], wordnet: WordNet) -> tuple[str, ...]:
    """What each token of ``utterance`` reads as (see ``FeaturizerConfig.instruction_words``): itself, or for a
    word outside quotes that the training instructions never used, the instruction words WordNet relates it to,
    those sharing a sense with it if any, else those one step away. Quoted text is a value to match or type, not
    an instruction, so it always reads as itself. Cached: every step of an episode reads the same goal."""
    out, quotes = [], 0
    for a, b in token_spans(utterance):
        token = unit_token(utterance, a, b)
        if token in QUOTE_CHARS:
            quotes += 1
        reading = token
        if not quotes % 2 and token.isalpha():
            reading = _read_as(token.lower(), vocabulary, wordnet) or token
        out.append(reading)
    return tuple(out)


def _read_as(word: str, vocabulary: frozenset[str], wordnet: WordNet) -> str | None:
    if word in vocabulary or len(word) < SIMILAR_MIN_CHARS:
        return None
    return _related_words(word, vocabulary, wordnet)


@lru_cache(maxsize=65536)
def _related_words(word: str, vocabulary: frozenset[str], wordnet: WordNet) -> str | None:
    # Verb senses only: an instruction's kind is in its verbs ("erase", "tick"), and nouns and adjectives relate
    # title words to instruction words by accident ("old" and "complete" share an adjective sense). Of a verb's
    # senses, the most common one that reaches an instruction word decides (WordNet lists a word's senses most
    # frequent first): "drop" reaches "remove" by its fifth sense (shed, throw away) and "change" only by its
    # twelfth, and reading it as both sends a delete down a rename's path. At the same sense, a word that shares
    # it beats one a step away.
    senses = _ranked_verb_senses(word, wordnet)
    if not senses:
        return None
    candidates = sorted(v for v in vocabulary if len(v) >= SIMILAR_MIN_CHARS)
    known = {v: frozenset(_ranked_verb_senses(v, wordnet)) for v in candidates}
    for sense in senses:
        words = [v for v in candidates if sense in known[v]]
        if not words:
            near = set(wordnet.pointers_of(sense))
            words = [v for v in candidates if not near.isdisjoint(known[v])]
        if words:
            return " ".join(words)
    return None


def _ranked_verb_senses(word: str, wordnet: WordNet) -> list[tuple[str, int]]:
    """``word``'s verb senses, most frequent first (over its base forms, in order)."""
    ranked: dict[tuple[str, int], None] = {}
    for base in wordnet.base_forms(word.lower(), "v"):
        for offset in wordnet.synsets(base, "v"):
            ranked.setdefault(("v", offset), None)
    return list(ranked)


def instruction_vocabulary(goals: Iterable[Goal]) -> tuple[str, ...]:
    """The words of ``goals``' utterances outside their field values and quotes, lower-cased, sorted."""
    words: set[str] = set()
    for goal in goals:
        utterance = goal.utterance or ""
        for value in sorted(goal.fields.values(), key=len, reverse=True):
            if value.strip():
                utterance = utterance.replace(value, " ")
        spans = token_spans(utterance)
        quoted = [token in QUOTE_CHARS for token in (unit_token(utterance, a, b) for a, b in spans)]
        inside = 0
        for (a, b), is_quote in zip(spans, quoted, strict=True):
            inside += is_quote
            token = utterance[a:b].lower()
            if not is_quote and not inside % 2 and token.isalpha():
                words.add(token)
    return tuple(sorted(words))


def match_features(leaves: Sequence[DOMElement], unit_texts: Sequence[str], wordnet: WordNet | None = None,
                   utterance: str = "", spans: Sequence[tuple[int, int]] = ()) -> np.ndarray:
    """[E, U, len(MATCH_CHANNELS)] float32 of 0/1; see MATCH_CHANNELS. ``utterance``: the goal's, for
    said_with_unit; ``spans``: the units' character spans in it (a language goal's tokens; none for fields)."""
    out = np.zeros((len(leaves), len(unit_texts), len(MATCH_CHANNELS)), dtype=np.float32)
    unit_norm = [normalize_text(u) for u in unit_texts]
    unit_words = [_words(u) for u in unit_texts]
    unit_similar = [_similar_words(u) for u in unit_texts]
    unit_dates = [_unit_date(u) for u in unit_texts]
    dated = any(month is not None for month, _ in unit_dates)
    page_months = frozenset().union(*(_text_date_parts(el.text)[0] for el in leaves)) if dated else frozenset()
    if utterance:
        said = utterance.lower()
        for e, el in enumerate(leaves):
            for start, end in _said_at(said, el.text) + _said_at(said, el.id):
                for u, unit in enumerate(unit_texts):
                    if spans:
                        out[e, u, 7] = max(out[e, u, 7], start <= spans[u][0] and spans[u][1] <= end)
                    elif unit.strip() and unit.strip().lower() in said[start:end]:
                        out[e, u, 7] = 1.0
    unit_colours = [unit_colour(u) for u in unit_texts]
    if any(rgb is not None or family is not None for rgb, family in unit_colours):
        for e, el in enumerate(leaves):
            for u, (rgb, family) in enumerate(unit_colours):
                out[e, u, 8], out[e, u, 9] = colour_matches(el, rgb, family)
    unit_affixes = [u.strip().lower() for u in unit_texts]
    for e, el in enumerate(leaves):
        text = el.text.strip().lower()
        if not text or len(text) > SAID_MAX_CHARS:
            continue
        for u, affix in enumerate(unit_affixes):
            if affix and len(text) > len(affix):
                out[e, u, 10] = text.startswith(affix)
                out[e, u, 11] = text.endswith(affix)
    unit_places = [_unit_place(u) for u in unit_texts]
    if any(place is not None for place in unit_places):
        position, count = kind_positions(leaves)
        for u, place in enumerate(unit_places):
            if place is not None:
                out[:, u, 6] = (count >= 2) & (position == (count if place == LAST else place))
    for e, el in enumerate(leaves):
        text_norm, text_words = normalize_text(el.text), _words(el.text)
        value_words = _words(el.value) if el.value else ""
        name_words = _name_words(el.id, el.classes)
        text_similar = _similar_words(el.text) if wordnet is not None else ()
        for u in range(len(unit_texts)):
            if text_norm and text_norm in unit_norm[u]:
                out[e, u, 0] = 1.0
            if unit_words[u].strip():
                out[e, u, 1] = unit_words[u] in text_words
                out[e, u, 2] = bool(value_words) and unit_words[u] in value_words
                out[e, u, 3] = bool(name_words) and unit_words[u] in name_words
            if text_similar and unit_similar[u]:
                out[e, u, 4] = any(wordnet.related(a, b) for a in text_similar for b in unit_similar[u])
        if dated:
            months, day = _text_date_parts(el.text)
            for u, (month, unit_day) in enumerate(unit_dates):
                # a day cell is the goal's day only while the picker shows the goal's month: on another month the
                # "16" to click is a month away, and Prev is what the page asks for
                day_shown = not page_months or month is None or month in page_months
                out[e, u, 5] = (month is not None and month in months) or \
                    (unit_day is not None and unit_day == day and day_shown)
    return out


SAID_MAX_CHARS = 60  # longer element texts are body text, not a name the utterance repeats


@lru_cache(maxsize=65536)
def _said_at(said: str, text: str) -> tuple[tuple[int, int], ...]:
    """Where the lower-cased utterance ``said`` says ``text`` as written (case aside), at word boundaries; nothing
    for texts of fewer than two words (the other channels match single words) or longer than SAID_MAX_CHARS."""
    phrase = " ".join(text.lower().split())
    if len(phrase) > SAID_MAX_CHARS or len(re.findall(r"\w+", phrase)) < 2:
        return ()
    found, at = [], said.find(phrase)
    while at >= 0:
        end = at + len(phrase)
        if (at == 0 or not (said[at - 1].isalnum() and phrase[0].isalnum())) and \
                (end == len(said) or not (said[end].isalnum() and phrase[-1].isalnum())):
            found.append((at, end))
        at = said.find(phrase, at + 1)
    return tuple(found)


ORDINAL_WORDS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth", "tenth")
LAST = 0  # the place _unit_place gives "last"
_ORDINAL_SUFFIX = re.compile(r"(\d+)(st|nd|rd|th)")


@lru_cache(maxsize=65536)
def _unit_place(unit: str) -> int | None:
    """The 1-based place a goal unit names ("3rd", "third"), LAST for "last", None for anything else."""
    text = unit.strip().lower()
    if text == "last":
        return LAST
    if text in ORDINAL_WORDS:
        return ORDINAL_WORDS.index(text) + 1
    suffixed = _ORDINAL_SUFFIX.fullmatch(text)
    return (int(suffixed.group(1)) or None) if suffixed else None


@lru_cache(maxsize=65536)
def _unit_date(unit: str) -> tuple[int | None, int | None]:
    """(month, day) a goal unit names: a month number 1-12 ("09") or name gives its month; a calendar date gives
    its month and day; anything else (None, None)."""
    date = calendar_date(unit.strip())
    return value_month(unit), date[2] if date is not None else None


@lru_cache(maxsize=65536)
def _text_date_parts(text: str) -> tuple[frozenset[int], int | None]:
    """The months a short element text names ("December 2016", "Dec") and the day it is (a text that is just a
    number 1-31); texts longer than MONTH_TEXT_MAX_WORDS name none (body text mentions months in passing)."""
    words = _words(text).split()
    day = int(words[0]) if len(words) == 1 and words[0].isdigit() and 1 <= int(words[0]) <= 31 else None
    return text_months(words), day


@lru_cache(maxsize=65536)
def _similar_words(text: str) -> tuple[str, ...]:
    """The words ``similar_to_unit`` compares: those of a text of at most SIMILAR_MAX_WORDS, alphabetic and long
    enough; none for longer texts."""
    words = _words(text).split()
    if len(words) > SIMILAR_MAX_WORDS:
        return ()
    return tuple(w for w in words if w.isalpha() and len(w) >= SIMILAR_MIN_CHARS)


@lru_cache(maxsize=65536)
def _name_words(element_id: str, classes: tuple[str, ...]) -> str:
    """An element's id and class words, as ``_words`` pads them ("email-reply" -> " email reply ")."""
    words = [w for name in (element_id, *classes) for w in class_words(name)]
    return " " + " ".join(words) + " " if words else ""


# ----------------------------------------------------------------------------------------------------------------
# The featurizer
