"""DoubleClick, Hover and Press act with real input like Click and Type, and every action reaches elements inside
open shadow roots and same-origin frames, on real pages in a real Chromium (AsyncBrowserPage, its blocking mirror BrowserPage
over it, and the runtime's driver of a user's Playwright sync Page)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from webagent.browser.sync import BrowserPage, shared_loop
from webagent.core import Click, DoubleClick, Goal, Hover, Observation, Press, Type
from webagent.policies.action_coding import ActionNotRepresentableError, encode_action, on_target_leaf
from webagent.policies.featurize import Featurizer
from webagent.policies.featurizer_config import FeaturizerConfig

pytestmark = pytest.mark.browser

KEYS_JS = "() => window.keys.splice(0)"
TITLE_JS = "() => document.title"


def _ids(elements):
    return {e.id: e for e in elements if e.id}


def _observe(run, page):
    return _ids(run(page.observe()))


# --- Press ------------------------------------------------------------------------------------------------------


def test_press_sends_one_real_key_with_its_key_code(run, page, local_url):
    run(page.goto(local_url("actions_keys.html")))
    ids = _observe(run, page)
    for key, code in (("Enter", 13), ("Escape", 27), ("Tab", 9)):
        run(page.act(Press(ref=ids["field"].ref, key=key)))
        assert run(page.evaluate(KEYS_JS)) == [f"field {key} {code}"]
    # the Tab moved the focus on, as a real one does; a Press types nothing and selects nothing
    assert run(page.evaluate("() => document.activeElement.id")) == "new"
    assert _observe(run, page)["field"].value == "keep me"


def test_press_enter_adds_an_item_and_submits_a_form(run, page, local_url):
    run(page.goto(local_url("actions_keys.html")))
    ids = _observe(run, page)
    run(page.act(Type(ref=ids["new"].ref, text="Buy milk")))
    run(page.act(Press(ref=ids["new"].ref, key="Enter")))
    assert run(page.evaluate("() => [...document.querySelectorAll('#items li')].map((li) => li.textContent)")
               ) == ["Buy milk"]
    assert _observe(run, page)["new"].value == ""
    run(page.act(Press(ref=ids["q"].ref, key="Enter")))  # the browser's implicit submission
    assert run(page.evaluate("() => window.submits")) == ["cats"]


def test_press_on_an_element_that_takes_no_focus_leaves_the_focused_input(run, page, local_url):
    """The key goes where it would after a click there (the body), not into the input focused before."""
    run(page.goto(local_url("actions_keys.html")))
    ids = _observe(run, page)
    run(page.act(Type(ref=ids["new"].ref, text="draft")))
    run(page.evaluate(KEYS_JS))
    run(page.act(Press(ref=ids["panel"].ref, key="Enter")))
    assert run(page.evaluate(KEYS_JS)) == ["body Enter 13"]
    assert run(page.evaluate("() => document.querySelectorAll('#items li').length")) == 0


def test_only_named_keys_can_be_pressed():
    with pytest.raises(ValidationError):
        Press(ref=1, key="a")
    with pytest.raises(ValidationError):
        Press(ref=1, key="Control+A")


# --- DoubleClick and Hover --------------------------------------------------------------------------------------


def test_double_click_opens_an_editor_and_type_then_enter_commits(run, page, local_url):
    run(page.goto(local_url("actions_todo.html")))
    ids = _observe(run, page)
    assert "edit-milk" not in ids  # the editor shows only while editing
    run(page.act(DoubleClick(ref=ids["title-milk"].ref)))
    ids = _observe(run, page)
    assert ids["edit-milk"].value == "Buy milk" and ids["edit-milk"].focused
    assert "title-milk" not in ids
    run(page.act(Type(ref=ids["edit-milk"].ref, text="Buy oat milk")))  # replaces the old title
    run(page.act(Press(ref=ids["edit-milk"].ref, key="Enter")))
    ids = _observe(run, page)
    assert "edit-milk" not in ids
    assert ids["title-milk"].text == "Buy oat milk" and ids["title-dog"].text == "Walk the dog"


def test_hover_reveals_a_button_that_a_click_then_reaches(run, page, local_url):
    run(page.goto(local_url("actions_todo.html")))
    ids = _observe(run, page)
    assert "destroy-dog" not in ids and "destroy-milk" not in ids
    run(page.act(Hover(ref=ids["row-dog"].ref)))
    assert run(page.evaluate("() => window.entered")) == ["row-dog"]
    ids = _observe(run, page)  # the mouse stayed on the row
    assert "destroy-dog" in ids and "destroy-milk" not in ids
    assert not ids["row-dog"].tampered  # hovering is not clicking
    run(page.act(Click(ref=ids["destroy-dog"].ref)))
    ids = _observe(run, page)
    assert "row-dog" not in ids and "row-milk" in ids


def test_a_hover_on_a_row_is_scored_as_the_same_hover_on_the_leaf_under_its_centre(run, page, local_url):
    # pi_w hovers the container its demos hovered; DOMnet scores leaves only, so it learns the hover on the leaf the
    # mouse lands on, and that hover reveals the same button.
    run(page.goto(local_url("actions_todo.html")))
    elements = run(page.observe())
    obs = Observation(goal=Goal(utterance='Delete "Walk the dog"'), elements=tuple(elements))
    ids = _ids(elements)
    row = Hover(ref=ids["row-dog"].ref)
    leaf = on_target_leaf(row, obs)
    assert leaf == Hover(ref=ids["title-dog"].ref)
    assert on_target_leaf(Click(ref=ids["title-dog"].ref), obs) == Click(ref=ids["title-dog"].ref)  # a leaf stays
    assert on_target_leaf(Type(ref=ids["row-dog"].ref, text="x"), obs).ref == ids["row-dog"].ref  # not a pointer
    features = Featurizer(FeaturizerConfig()).featurize(obs)
    with pytest.raises(ActionNotRepresentableError):
        encode_action(row, features)
    assert features.refs[encode_action(leaf, features).element] == ids["title-dog"].ref
    run(page.act(leaf))
    assert run(page.evaluate("() => window.entered")) == ["row-dog"]
    assert "destroy-dog" in _ids(run(page.observe()))


# --- shadow roots and frames ------------------------------------------------------------------------------------


def test_open_shadow_roots_are_observed_and_acted_in(run, page, local_url):
    run(page.goto(local_url("actions_trees.html")))
    elements = run(page.observe())
    ids, by_ref = _ids(elements), {e.ref: e for e in elements}
    card = ids["card"]
    assert by_ref[ids["shadow-input"].parent].id == "inner" and by_ref[ids["inner"].parent] is card
    assert ids["shadow-input"].tag == "input_text" and ids["shadow-input"].value == "old"
    assert by_ref[ids["slotted"].parent].id == "inner"  # rendered in the slot, so under the slot's parent
    assert ids["slotted"].text == "Slotted text"
    assert ids["nested-button"].text == "Nested"  # a shadow root inside a shadow root
    assert "closed" in ids and not any(e.text == "Closed" for e in elements)  # a closed root is not readable
    run(page.act(Type(ref=ids["shadow-input"].ref, text="new")))
    run(page.act(Click(ref=ids["shadow-button"].ref)))
    assert run(page.evaluate(TITLE_JS)) == "shadow:new"
    ids = _observe(run, page)
    assert ids["shadow-input"].value == "new"
    assert ids["shadow-button"].tampered and not ids["card"].tampered  # the click was the button's, not its host's
    run(page.act(Click(ref=ids["nested-button"].ref)))
    assert run(page.evaluate(TITLE_JS)) == "nested clicked"


def test_same_origin_frames_are_observed_with_page_boxes_and_acted_in(run, page, local_url):
    run(page.goto(local_url("actions_trees.html")))
    elements = run(page.observe())
    ids, by_ref = _ids(elements), {e.ref: e for e in elements}
    frame, button = ids["frame"], ids["frame-button"]
    assert by_ref[by_ref[button.parent].parent] is frame  # the frame's body is the frame element's child
    # the frame at (50, 220), its border 5 px and padding 7 px, the button's margin 30 px by 20 px
    assert (button.left, button.top) == pytest.approx((50 + 5 + 7 + 30, 220 + 5 + 7 + 20))
    assert "sandboxed-button" not in ids and "sandboxed" in ids  # a cross-origin frame's content is left out
    run(page.act(Click(ref=button.ref)))
    assert run(page.evaluate(TITLE_JS)) == "frame clicked"
    run(page.act(Type(ref=ids["frame-input"].ref, text="in a frame")))
    run(page.act(Click(ref=ids["far-button"].ref)))  # below the window: the page scrolls to it first
    assert run(page.evaluate(TITLE_JS)) == "far clicked"
    ids = _observe(run, page)
    assert ids["frame-input"].value == "in a frame" and ids["far-button"].tampered
    assert ids["far-button"].top == pytest.approx(1500 + 5 + 7)  # page coordinates, whatever the scroll


# --- the sync paths ---------------------------------------------------------------------------------------------


def test_the_sync_facade_acts_alike(run, page, local_url):
    sync = BrowserPage(page, shared_loop())
    sync.goto(local_url("actions_todo.html"))
    ids = _ids(sync.observe())
    sync.act(Hover(ref=ids["row-milk"].ref))
    sync.act(DoubleClick(ref=ids["title-milk"].ref))
    ids = _ids(sync.observe())
    assert "destroy-milk" in ids and ids["edit-milk"].value == "Buy milk"
    sync.act(Type(ref=ids["edit-milk"].ref, text="Oats"))
    sync.act(Press(ref=ids["edit-milk"].ref, key="Enter"))
    assert _ids(sync.observe())["title-milk"].text == "Oats"


def test_the_driver_of_a_user_sync_page_acts_alike(local_url):
    """A user's Playwright sync Page, driven where the user's calls run (no event loop on this thread)."""
    from playwright.sync_api import sync_playwright

    from webagent.browser import LAUNCH_ARGS, BrowserNotFoundError, find_browser
    from webagent.runtime.drivers import Driver
    from webagent.runtime.episode import Act, ActFailed, Observe

    try:
        executable = find_browser().executable_path
    except BrowserNotFoundError:
        pytest.skip("no Chromium installed")
    with sync_playwright() as p:  # (this thread runs no event loop: the shared one has a thread of its own)
        browser = p.chromium.launch(executable_path=executable, args=list(LAUNCH_ARGS))
        try:
            driver = Driver(browser.new_page())

            def act(action) -> None:
                failed = driver.handle(Act(action))
                assert not isinstance(failed, ActFailed), failed

            driver.goto(local_url("actions_todo.html"))
            ids = _ids(driver.handle(Observe()).elements)
            act(Hover(ref=ids["row-milk"].ref))
            act(DoubleClick(ref=ids["title-milk"].ref))
            ids = _ids(driver.handle(Observe()).elements)
            assert "destroy-milk" in ids and ids["edit-milk"].value == "Buy milk"
            act(Type(ref=ids["edit-milk"].ref, text="Oats"))
            act(Press(ref=ids["edit-milk"].ref, key="Enter"))
            assert _ids(driver.handle(Observe()).elements)["title-milk"].text == "Oats"
            driver.goto(local_url("actions_trees.html"))
            ids = _ids(driver.handle(Observe()).elements)
            act(Type(ref=ids["shadow-input"].ref, text="typed"))
            act(Click(ref=ids["shadow-button"].ref))
            assert driver.page.title() == "shadow:typed"
            act(Click(ref=ids["frame-button"].ref))
            assert driver.page.title() == "frame clicked"
            driver.close()
        finally:
            browser.close()
