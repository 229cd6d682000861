"""The numpy featurizer: neighbour structure, goal matching, caps, batching and the action <-> index mapping."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from test_domnet_pages import (
    ALL_PAGES,
    date_picker_page,
    flight_results_page,
    click_checkboxes_page,
    email_forward_page,
    email_inbox_page,
    login_user_page,
    shapes_page,
)
from webagent.core import Click, DOMElement, Goal, Observation, Terminate, Type, validate_action
from webagent.demos import Unresolved
from webagent.export.example import synthetic_page
from webagent.policies.action_coding import (
    CLICK,
    TYPE,
    ActionIndex,
    ActionNotRepresentableError,
    decode_action,
    encode_action,
)
from webagent.policies.featurize import Features, Featurizer, _bucket, collate, text_pieces
from webagent.policies.featurizer_config import FeaturizationError, FeaturizerConfig
from webagent.policies.goal_units import MATCH_CHANNELS, UTTERANCE_SHAPES
from webagent.policies.page_structure import NEAR_CHUNK, ORDER_NAMES, TREE_DEPTHS, quantity
from webagent.policies.manifest import load_manifest
from webagent.policies.wordnet import find_wordnet
from webagent.workflows.constraints import Text
from webagent.workflows.scene import normalize_text, scene_of
from webagent.workflows.strings import Field

REPO = Path(__file__).resolve().parents[1]


def _box_dom() -> Observation:
    """A DOM built for exact neighbour checks. Boxes (left, top, width, height) and the tree:

        body(1) > div(2) > div(3) > div(4) > div(5) > A(10), B(11)
                                          > div(6) > C(12)
                                > div(7) > D(13), E(14), F(15), G(16, input, no text)
    """
    def el(ref: int, parent: int | None, depth: int, box: tuple[float, ...], tag: str = "span", text: str = "",
           leaf: bool = True) -> DOMElement:  # fmt: skip
        l, t, w, h = box
        return DOMElement(ref=ref, parent=parent, depth=depth, tag=tag, text=text, is_leaf=leaf,
                          left=l, top=t, width=w, height=h)  # fmt: skip

    big = (0.0, 0.0, 200.0, 200.0)
    elements = (
        el(1, None, 1, big, "body", leaf=False), el(2, 1, 2, big, "div", leaf=False),
        el(3, 2, 3, big, "div", leaf=False), el(4, 3, 4, big, "div", leaf=False),
        el(5, 4, 5, big, "div", leaf=False), el(6, 4, 5, big, "div", leaf=False), el(7, 3, 4, big, "div", leaf=False),
        el(10, 5, 6, (0, 0, 20, 10), text="A"),
        el(11, 5, 6, (45, 0, 20, 10), text="B"),  # same row as A, gap 25 <= 30: near A
        el(12, 6, 6, (100, 0, 20, 10), text="C"),  # same row as B, gap 35 > 30: not near B
        el(13, 7, 5, (0, 18, 20, 10), text="D"),  # same column as A, gap 8, 3 x 8 = 24 <= 30: near A
        el(14, 7, 5, (0, 40, 20, 10), text="E"),  # below D, gap 12, 36 > 30: not near D
        el(15, 7, 5, (25, 12, 10, 5), text="F"),  # diagonal to A: neither row nor column overlap
        el(16, 7, 5, (0, 52, 20, 10), tag="input_text"),  # below E, gap 2: near E, but has no text
    )  # fmt: skip
    return Observation(goal=Goal(fields={"x": "A"}), elements=elements)


def _neighbour_refs(f: Features, ref: int) -> set[int]:
    i = f.index_of(ref)
    assert i is not None
    idx, mask = f.arrays["spatial_idx"][i], f.arrays["spatial_mask"][i]
    return {int(f.refs[j]) for j in idx[mask]}


def test_spatial_neighbours_follow_the_30px_rule_exactly() -> None:
    f = Featurizer().featurize(_box_dom())
    assert _neighbour_refs(f, 10) == {11, 13}  # B in the row, D in the column
    assert _neighbour_refs(f, 11) == {10}  # C is 35 px away
    assert _neighbour_refs(f, 12) == set()
    assert _neighbour_refs(f, 13) == {10}  # E is 12 px below: 3 x 12 > 30
    assert _neighbour_refs(f, 15) == set()  # diagonal is no neighbour
    assert _neighbour_refs(f, 16) == {14}  # the input sees the text above it...
    assert _neighbour_refs(f, 14) == set()  # ...but texty neighbours only: E does not pool the empty input
    with_empty = Featurizer(FeaturizerConfig(spatial_neighbours_need_text=False)).featurize(_box_dom())
    assert _neighbour_refs(with_empty, 14) == {16}
    nearest = Featurizer(FeaturizerConfig(max_spatial_neighbours=1)).featurize(_box_dom())
    assert _neighbour_refs(nearest, 10) == {13}  # D's centre is 18 px from A's, B's 45 px: the cap keeps D


@pytest.mark.parametrize("n_elements", [40, 300, 900])
def test_spatial_neighbours_on_large_pages_match_the_dense_rule(n_elements: int) -> None:
    """Pages are compared in chunks of NEAR_CHUNK rows against the candidates within vertical reach; the neighbour
    sets must be exactly the dense all-pairs 30 px rule of the constraint language's Scene."""
    obs = synthetic_page(n_elements)
    cap = 64
    f = Featurizer(FeaturizerConfig(spatial_neighbours_need_text=False, max_spatial_neighbours=cap)).featurize(obs)
    assert (f.n_elements > 2 * NEAR_CHUNK) == (n_elements > 2 * NEAR_CHUNK)
    assert f.arrays["spatial_mask"].sum(axis=1).max() < cap  # no row was cut by the cap
    near = scene_of(obs).near  # dense, over every element of the page
    index = {e.ref: k for k, e in enumerate(obs.elements)}
    refs = [int(r) for r in f.refs]
    for ref in refs:
        assert _neighbour_refs(f, ref) == {other for other in refs if near[index[ref], index[other]]}, ref


def _lca_depth(obs: Observation, a: int, b: int) -> int:
    """Brute force: depth of the deepest common ancestor (an element is its own ancestor)."""
    def chain(ref: int) -> list[int]:
        out = [ref]
        while obs.by_ref[out[-1]].parent is not None:
            out.append(obs.by_ref[out[-1]].parent)  # type: ignore[arg-type]
        return out

    common = set(chain(a)) & set(chain(b))
    return max(obs.by_ref[r].depth for r in common)


@pytest.mark.parametrize("make", [_box_dom, *ALL_PAGES], ids=lambda m: m.__name__)
def test_tree_neighbours_are_pairs_with_deep_enough_lca(make) -> None:
    obs = make()
    f = Featurizer().featurize(obs)
    refs = [int(r) for r in f.refs]
    for k in TREE_DEPTHS:
        expected = np.array([[_lca_depth(obs, a, b) >= k for b in refs] for a in refs])
        np.testing.assert_array_equal(f.tree_neighbour_mask(k), expected, err_msg=f"depth {k}")


@pytest.mark.parametrize("make", ALL_PAGES, ids=lambda m: m.__name__)
def test_element_list_order_does_not_change_the_features(make) -> None:
    """Leaves are embedded in document order whatever order the observation lists them in (only siblings' order
    matters), so tree runs stay contiguous: the same page listed level by level gives identical arrays."""
    obs = make()

    def depth(e: DOMElement) -> int:
        return 1 if e.parent not in obs.by_ref else 1 + depth(obs.by_ref[e.parent])

    level_order = obs.model_copy(update={"elements": tuple(sorted(obs.elements, key=depth))})
    assert [e.ref for e in level_order.elements] != [e.ref for e in obs.elements]
    a, b = Featurizer().featurize(obs), Featurizer().featurize(level_order)
    np.testing.assert_array_equal(a.refs, b.refs)
    for name in a.arrays:
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name], err_msg=name)


def test_tree_neighbours_on_the_box_dom_by_hand() -> None:
    f = Featurizer().featurize(_box_dom())
    i = {r: f.index_of(r) for r in (10, 11, 12, 13, 14)}
    m3, m4, m5, m6 = (f.tree_neighbour_mask(k) for k in TREE_DEPTHS)
    assert m3[i[10], i[13]] and not m4[i[10], i[13]]  # A and D meet at div(3), depth 3
    assert m4[i[10], i[12]] and not m5[i[10], i[12]]  # A and C meet at div(4), depth 4
    assert m5[i[10], i[11]] and not m6[i[10], i[11]]  # A and B meet at div(5), depth 5
    assert m6[i[10], i[10]] and not m6[i[13], i[13]]  # A (depth 6) is its own depth-6 neighbour; D (depth 5) is not


def test_goal_matching_features() -> None:
    f = Featurizer().featurize(click_checkboxes_page())
    kd = f.index_of(-10)  # the "kd" text pseudo-element
    match = f.arrays["match"]
    assert match[kd, 0, 0] == 1 and match[kd, 0, 1] == 1  # target 0 is "kd"
    assert match[kd, 1].sum() == 0
    assert match[f.index_of(-7)].sum() == 0  # "xq" matches no target
    typed = Featurizer().featurize(login_user_page(typed_user="ashlea"))
    user = typed.index_of(7)
    assert typed.arrays["match"][user, 0, 2] == 1  # the value already typed mentions the username field
    assert typed.arrays["match"][user, 1].sum() == 0
    nl = Featurizer().featurize(email_inbox_page())
    ilka = nl.index_of(6)
    assert nl.unit_texts.index("Ilka") in set(np.flatnonzero(nl.arrays["match"][ilka, :, 1]))



def test_a_numbers_sign_is_part_of_it() -> None:
    """A spinner at -5 does not show the goal's 5: not to DOMnet's value channel, not to an until step's Shows, not
    to Text; the hyphens of a name or a date stay separators."""
    def page(value: str) -> Observation:
        return Observation(goal=Goal(fields={"target": "5"}), elements=(
            DOMElement(ref=1, tag="body", is_leaf=False, width=400.0, height=400.0),
            DOMElement(ref=2, parent=1, depth=2, tag="input_text", id="spinner", value=value, left=10.0, top=10.0,
                       width=100.0, height=20.0),
            DOMElement(ref=3, parent=1, depth=2, tag="span", text=value, left=10.0, top=40.0, width=30.0,
                       height=20.0)))

    value_channel = MATCH_CHANNELS.index("value_mentions_unit")
    for value, shown in (("5", True), ("-5", False), ("\u22125", False)):
        obs = page(value)
        f = Featurizer().featurize(obs)
        assert f.arrays["match"][f.index_of(2), 0, value_channel] == shown, value
        assert scene_of(obs).shows("target") == shown and scene_of(obs).shows_another("target") != shown, value
        assert bool(Text(Field("target")).mask(scene_of(obs))[2]) == shown, value
    assert normalize_text("email-reply") == "emailreply" and normalize_text("2016-09-15") == "20160915"
    assert normalize_text("(2,-1)") != normalize_text("(2,1)")


def test_a_colour_in_the_goal_names_the_elements_that_show_it() -> None:
    """colour_is_unit: a CSS colour name is that colour ("lime" is the circle, "olive" the rect, "yellow" the
    letter's text); shade_of_unit: a basic colour term also names the shades of its hue ("green": the lime circle
    and the hsl() green polygon, not the olive rect)."""
    exact, shade = MATCH_CHANNELS.index("colour_is_unit"), MATCH_CHANNELS.index("shade_of_unit")
    f = Featurizer().featurize(shapes_page(fields={"a": "lime", "b": "olive", "c": "yellow", "d": "green",
                                                   "e": "Red", "f": "large"}))
    match = f.arrays["match"]

    def named(unit: int, channel: int) -> list[int]:
        return [r for r in range(10, 16) if match[f.index_of(r), unit, channel]]

    assert named(0, exact) == [10] and named(1, exact) == [11] and named(2, exact) == [12] and named(3, exact) == []
    assert named(3, shade) == [10, 13] and named(4, shade) == [14] and named(1, shade) == []  # olive: no term
    assert named(2, shade) == [11, 12]  # yellow: the olive rect is of its hue, and the letter is yellow itself
    assert not match[:, 5, exact].any() and not match[:, 5, shade].any()
    language = Featurizer().featurize(shapes_page("Select all the shades of green and press Submit."))
    green = language.unit_texts.index("green")
    assert [r for r in range(10, 16) if language.arrays["match"][language.index_of(r), green, shade]] == [10, 13]


def test_a_text_that_begins_or_ends_with_a_goal_value() -> None:
    """starts_with_unit / ends_with_unit: "starts with 'Ma' and ends with 'ta'" names Malta, where Madagascar only
    begins right; a text equal to the unit is text_mentions_unit's, not an affix."""
    def suggestion(ref: int, text: str) -> DOMElement:
        return DOMElement(ref=ref, parent=1, depth=2, tag="li", text=text, left=0.0, top=10.0 * ref, width=80.0,
                          height=9.0)

    page = (DOMElement(ref=1, tag="body", is_leaf=False, width=400.0, height=400.0), suggestion(2, "Madagascar"),
            suggestion(3, "Malta"), suggestion(4, "Ma"), suggestion(5, "Cuba"))
    f = Featurizer().featurize(Observation(goal=Goal(fields={"start": "Ma", "end": "ta"}), elements=page))
    starts, ends = MATCH_CHANNELS.index("starts_with_unit"), MATCH_CHANNELS.index("ends_with_unit")
    match = f.arrays["match"]
    assert [r for r in (2, 3, 4, 5) if match[f.index_of(r), 0, starts]] == [2, 3]
    assert [r for r in (2, 3, 4, 5) if match[f.index_of(r), 1, ends]] == [3]
    assert not match[:, 0, ends].any() and not match[:, 1, starts].any()


def test_id_and_class_names_match_goal_words() -> None:
    """Icon buttons have no text; their id or classes ("email-reply", camelCase "sendButton") name them."""
    def el(ref: int, classes: tuple[str, ...] = (), element_id: str = "", text: str = "") -> DOMElement:
        return DOMElement(ref=ref, parent=1, depth=2, tag="span", classes=classes, id=element_id, text=text,
                          left=10.0 * ref, top=0.0, width=8.0, height=8.0)

    page = (DOMElement(ref=1, tag="body", is_leaf=False, width=400.0, height=400.0),
            el(2, ("email-reply",)), el(3, ("trash",)), el(4, element_id="sendButton"), el(5, text="reply"))
    names = MATCH_CHANNELS.index("names_mention_unit")
    structured = Featurizer().featurize(Observation(goal=Goal(fields={"task": "reply", "to": "send"}), elements=page))
    match = structured.arrays["match"]
    assert match[structured.index_of(2), :, names].tolist() == [1, 0]  # "reply" names email-reply
    assert match[structured.index_of(3), :, names].tolist() == [0, 0]
    assert match[structured.index_of(4), :, names].tolist() == [0, 1]  # "send" names sendButton
    assert match[structured.index_of(5), :, names].tolist() == [0, 0]  # text is the other channels' job
    assert match[structured.index_of(5), 0, 1] == 1
    language = Featurizer().featurize(Observation(goal=Goal(utterance="Reply to Bob"), elements=page))
    reply = language.unit_texts.index("Reply")
    assert np.flatnonzero(language.arrays["match"][:, reply, names]).tolist() == [language.index_of(2)]


def test_a_date_pickers_month_and_day_match_the_goals_date() -> None:
    """names_unit_date: the header names the month of the goal's month number or date, a day cell is the day of
    a date while the picker shows its month; a month mentioned in body text, or a picker on another month (its
    header, its day cells), matches nothing."""
    dates = MATCH_CHANNELS.index("names_unit_date")

    def matched(obs: Observation) -> dict[str, list[str]]:
        features = Featurizer().featurize(obs)
        texts = {int(ref): obs.by_ref[int(ref)].text for ref in features.refs}
        return {unit: [texts[int(features.refs[e])] for e in np.flatnonzero(features.arrays["match"][:, u, dates])]
                for u, unit in enumerate(features.unit_texts) if features.arrays["match"][:, u, dates].any()}

    assert matched(date_picker_page(shown="December")) == {}
    assert matched(date_picker_page(shown="September")) == {"09": ["September"]}
    assert matched(date_picker_page(shown="Sep", fields={"date": "09/15/2016"})) == {"09/15/2016": ["Sep", "15"]}
    assert matched(date_picker_page(shown="December", fields={"date": "09/15/2016"})) == {}  # Prev first
    assert matched(date_picker_page(shown="September", fields={"month": "9", "day": "15"})) == {"9": ["September"]}
    body = DOMElement(ref=99, parent=3, depth=4, tag="p", text="We meet in September to plan the budget.",
                      left=0.0, top=190.0, width=160.0, height=10.0)
    page = date_picker_page(shown="December")
    page = page.model_copy(update={"elements": (*page.elements, body)})
    assert matched(page) == {}


def test_order_flags_mark_the_first_last_least_and_greatest_of_each_kind() -> None:
    """Flights' prices and durations: the cheapest and the dearest price button, the shortest and the longest
    duration ("1h 5m" is shorter than "5h 23m"), and the first and last of each kind; the one results list is a
    kind of one element and carries no flags."""
    obs = flight_results_page()
    features = Featurizer().featurize(obs)
    flags = features.arrays["order"]

    def marked(name: str) -> list[str]:
        return [obs.by_ref[int(features.refs[e])].text for e in np.flatnonzero(flags[:, ORDER_NAMES.index(name)])]

    assert marked("least_of_kind") == ["1h 5m", "Book flight for $129"]
    assert marked("greatest_of_kind") == ["11h 40m", "Book flight for $562"]
    assert marked("first_of_kind") == ["Depart:", "5h 23m", "Book flight for $318"]
    assert marked("last_of_kind") == ["Depart:", "11h 40m", "Book flight for $562"]
    tied = Featurizer().featurize(flight_results_page(flights=(("2h", "$99"), ("2h", "$99")))).arrays["order"]
    assert not tied[:, 2:].any()  # all equal: nothing is least or greatest
    assert quantity("$1,234.50") == 1234.5 and quantity("2 hours 3 minutes") == 123
    assert quantity("12/01/2016") is None and quantity("3 of 10") is None
    assert quantity("Book the cheapest one-way flight from here to there for me today please") is None


def test_an_ordinal_in_the_goal_matches_the_element_in_that_place_of_its_kind() -> None:
    """unit_is_place: "2nd" and "last" match the price button in that place among the three, and "third" the
    third duration too; a number that is not an ordinal ("2") matches no place."""
    place = MATCH_CHANNELS.index("unit_is_place")
    obs = flight_results_page(utterance="Book the 2nd flight, not the last or the third. Press 2 times.")
    features = Featurizer().featurize(obs)
    hits = {unit: [obs.by_ref[int(features.refs[e])].text
                   for e in np.flatnonzero(features.arrays["match"][:, u, place])]
            for u, unit in enumerate(features.unit_texts) if features.arrays["match"][:, u, place].any()}
    assert hits == {"2nd": ["Depart:", "1h 5m", "Book flight for $129"],
                    "last": ["Depart:", "11h 40m", "Book flight for $562"],
                    "third": ["Depart:", "11h 40m", "Book flight for $562"]}


def test_what_the_utterance_says_as_written_names_the_element_and_its_units() -> None:
    """said_with_unit: grid-coordinate's "(2,-1)" names the point whose id is "(2,-1)" and both fields, and not
    "(-1,2)" or "(-2,1)", which hold the same numbers; a one-word text is the other channels' business."""
    said = MATCH_CHANNELS.index("said_with_unit")
    goal_text = "Click on the grid coordinate (2,-1)."
    points = ("(2,-1)", "(-1,2)", "(-2,1)", "(2,1)")
    page = (DOMElement(ref=1, tag="body", is_leaf=False, width=160.0, height=160.0),
            *(DOMElement(ref=2 + i, parent=1, depth=2, tag="circle", id=point, classes=("plot-point",),
                         left=30.0 * i, width=10.0, height=10.0) for i, point in enumerate(points)),
            DOMElement(ref=9, parent=1, depth=2, tag="span", text="2", top=50.0, width=10.0, height=10.0))
    for goal in (Goal(utterance=goal_text, fields={"x": "2", "y": "-1"}), Goal(utterance=goal_text)):
        features = Featurizer().featurize(Observation(goal=goal, elements=page))
        match = features.arrays["match"][..., said]
        hits = {int(features.refs[e]) for e in np.flatnonzero(match.any(axis=1))}
        assert hits == {2}, goal
        units = [features.unit_texts[u] for u in np.flatnonzero(match[features.index_of(2)])]
        assert units == (["2", "-1"] if goal.fields else ["(", "2", ",", "-", "1", ")"]), units


def test_utterance_tokens_carry_word_shapes() -> None:
    """A language goal's units are keyed by word shape: what tells the two names of an unseen phrasing apart
    (the sender is on the page, the recipient is not; neither is a dictionary word) from the words around them."""
    page = (DOMElement(ref=1, tag="body", is_leaf=False, width=400.0, height=400.0),
            DOMElement(ref=2, parent=1, depth=2, tag="div", text="Opal", width=40.0, height=10.0))
    goal = Goal(utterance='Barbra needs to receive the email that Opal sent, and say "Hi there."')
    featurizer = Featurizer(FeaturizerConfig(synonyms="none", utterance_keys="shape"))
    f = featurizer.featurize(Observation(goal=goal, elements=page))
    keys = f.arrays["unit_key_pieces"]

    def shapes(token: str) -> set[str]:
        row = keys[f.unit_texts.index(token)]
        names = {_bucket("s:" + s, featurizer.config.text_buckets): s for s in UTTERANCE_SHAPES}
        return {names[int(b)] for b in row if b}

    assert shapes("Barbra") == {"initial"}  # a sentence's first capital says nothing
    assert shapes("receive") == {"lower"}  # no WordNet in this featurizer, so no "known"
    assert shapes("Opal") == {"capitalized", "on_page"}
    assert shapes(",") == {"punctuation"}
    assert shapes("Hi") == {"capitalized", "quoted"}
    if featurizer_with_wordnet := _wordnet_featurizer():
        with_wordnet = featurizer_with_wordnet.featurize(Observation(goal=goal, elements=page))
        known = _bucket("s:known", featurizer.config.text_buckets)
        units = with_wordnet.unit_texts
        assert known in with_wordnet.arrays["unit_key_pieces"][units.index("receive")]
        assert known not in with_wordnet.arrays["unit_key_pieces"][units.index("Barbra")]
    # structured goals keep their field names as keys, and "none" (the default) leaves utterance keys empty
    structured = featurizer.featurize(Observation(goal=Goal(fields={"by": "Opal"}), elements=page))
    assert set(structured.arrays["unit_key_pieces"][0]) - {0} == set(text_pieces("by", 8192, 32))
    plain = Featurizer(FeaturizerConfig(synonyms="none"))
    assert not plain.featurize(Observation(goal=goal, elements=page)).arrays["unit_key_pieces"].any()
    shipped = load_manifest(REPO / "policies" / "miniwob-email-inbox-forward-nl.json")  # stored before the setting
    assert shipped.featurizer.utterance_keys == "none"


def _wordnet_featurizer() -> Featurizer | None:
    return Featurizer(FeaturizerConfig(synonyms="wordnet", utterance_keys="shape")) if find_wordnet() else None


def test_masks_and_unseen_strings_share_pieces() -> None:
    f = Featurizer().featurize(login_user_page(password="zQ9xw"))
    a = f.arrays
    assert list(f.refs) == [6, 7, 9, 10, 11]  # leaves in page order
    assert a["target_mask"].all()  # no text pseudo-elements on this page
    assert list(a["typeable_mask"]) == [False, True, False, True, False]
    # an unseen password hashes to the same pieces in the goal and on the page (so the two embeddings match)
    typed = Featurizer().featurize(login_user_page(password="zQ9xw", typed_user="zQ9xw"))
    goal_pieces = set(typed.arrays["unit_value_pieces"][1]) - {0}
    page_pieces = set(typed.arrays["value_pieces"][typed.index_of(7)]) - {0}
    assert goal_pieces == page_pieces and len(goal_pieces) > 1
    cb = Featurizer().featurize(click_checkboxes_page(checked=(True, False, False, False)))
    assert not cb.arrays["target_mask"][cb.index_of(-7)]  # text pseudo-elements are never targets
    assert cb.arrays["checked_ids"][cb.index_of(6)] == 2 and cb.arrays["checked_ids"][cb.index_of(9)] == 1


def test_hashing_is_stable_across_processes_and_featurize_needs_no_torch() -> None:
    code = (
        "import sys, json; sys.path[:0] = [%r, %r];"
        "from test_domnet_pages import login_user_page;"
        "from webagent.policies.featurize import Featurizer;"
        "f = Featurizer().featurize(login_user_page());"
        "assert 'torch' not in sys.modules, 'featurize imported torch';"
        "print(json.dumps(f.arrays['text_pieces'].tolist()))"
    ) % (str(REPO), str(REPO / "tests"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={"PYTHONHASHSEED": "123", "PATH": ""})  # fmt: skip
    assert out.returncode == 0, out.stderr
    here = Featurizer().featurize(login_user_page()).arrays["text_pieces"].tolist()
    assert out.stdout.strip() == str(here).replace(" ", "").replace(",", ", ")


def test_caps_raise_or_truncate() -> None:
    obs = click_checkboxes_page()
    with pytest.raises(FeaturizationError, match="max_elements=3"):
        Featurizer(FeaturizerConfig(max_elements=3)).featurize(obs)
    cut = Featurizer(FeaturizerConfig(max_elements=3, on_overflow="truncate")).featurize(obs)
    assert cut.n_elements == 3
    with pytest.raises(ActionNotRepresentableError):
        encode_action(Click(ref=17), cut)  # the Submit button was cut off
    with pytest.raises(FeaturizationError, match="max_goal_units=4"):
        Featurizer(FeaturizerConfig(max_goal_units=4)).featurize(email_inbox_page())
    cyclic = Observation(goal=Goal(fields={"a": "b"}), elements=(
        DOMElement(ref=1, parent=2, tag="div", is_leaf=False), DOMElement(ref=2, parent=1, tag="span", text="x"),
    ))  # fmt: skip
    with pytest.raises(FeaturizationError, match="cycle"):
        Featurizer().featurize(cyclic)


def test_collate_pads_with_masks() -> None:
    pages = [Featurizer().featurize(make()) for make in ALL_PAGES]
    batch = collate(pages)
    n_max, u_max = max(p.n_elements for p in pages), max(p.n_units for p in pages)
    assert batch["tag_ids"].shape == (len(pages), n_max) and batch["unit_mask"].shape == (len(pages), u_max)
    for b, p in enumerate(pages):
        assert batch["element_mask"][b].sum() == p.n_elements and batch["unit_mask"][b].sum() == p.n_units
        assert not batch["target_mask"][b, p.n_elements :].any()
        spans = batch["tree_spans"][b, p.n_elements :]
        assert (spans[..., 0] == spans[..., 1]).all()  # padding has empty tree runs
        np.testing.assert_array_equal(batch["match"][b, : p.n_elements, : p.n_units], p.arrays["match"])
    assert batch["goal_is_language"].tolist() == [False, False, True, True, True, True]
    with pytest.raises(FeaturizationError):
        collate([])


def _one_hot_outputs(index: ActionIndex, f: Features) -> dict[str, np.ndarray]:
    """Network outputs that put all probability on ``index``."""
    n, u = f.n_elements, max(f.n_units, 1)
    out = {
        "element_logp": np.full(n, -np.inf), "type_logp": np.full((n, 2), -np.inf),
        "field_logp": np.full((n, u), -np.inf), "span_logp": np.full((n, u, u), -np.inf),
    }  # fmt: skip
    out["element_logp"][index.element] = 0.0
    out["type_logp"][index.element, index.kind] = 0.0
    if index.field >= 0:
        out["field_logp"][index.element, index.field] = 0.0
    if index.start >= 0:
        out["span_logp"][index.element, index.start, index.end] = 0.0
    return out


def _all_actions(obs: Observation, f: Features) -> list[Click | Type]:
    actions: list[Click | Type] = [Click(ref=e.ref) for e in obs.leaves()]
    for e in obs.leaves():
        if not e.is_typeable:
            continue
        if obs.goal.kind == "structured":
            actions += [Type(ref=e.ref, text=v) for v in obs.goal.fields.values()]
        else:
            utterance, spans = obs.goal.utterance or "", f.token_char_spans
            actions += [Type(ref=e.ref, text=utterance[spans[s][0] : spans[t][1]])
                        for s in range(len(spans)) for t in range(s, min(s + 3, len(spans)))]  # fmt: skip
    return actions


@pytest.mark.parametrize("make", ALL_PAGES, ids=lambda m: m.__name__)
def test_encode_decode_round_trips(make) -> None:
    obs = make()
    f = Featurizer().featurize(obs)
    actions = _all_actions(obs, f)
    assert any(isinstance(a, Click) for a in actions)
    for action in actions:
        index = encode_action(action, f)
        decoded, again = decode_action(_one_hot_outputs(index, f), f)
        assert decoded == action and again == index
        validate_action(decoded, obs)
        sampled, _ = decode_action(_one_hot_outputs(index, f), f, np.random.default_rng(0))
        assert sampled == action


def test_encode_specifics_and_errors() -> None:
    f = Featurizer().featurize(email_forward_page("Please forward Ilka's email to KILEY now."))
    index = encode_action(Type(ref=7, text="KILEY"), f)
    assert index.kind == TYPE and f.unit_texts[index.start : index.end + 1] == ("KILEY",)
    # text typed in another case still maps to the span; decoding gives the utterance's own spelling
    loose = encode_action(Type(ref=7, text="kiley"), f)
    assert (loose.start, loose.end) == (index.start, index.end)
    assert decode_action(_one_hot_outputs(loose, f), f)[0] == Type(ref=7, text="KILEY")
    assert encode_action(Click(ref=12), f) == ActionIndex(f.index_of(12), CLICK)
    hotkey = Unresolved(reason="hotkey Enter", ref=7)  # a demo placeholder on the typeable field
    for bad in (Terminate(), hotkey, Click(ref=5), Click(ref=999), Type(ref=12, text="KILEY"), Type(ref=7, text="Bob")):
        with pytest.raises(ActionNotRepresentableError):
            encode_action(bad, f)
    s = Featurizer().featurize(login_user_page())
    assert encode_action(Type(ref=10, text="k0UQp"), s) == ActionIndex(s.index_of(10), TYPE, field=1)
    with pytest.raises(ActionNotRepresentableError, match="no goal field value"):
        encode_action(Type(ref=10, text="k0UQ"), s)


def test_decode_terminates_without_targets() -> None:
    only_text = Observation(goal=Goal(utterance="Nothing to do."),
                            elements=(DOMElement(ref=-1, tag="t", text="hello"),))  # fmt: skip
    f = Featurizer().featurize(only_text)
    out = {"element_logp": np.full(1, -np.inf), "type_logp": np.zeros((1, 2)),
           "field_logp": np.zeros((1, 3)), "span_logp": np.zeros((1, 3, 3))}  # fmt: skip
    assert isinstance(decode_action(out, f)[0], Terminate)


@st.composite
def _random_pages(draw: st.DrawFn) -> Observation:
    """Random trees (each node's parent an earlier node) with random boxes and texts."""
    n = draw(st.integers(2, 25))
    parents = [None] + [draw(st.integers(0, i - 1)) for i in range(1, n)]
    depth = [1] * n
    for i in range(1, n):
        depth[i] = depth[parents[i]] + 1  # type: ignore[index]
    has_child = {p for p in parents if p is not None}
    coord = st.integers(0, 120)
    elements = tuple(
        DOMElement(ref=i + 1, parent=None if parents[i] is None else parents[i] + 1, depth=depth[i],  # type: ignore[operator]
                   tag="span", text=draw(st.sampled_from(["", "a", "Bob", "ok go"])), is_leaf=i not in has_child,
                   left=draw(coord), top=draw(coord), width=draw(st.integers(0, 40)), height=draw(st.integers(0, 20)))
        for i in range(n)
    )  # fmt: skip
    return Observation(goal=Goal(fields={"name": "Bob"}), elements=elements)


def _near_by_definition(a: DOMElement, b: DOMElement) -> bool:
    """The 30 px rule, written out independently: same row and horizontal gap <= 30, or same column and 3 x the
    vertical gap <= 30 (rows/columns: the closed intervals overlap)."""
    same_row = max(a.top, b.top) <= min(a.bottom, b.bottom)
    same_col = max(a.left, b.left) <= min(a.right, b.right)
    h_gap = max(0.0, max(a.left, b.left) - min(a.right, b.right))
    v_gap = max(0.0, max(a.top, b.top) - min(a.bottom, b.bottom))
    return (same_row and h_gap <= 30) or (same_col and 3 * v_gap <= 30)


@settings(max_examples=40, deadline=None)
@given(_random_pages())
def test_neighbours_match_their_definitions_on_random_pages(obs: Observation) -> None:
    f = Featurizer(FeaturizerConfig(max_spatial_neighbours=64)).featurize(obs)
    leaves = [obs.by_ref[int(r)] for r in f.refs]
    for k in TREE_DEPTHS:
        expected = np.array([[_lca_depth(obs, a.ref, b.ref) >= k for b in leaves] for a in leaves], dtype=bool)
        np.testing.assert_array_equal(f.tree_neighbour_mask(k), expected.reshape(f.tree_neighbour_mask(k).shape))
    for a in leaves:
        want = {b.ref for b in leaves if b.ref != a.ref and b.text.strip() and _near_by_definition(a, b)}
        assert _neighbour_refs(f, a.ref) == want
