"""What pi_w needs on forms like MiniWoB++'s book-flight, on hand-built pages: a date picker's day cell read from the
goal's date (``Day(Field(k))``); a typed prefix picked from an autocomplete typed as the whole goal value; the input
a goal field is named after (``Key(k)``); no shortcut Type into a field a pop-up fills; no clicks on screen-reader
text."""

from __future__ import annotations

from webagent.core import Click, DOMElement, Goal, Observation, Type
from webagent.demos.format import Demo, DemoStep, Provenance
from webagent.workflows.candidates import goal_value_begun
from webagent.workflows.constraints import (
    And, AnyField, ClickStep, Day, Field, Key, Like, Lit, Tag, Text, TypeStep, goal_reads,
)
from webagent.workflows.induction import InductionConfig, candidate_steps, induce_lattice
from webagent.workflows.parse import parse_step
from webagent.workflows.scene import scene_of


def flight_goal(date: str, origin: str = "Bullhead City/Laughlin, AZ") -> Goal:
    return Goal(utterance=f"Book the cheapest one-way flight from: {origin} to: PVD on {date}.",
                fields={"criterion": "cheapest", "from": origin, "to": "PVD", "date": date})


def calendar_page(goal: Goal, days: int = 30) -> Observation:
    """A date picker: a Prev icon, then one <a> per day in a 7-column grid."""
    elements = [DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
                DOMElement(ref=2, parent=1, tag="span", text="Prev", classes=("ui-icon",), left=140, top=60,
                           width=10, height=10, depth=2)]
    for day in range(1, days + 1):
        row, col = divmod(day - 1, 7)
        elements.append(DOMElement(ref=10 + day, parent=1, tag="a", text=str(day), classes=("ui-state-default",),
                                   left=5 + 20 * col, top=80 + 15 * row, width=15, height=10, depth=2))
    return Observation(goal=goal, elements=tuple(elements))


def form_page(goal: Goal, typed: str = "") -> Observation:
    return Observation(goal=goal, elements=(
        DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
        DOMElement(ref=4, parent=1, tag="input_text", value=typed, classes=("flight-input",), left=4, top=82,
                   width=126, height=21, depth=2),
        DOMElement(ref=5, parent=1, tag="button", text="Search", left=4, top=186, width=126, height=20, depth=2),
    ))


def test_day_resolves_the_day_of_a_date_field() -> None:
    assert Day("date").resolve(flight_goal("12/01/2016")) == "1"
    assert Day("date").resolve(flight_goal("11/12/2016")) == "12"
    assert Day("date").resolve(Goal(utterance="x", fields={"date": "2016-11-05"})) == "5"
    assert Day("date").resolve(Goal(utterance="x", fields={"date": "soon"})) is None
    assert Day("when").resolve(flight_goal("11/12/2016")) is None
    assert str(Day("date")) == 'Day(Field("date"))' and goal_reads(Day("date")) == 1


def test_day_cell_click_reads_the_goal_date_and_transfers() -> None:
    demo_obs = calendar_page(flight_goal("11/12/2016"))
    ranked = dict(candidate_steps(demo_obs, [Click(ref=22)], InductionConfig()))
    step = ClickStep(Text(Day("date")))
    assert step in ranked and ranked[step] == 1
    # the demo's own day number is the goal's date, not a fixed part of the page: no literal for it
    assert ClickStep(Text(Lit("12"))) not in ranked
    # on another goal the same step clicks that goal's day
    other = calendar_page(flight_goal("10/27/2016"))
    assert [other.element(a.ref).text for a in step.actions(other)] == ["27"]


def test_day_step_round_trips_through_the_parser() -> None:
    for source in ['Click(Text(Day(Field("date"))))', 'Click(And(Near(Like(Day(Field("date")))),Class("x")))']:
        assert str(parse_step(source)) == source
    assert parse_step('Click(Day(Field("date")))') == parse_step('Click(Like(Day(Field("date"))))')


def test_goal_value_begun_reads_a_typed_prefix() -> None:
    goal = flight_goal("11/12/2016")
    assert goal_value_begun(goal, "Bull") == "Bullhead City/Laughlin, AZ"
    assert goal_value_begun(goal, "bullhead") == "Bullhead City/Laughlin, AZ"  # case aside
    assert goal_value_begun(goal, "PVD") is None  # the whole value: Field("to") already
    assert goal_value_begun(goal, "B") is None  # one letter is too often a coincidence
    assert goal_value_begun(goal, "Laughlin") is None  # not the start
    both = Goal(utterance="x", fields={"from": "Boston, MA", "to": "Bozeman, MT"})
    assert goal_value_begun(both, "Bo") is None and goal_value_begun(both, "Bos") == "Boston, MA"


def test_typed_prefix_becomes_a_type_of_the_goal_field() -> None:
    goal = flight_goal("11/12/2016")
    typed = dict(candidate_steps(form_page(goal), [Type(ref=4, text="Bull")], InductionConfig()))
    strings = {step.string for step in typed if isinstance(step, TypeStep)}
    assert strings == {Field("from"), AnyField()}  # the goal's value, never the demo's "Bull"
    # a text that begins no goal value stays a literal, as before
    literal = dict(candidate_steps(form_page(goal), [Type(ref=4, text="Xyz")], InductionConfig()))
    assert literal and all(step.string == Lit("Xyz") for step in literal)


def test_lattice_of_a_prefix_demo_types_the_goal_value_on_a_new_goal() -> None:
    goal = flight_goal("11/12/2016")
    demo = Demo(task="miniwob:book-flight-nodelay", goal=goal, reward=1.0, final_observation=form_page(goal, "Bull"),
                steps=(DemoStep(observation=form_page(goal), action=Type(ref=4, text="Bull")),),
                provenance=Provenance(recorder="hand-built test"))
    edge = induce_lattice(demo).edges[0][0]
    new = form_page(flight_goal("12/04/2016", origin="Oklahoma City, OK"))
    assert [a.text for a in edge.step.actions(new)] == ["Oklahoma City, OK"]
    assert scene_of(new).typeable.sum() == 1


def two_city_page(goal: Goal) -> Observation:
    """From and To: two alike inputs side by side, told apart only by their ids."""
    return Observation(goal=goal, elements=(
        DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
        DOMElement(ref=4, parent=1, tag="input_text", id="flight-from", classes=("flight-input",), left=4, top=82,
                   width=126, height=21, depth=2),
        DOMElement(ref=6, parent=1, tag="input_text", id="flight-to", classes=("flight-input",), left=4, top=107,
                   width=126, height=21, depth=2),
    ))


def test_key_names_the_input_a_goal_field_goes_into() -> None:
    goal = flight_goal("11/12/2016")
    obs = two_city_page(goal)
    ranked = dict(candidate_steps(obs, [Type(ref=4, text=goal.fields["from"])], InductionConfig()))
    step = TypeStep(And(Tag("input_text"), Key("from")), Field("from"))
    assert ranked[step] == 1 and ranked[TypeStep(Tag("input_text"), Field("from"))] == 2
    assert min(ranked.values()) == 1 and all("Key(\"to\")" not in str(s) for s in ranked)
    assert [a.ref for a in step.actions(obs)] == [4]
    assert [a.ref for a in TypeStep(And(Tag("input_text"), Key("to")), Field("to")).actions(obs)] == [6]
    # a goal without the field names no element
    assert And(Tag("input_text"), Key("from")).select(two_city_page(Goal(utterance="x", fields={"to": "PVD"}))) == []
    source = 'Type(And(Near(Tag("input_text")),Key("from")),Field("from"))'
    assert str(parse_step(source)) == source and goal_reads(parse_step(source)) == 1


def picker_pages(goal: Goal) -> tuple[Observation, Observation, Observation]:
    """The date input; after a click on it, a calendar whose day cell (ref 50) was not on the page before; after
    the click on the cell, the input holds the date and the calendar is gone."""
    def page(value: str, calendar: bool) -> Observation:
        elements = [DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
                    DOMElement(ref=10, parent=1, tag="input_text", id="datepicker", value=value, left=12, top=160,
                               width=106, height=16, depth=2),
                    DOMElement(ref=12, parent=1, tag="button", text="Search", left=4, top=186, width=126, height=20,
                               depth=2)]
        if calendar:
            elements.append(DOMElement(ref=50, parent=1, tag="a", text="12", left=40, top=60, width=15, height=10,
                                       depth=2))
        return Observation(goal=goal, elements=tuple(elements))
    return page("", False), page("", True), page(goal.fields["date"], False)


def test_a_value_chosen_from_a_pop_up_gets_no_shortcut_type() -> None:
    goal = flight_goal("11/12/2016")
    before, open_, chosen = picker_pages(goal)
    demo = Demo(task="miniwob:book-flight-nodelay", goal=goal, reward=1.0, final_observation=chosen,
                steps=(DemoStep(observation=before, action=Click(ref=10)),
                       DemoStep(observation=open_, action=Click(ref=50)),
                       DemoStep(observation=chosen, action=Click(ref=12))),
                provenance=Provenance(recorder="hand-built test"))
    edges = induce_lattice(demo).edges[0]
    assert edges and all(e.kind == "step" and e.target == 1 for e in edges)  # click the input, then the day cell
    assert any(e.step == ClickStep(Text(Day("date"))) for e in induce_lattice(demo).edges[1])


def test_a_value_set_by_controls_already_there_keeps_its_shortcut() -> None:
    goal = Goal(utterance="Select 2 with the spinner and hit submit.", fields={"target": "2"})

    def page(value: str) -> Observation:
        return Observation(goal=goal, elements=(
            DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
            DOMElement(ref=5, parent=1, tag="input_text", value=value, left=5, top=60, width=80, height=20, depth=2),
            DOMElement(ref=11, parent=1, tag="span", classes=("ui-spinner-up",), left=90, top=60, width=10,
                       height=10, depth=2),
            DOMElement(ref=12, parent=1, tag="button", text="Submit", left=5, top=100, width=60, height=20, depth=2),
        ))
    demo = Demo(task="miniwob:use-spinner", goal=goal, reward=1.0, final_observation=page("2"),
                steps=(DemoStep(observation=page(""), action=Click(ref=11)),
                       DemoStep(observation=page("1"), action=Click(ref=11)),
                       DemoStep(observation=page("2"), action=Click(ref=12))),
                provenance=Provenance(recorder="hand-built test"))
    shortcuts = [e for e in induce_lattice(demo).edges[0] if e.kind == "shortcut"]
    assert shortcuts and all(e.target == 2 and isinstance(e.step, TypeStep) for e in shortcuts)
    assert any(e.step.string == Field("target") for e in shortcuts)


def test_screen_reader_text_is_no_click_target() -> None:
    goal = flight_goal("11/12/2016")
    obs = Observation(goal=goal, elements=(
        DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
        DOMElement(ref=20, parent=1, tag="div", text="Providence, RI (PVD)", classes=("ui-menu-item-wrapper",),
                   left=4, top=130, width=126, height=12, depth=2),
        # jQuery UI's live region: clipped to a 1-px column at the page's edge
        DOMElement(ref=30, parent=1, tag="div", text="1 result is available, use up and down arrow keys",
                   left=-1, top=113, width=1, height=192, depth=2),
    ))
    step = ClickStep(Like(Lit("result")))
    assert step.actions(obs) == [] and step.size(scene_of(obs)) == 0
    assert [a.ref for a in ClickStep(Tag("div")).actions(obs)] == [20]
