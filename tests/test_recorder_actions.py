"""The recorder on a TodoMVC-shaped page, driven by real mouse and keyboard input: typing then Enter is a Type and
a Press, a double click is one DoubleClick, and a click on a control that hovering its row revealed is a Hover on
the row then the Click. Then the demo replays to the same outcome and induces a workflow with those steps. On a
form, keys that edit a field (a time's segments) are typing and the others (Enter in a note, Escape, Tab that
focuses no field typed into) are presses."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.test_recorder import assert_round_trips, centre
from webagent.core import Click, DoubleClick, Goal, Hover, Press, Type
from webagent.demos import Demo
from webagent.demos.recorder import Recorder
from webagent.demos.replay import StepStatus, replay
from webagent.demos.summary import summarise
from webagent.workflows import DoubleClickStep, HoverStep, PressStep, induce_lattice

pytestmark = pytest.mark.browser

DONE = "document.title === 'todos: Buy oat milk'"


async def todo_session(recorder: Recorder) -> None:
    raw = recorder.page.raw
    await raw.mouse.click(*await centre(recorder.page, "#new-todo"))
    await raw.keyboard.type("Buy milk")
    await raw.keyboard.press("Enter")
    await raw.keyboard.type("Walk the dog")  # the field kept the focus: no click first
    await raw.keyboard.press("Enter")
    await raw.mouse.dblclick(*await centre(recorder.page, "#row-0 label"))  # opens the editor, text selected
    await raw.keyboard.type("Buy oat milk")
    await raw.keyboard.press("Enter")
    # Away from the rows first, then onto row 1's destroy button the way a hand moves: it shows only on :hover.
    await raw.mouse.move(5, 5)
    x, y = await destroy_button_centre(recorder, "#row-1")
    await raw.mouse.move(x, y, steps=8)
    await raw.mouse.down()
    await raw.mouse.up()


async def destroy_button_centre(recorder: Recorder, row: str) -> tuple[float, float]:
    """Where the row's destroy button shows while the row is hovered (the page's CSS: 24 px, 6 px from the right,
    8 px from the top), without hovering it."""
    box = await recorder.page.raw.locator(row).bounding_box()
    assert box is not None
    return box["x"] + box["width"] - 6 - 12, box["y"] + 8 + 12


async def record_todos(browser, url: str) -> Demo:
    async with await Recorder.open(url, browser=browser, goal=Goal(utterance="Add Buy oat milk", fields={
            "first": "Buy milk", "second": "Walk the dog", "edited": "Buy oat milk"}), success=DONE) as recorder:
        await recorder.start()
        await todo_session(recorder)
        demo = await recorder.finish(timeout_s=10)
        assert recorder.last_stop_reason == "success check passed"
    return demo


@pytest.fixture(scope="module")
def todo_demo(run, browser, local_url) -> Demo:
    return run(record_todos(browser, local_url("recorder_todo.html")))


def element(demo: Demo, index: int):
    step = demo.steps[index]
    found = step.observation.element(step.action.ref)
    assert found is not None, f"step {index}: ref {step.action.ref} not in its own observation"
    return found


def test_keys_double_clicks_and_hovers_are_recorded(todo_demo: Demo, tmp_path: Path) -> None:
    demo = todo_demo
    kinds = [type(s.action) for s in demo.steps]
    assert kinds == [Type, Press, Type, Press, DoubleClick, Type, Press, Hover, Click]
    assert [s.action.text for s in demo.steps if isinstance(s.action, Type)] == ["Buy milk", "Walk the dog",
                                                                                 "Buy oat milk"]
    assert {s.action.key for s in demo.steps if isinstance(s.action, Press)} == {"Enter"}
    assert [element(demo, i).id for i in (0, 1, 2, 3)] == ["new-todo"] * 4
    assert element(demo, 1).value == "Buy milk"  # Enter's observation: typed, not yet added
    assert element(demo, 4).tag == "label" and element(demo, 4).text == "Buy milk"
    assert (element(demo, 5).classes, element(demo, 6).classes) == (("edit",), ("edit",))
    hover, destroy = element(demo, 7), element(demo, 8)
    assert hover.id == "row-1" and destroy.classes == ("destroy",) and destroy.parent == hover.ref
    # The Hover's page is the one before the pointer reached the row: the button is not on it yet.
    assert demo.steps[7].observation.element(destroy.ref) is None
    assert demo.reward == 1.0
    assert_round_trips(demo, tmp_path)
    text = summarise(demo)
    assert "Press Enter on <input_text>" in text and "DoubleClick <label> 'Buy milk'" in text and "Hover <li>" in text


def test_recorded_todos_replay_and_induce_the_new_steps(run, browser, local_url, todo_demo: Demo) -> None:
    result = run(replay(todo_demo, browser=browser, url=local_url("recorder_todo.html"), success=DONE))
    # Refs are handed out as elements first show, so one hovered while recording (row 0's destroy button, under
    # the pointer at the double click) can shift later refs: those steps are found again by tag and text.
    assert {s.status for s in result.steps} <= {StepStatus.OK, StepStatus.RE_RESOLVED}, result.lines()
    assert [type(s.executed) for s in result.steps] == [type(s.action) for s in todo_demo.steps]
    assert result.reward == 1.0 and result.reproduced

    lattice = induce_lattice(todo_demo)
    kinds = [{type(e.step) for e in out if e.target == i + 1 and e.step is not None}
             for i, out in enumerate(lattice.edges)]
    assert PressStep in kinds[1] and DoubleClickStep in kinds[4] and HoverStep in kinds[7]
    press = [e.step for e in lattice.edges[1] if isinstance(e.step, PressStep)]
    assert all(step.key == "Enter" for step in press)


async def record_keys(browser, url: str) -> Demo:
    async with await Recorder.open(url, browser=browser, goal="Fill the form", success="document.title === 'saved'") \
            as recorder:
        await recorder.start()
        page, raw = recorder.page, recorder.page.raw
        await raw.mouse.click(*await centre(page, "#search"))
        await raw.keyboard.type("ca")
        for key in ("ArrowDown", "ArrowDown", "Escape", "Tab"):  # Tab to the note, which is then clicked
            await raw.keyboard.press(key)
        await raw.mouse.click(*await centre(page, "#note"))
        await raw.keyboard.type("hi")
        await raw.keyboard.press("Enter")  # a key of its own: its line break is not typing
        await raw.keyboard.type("there")
        await raw.keyboard.press("Tab")  # only moves the focus to the time typed into next: no step
        await raw.keyboard.type("0930AM")
        await raw.keyboard.press("ArrowUp")  # steps the time's last segment: part of typing it
        await raw.mouse.click(*await centre(page, "#save"))
        demo = await recorder.finish(timeout_s=10)
        assert recorder.last_stop_reason == "success check passed"
    return demo


def test_keys_that_edit_are_typing_and_the_others_presses(run, browser, local_url) -> None:
    demo = run(record_keys(browser, local_url("recorder_keys.html")))
    ids = [element(demo, i).id for i in range(len(demo.steps))]
    actions = [s.action for s in demo.steps]
    search, note, when = (next(e.ref for e in demo.steps[0].observation.elements if e.id == i)
                          for i in ("search", "note", "when"))
    assert actions[:5] == [Type(ref=search, text="ca"), Press(ref=search, key="ArrowDown"),
                           Press(ref=search, key="ArrowDown"), Press(ref=search, key="Escape"),
                           Press(ref=search, key="Tab")]
    assert actions[5:8] == [Type(ref=note, text="hi"), Press(ref=note, key="Enter"),
                            Type(ref=note, text="hi\nthere")]
    time = demo.final_observation.element(when).value
    assert time in ("21:30", "09:31") and actions[8] == Type(ref=when, text=time)  # ArrowUp stepped PM or a minute
    assert ids[9:] == ["save"] and isinstance(actions[9], Click)
