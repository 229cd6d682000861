"""The recorder on real Chromium, driven by scripts acting as a person (Playwright mouse and keyboard on the
page, located by CSS, independently of our extraction): the demo holds exactly the actions performed, on the
right elements, each with the page as it was just before the action."""

from __future__ import annotations

from pathlib import Path

import pytest

from webagent.browser import AsyncBrowserPage
from webagent.core import Click, Goal, Press, Type
from webagent.demos import Demo, RecorderError, load_demo, save_demo
from webagent.demos.recorder import RECORDER_NAME, NothingRecordedError, Recorder, RecorderConfig, record

pytestmark = pytest.mark.browser

FORM_SUCCESS = "document.title === 'signed up'"


async def centre(page: AsyncBrowserPage, selector: str) -> tuple[float, float]:
    box = await page.raw.locator(selector).first.bounding_box(timeout=5000)
    assert box is not None, f"{selector} is not visible"
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def state(page_elements) -> list[tuple]:
    """What must be identical between two observations of one page state (focus and colours aside)."""
    return [(e.ref, e.tag, e.text, e.value, e.checked) for e in page_elements]


class User:
    """A person at the page: real mouse clicks at element centres and real key presses. Before each action it
    takes its own observation (``before``), to compare with what the recorder captured."""

    def __init__(self, page: AsyncBrowserPage) -> None:
        self.page = page
        self.before: list[list[tuple]] = []

    async def _look(self) -> None:
        self.before.append(state(await self.page.observe()))

    async def click(self, selector: str, look: bool = True) -> None:
        if look:
            await self._look()
        await self.page.raw.mouse.click(*await centre(self.page, selector))

    async def type_into(self, selector: str, text: str) -> None:
        """Click the field, then type: recorded as one Type (the click only focused it)."""
        await self.click(selector)
        await self.page.raw.keyboard.type(text)

    async def press(self, key: str) -> None:
        await self._look()
        await self.page.raw.keyboard.press(key)


async def login_user(user: User, goal: Goal) -> None:
    await user.type_into("#username", goal.fields["username"])
    # a typo fixed with Backspace: the Type holds the field's final value
    await user.type_into("#password", goal.fields["password"] + "x")
    await user.page.raw.keyboard.press("Backspace")
    await user.click("#subbtn")


async def click_checkboxes(user: User, goal: Goal) -> list[str]:
    """Tick the boxes the goal names (by label text), then Submit. Returns the labels ticked, in order."""
    wanted = [v for k, v in goal.fields.items() if k.startswith("target")]
    for label in wanted:
        await user.click(f"#boxes label:has-text('{label}') input")
    await user.click("#subbtn")
    return wanted


async def choose_list(user: User, goal: Goal) -> None:
    """Open the list with a click and pick the option in it (Playwright sets it as the native popup would)."""
    await user.click("#options")
    await user.page.raw.select_option("#options", label=goal.fields["target"])
    await user.click("button")


async def fill_form(user: User) -> None:
    await user.type_into("#name", "Ada")
    await user.page.raw.keyboard.press("Tab")  # moves the focus to the field typed into next: the Type stands for it
    await user._look()
    await user.page.raw.keyboard.type("ada@example.org")  # typing with no click first
    await user.press("Enter")  # a key of its own after typing: a Press
    await user.click("#news-label", look=True)  # a label's text: a non-leaf target with no leaf under the pointer
    await user.click("#tile-text")  # the span ignores the pointer: the target is the tile, the leaf is the span
    await user.click("#create")


async def record_miniwob(browser, task: str, seed: int, script) -> tuple[Demo, User]:
    async with await Recorder.open(f"miniwob:{task}", browser=browser) as recorder:
        goal = await recorder.start(seed=seed)
        user = User(recorder.page)
        await script(user, goal)
        demo = await recorder.finish(timeout_s=10)
        assert recorder.last_stop_reason == "task done"
    return demo, user


async def record_form(browser, url: str) -> tuple[Demo, User]:
    async with await Recorder.open(url, browser=browser, goal="Sign up as Ada with the blue theme",
                                   success=FORM_SUCCESS) as recorder:
        await recorder.start()
        user = User(recorder.page)
        await fill_form(user)
        demo = await recorder.finish(timeout_s=10)
        assert recorder.last_stop_reason == "success check passed"
    return demo, user


def target(demo: Demo, index: int):
    step = demo.steps[index]
    element = step.observation.element(step.action.ref)
    assert element is not None, f"step {index}: ref {step.action.ref} not in its own observation"
    return element


def assert_round_trips(demo: Demo, tmp_path: Path) -> None:
    assert load_demo(save_demo(demo, tmp_path / "demo.json.gz")) == demo


def assert_before_states(demo: Demo, user: User) -> None:
    """Observation i is the page just before action i: equal to what the user saw before acting."""
    assert len(user.before) == len(demo.steps)
    for i, (step, seen) in enumerate(zip(demo.steps, user.before)):
        assert step.observation.step == i
        assert state(step.observation.elements) == seen, f"step {i}: the observation is not the state before"


def test_login_user(run, browser, tmp_path):
    demo, user = run(record_miniwob(browser, "login-user", 7, login_user))
    fields = demo.goal.fields
    assert [type(s.action) for s in demo.steps] == [Type, Type, Click]
    assert [s.action.text for s in demo.steps[:2]] == [fields["username"], fields["password"]]
    assert [target(demo, i).id for i in range(3)] == ["username", "password", "subbtn"]
    # before typing the password the username is already in, the password field still empty
    assert target(demo, 0).value == "" and target(demo, 1).value == ""
    assert demo.steps[1].observation.element(target(demo, 0).ref).value == fields["username"]
    assert_before_states(demo, user)
    assert demo.reward == 1.0 and demo.task == "miniwob:login-user"
    assert demo.provenance.seed == 7 and demo.provenance.recorder == RECORDER_NAME and demo.provenance.created
    assert demo.final_observation is not None and demo.final_observation.step == 3
    assert_round_trips(demo, tmp_path)


def test_click_checkboxes(run, browser, tmp_path):
    demo, user = run(record_miniwob(browser, "click-checkboxes", 11, click_checkboxes))
    wanted = [v for k, v in demo.goal.fields.items() if k.startswith("target")]
    assert all(isinstance(s.action, Click) for s in demo.steps) and len(demo.steps) == len(wanted) + 1
    for i, label in enumerate(wanted):
        box = target(demo, i)
        assert box.tag == "input_checkbox" and box.checked is False  # unticked just before the click
        text = [e.text for e in demo.steps[i].observation.children(box.parent) if e.is_text]
        assert text == [label]
    assert target(demo, len(wanted)).id == "subbtn"
    assert_before_states(demo, user)
    assert demo.reward == 1.0
    assert_round_trips(demo, tmp_path)


def test_choosing_from_a_select_is_a_type_of_the_option_label(run, browser, tmp_path):
    demo, user = run(record_miniwob(browser, "choose-list", 5, choose_list))
    chosen = demo.goal.fields["target"]
    assert target(demo, 0).value != chosen  # the list showed another option before the choice
    assert [s.action for s in demo.steps] == [Type(ref=target(demo, 0).ref, text=chosen), Click(ref=target(demo, 1).ref)]
    assert target(demo, 0).tag == "select" and target(demo, 1).text == "Submit"
    assert demo.steps[1].observation.element(target(demo, 0).ref).value == chosen
    assert_before_states(demo, user)
    assert demo.reward == 1.0
    assert_round_trips(demo, tmp_path)


def test_form_page(run, browser, local_url, tmp_path):
    url = local_url("form_signup.html")
    demo, user = run(record_form(browser, url))
    actions = [s.action for s in demo.steps]
    assert actions[:2] == [Type(ref=target(demo, 0).ref, text="Ada"), Type(ref=target(demo, 1).ref, text="ada@example.org")]
    assert (target(demo, 0).id, target(demo, 1).id) == ("name", "email")
    assert actions[2] == Press(ref=target(demo, 1).ref, key="Enter")
    assert isinstance(actions[3], Click) and target(demo, 3).id == "news-label" and not target(demo, 3).is_leaf
    assert isinstance(actions[4], Click) and target(demo, 4).id == "tile-text"  # the leaf under the pointer
    assert isinstance(actions[5], Click) and target(demo, 5).text == "Create account"
    assert demo.steps[5].observation.element(target(demo, 1).ref).value == "ada@example.org"
    assert_before_states(demo, user)
    assert demo.reward == 1.0 and demo.task == url and demo.provenance.seed is None
    assert demo.final_observation is not None
    assert any(e.id == "welcome" for e in demo.final_observation.elements)
    assert_round_trips(demo, tmp_path)


def test_stop_and_timeout_end_an_episode(run, browser, local_url):
    """Without the success check holding, stop() ends the episode as a failure; a timeout too. Typing that
    leaves a field as it was is no Type: the click into the field stays a click."""

    async def scenario() -> tuple[Demo, str, str]:
        async with await Recorder.open(local_url("form_signup.html"), browser=browser, goal="Sign up",
                                       success=FORM_SUCCESS, config=RecorderConfig(timeout_s=10)) as recorder:
            await recorder.start()
            user = User(recorder.page)
            await user.type_into("#name", "x")
            await recorder.page.raw.keyboard.press("Backspace")
            await user.click("#tile-text")
            recorder.stop()
            stopped = await recorder.finish()
            stop_reason = recorder.last_stop_reason
            await recorder.start()
            with pytest.raises(NothingRecordedError, match="no actions were recorded"):
                await recorder.finish(timeout_s=0.3)  # nothing done before the timeout
            return stopped, stop_reason, recorder.last_stop_reason

    demo, stop_reason, timeout_reason = run(scenario())
    assert stop_reason == "stopped" and timeout_reason == "timed out"
    assert demo.reward == -1.0 and all(isinstance(s.action, Click) for s in demo.steps)
    assert [target(demo, i).id for i in range(len(demo.steps))] == ["name", "tile-text"]


def test_record_episodes_writes_files(run, browser, tmp_path):
    """``record`` (the CLI's entry point) records N episodes in a row, one file each, seeds in sequence; the
    ``on_start`` hook is where a script acts as the person on each fresh episode."""

    async def person(recorder: Recorder, goal: Goal) -> None:
        await login_user(User(recorder.page), goal)

    paths = run(record("miniwob:login-user", tmp_path, episodes=2, seed=40, browser=browser, on_start=person,
                       config=RecorderConfig(timeout_s=10)))
    demos = [load_demo(p) for p in paths]
    assert [p.parent for p in paths] == [tmp_path, tmp_path] and paths[0] != paths[1]
    assert [d.provenance.seed for d in demos] == [40, 41]
    assert demos[0].goal != demos[1].goal
    assert all(d.reward == 1.0 and len(d.steps) == 3 for d in demos)


def test_bad_spec_is_a_recorder_error(run, browser):
    with pytest.raises(RecorderError, match="no-such-task"):
        run(Recorder.open("miniwob:no-such-task", browser=browser))
    with pytest.raises(RecorderError, match="own goal"):
        run(Recorder.open("miniwob:click-button", browser=browser, goal="x"))
