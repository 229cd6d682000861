"""Our DOM extraction on real Chromium: agreement with MiniWoB's getDOMInfo, and a local non-MiniWoB page."""

from __future__ import annotations

import pytest

from webagent.core import Click, Type
from webagent.tasks import MiniWoBTask

pytestmark = pytest.mark.browser

# getDOMInfo's leaves as (ref, tag, text); text pseudo-elements restart at -1 like ours.
_DOMINFO_LEAVES = """() => {
  core.nextTextRefCode = -1;
  const out = [];
  const walk = (n) => { if (!n.children.length) out.push([n.ref, n.tag.toLowerCase(), n.text || '']);
                        n.children.forEach(walk); };
  walk(core.getDOMInfo());
  return out;
}"""


@pytest.mark.parametrize("task", ["login-user", "click-checkboxes", "email-inbox-forward-nl", "click-dialog",
                                  "social-media", "click-tab-2"])
def test_leaves_agree_with_getdominfo(run, page, task):
    miniwob = MiniWoBTask(task, page)
    run(miniwob.reset(seed=7))
    ours = [(e.ref, e.tag, e.text) for e in run(page.observe()) if e.is_leaf]
    theirs = [tuple(x) for x in run(page.evaluate(_DOMINFO_LEAVES))]
    assert len(ours) > 3
    assert ours == theirs


def test_refs_stable_within_episode_and_fresh_after_reset(run, page):
    task = MiniWoBTask("click-checkboxes", page)
    run(task.reset(seed=1))
    first = run(page.observe())
    box = next(e for e in first if e.tag == "input_checkbox")
    run(page.act(Click(ref=box.ref)))
    second = run(page.observe())
    assert [e.ref for e in first] == [e.ref for e in second]
    clicked = next(e for e in second if e.ref == box.ref)
    assert clicked.checked is True and clicked.tampered and clicked.focused
    run(task.reset(seed=2))
    assert not any(e.tampered for e in run(page.observe()))


def _by_id(elements):
    return {e.id: e for e in elements if e.id}


def test_local_page_extraction(run, page, local_url):
    run(page.goto(local_url("extraction.html")))
    elements = run(page.observe())
    ids = _by_id(elements)
    # hidden (display none / visibility hidden) and zero-size elements are skipped with their subtrees
    for hidden in ("gone", "gone-child", "ghost", "empty-box"):
        assert hidden not in ids
    assert not any(e.text == "ghost text" for e in elements)
    # nesting: parent refs and depths chain up to the body
    deep = ids["deep"]
    assert deep.text == "Deep text" and deep.is_leaf
    chain = [deep]
    by_ref = {e.ref: e for e in elements}
    while chain[-1].parent is not None:
        chain.append(by_ref[chain[-1].parent])
    assert [e.tag for e in chain] == ["span", "div", "section", "div", "body"]
    assert [e.depth for e in chain] == [5, 4, 3, 2, 1]
    # mixed text becomes t pseudo-elements with negative refs around the <b>
    mixed = [e for e in elements if e.parent == ids["mixed"].ref]
    assert [(e.tag, e.text) for e in mixed] == [("t", "Hello"), ("b", "bold"), ("t", "world")]
    assert all(e.ref < 0 for e in mixed if e.tag == "t") and not ids["mixed"].is_leaf
    # the form's state
    assert ids["name"].tag == "input_text" and ids["name"].value == "prefilled"
    assert ids["secret"].tag == "input_password" and ids["secret"].value == ""
    assert ids["agree"].tag == "input_checkbox" and ids["agree"].checked is True
    assert ids["pick"].value == "b" and ids["notes"].value == "some notes"
    assert ids["go"].text == "Send"
    # colours and boxes (page coordinates: the off-screen button is below the 400 px viewport)
    assert ids["colored"].fg_color == (1.0, 0.0, 0.0, 1.0)
    assert ids["colored"].bg_color == pytest.approx((0.0, 0.0, 1.0, 0.5))
    assert ids["offscreen"].top == pytest.approx(2000) and ids["offscreen"].height > 0
    assert "box" in ids["outer"].classes and "main" in ids["outer"].classes


def test_actions_on_local_page(run, page, local_url):
    run(page.goto(local_url("extraction.html")))
    ids = _by_id(run(page.observe()))
    # clipped by a scrolled container although inside the window: the container scrolls, then the click lands
    assert ids["folded"].top > 100 + 60
    run(page.act(Click(ref=ids["folded"].ref)))
    assert run(page.evaluate("() => document.body.dataset.folded")) == "clicked"
    run(page.act(Type(ref=ids["name"].ref, text="Ada")))  # replaces the prefilled value
    run(page.act(Click(ref=ids["offscreen"].ref)))  # scrolled into view, then clicked for real
    ids = _by_id(run(page.observe()))
    assert ids["name"].value == "Ada"
    assert run(page.evaluate("() => document.title")) == "offscreen clicked"
    assert ids["offscreen"].tampered


def test_typing_sends_the_key_events_playwright_sends(run, page, local_url):
    """Typing sends every key at once (one round trip, not two per character); the page must see the very events,
    in the same order, that Playwright's key-by-key ``keyboard.type`` produces, and end with the same value."""
    text = 'Hi, Bob! "Re: 42" -- ok? (a_b@c.de) ~100% é\n'
    run(page.goto(local_url("keys.html")))
    ids = _by_id(run(page.observe()))
    run(page.act(Type(ref=ids["a"].ref, text=text)))
    ours = run(page.evaluate("() => window.keyLog.splice(0)"))
    run(page.raw.focus("#b"))
    run(page.raw.keyboard.type(text))
    theirs = run(page.evaluate("() => window.keyLog.splice(0)"))
    assert ours == theirs
    assert len(ours) > 3 * len(text)  # keydown, keypress, input, keyup for (nearly) every character
    values = run(page.evaluate("() => [document.querySelector('#a').value, document.querySelector('#b').value]"))
    assert values[0] == values[1] == text.rstrip("\n")


def test_a_button_or_link_is_one_target_with_its_whole_text(run, page, local_url):
    """Off MiniWoB, a button or link whose markup only styles its words ("Clear completed (<span>2</span>)") is
    observed as one leaf with its rendered text. One whose parts are named (an icon's class, a sender and a subject)
    or that holds a control stays a container of those targets."""
    run(page.goto(local_url("atomic.html")))
    elements = run(page.observe())
    by_id = {e.id: e for e in elements if e.id}
    clear = by_id["clear"]
    assert clear.is_leaf and clear.text == "Clear completed (2)" and clear.classes == ("footer-button",)
    assert not any(e.parent == clear.ref for e in elements)
    assert by_id["more"].is_leaf and by_id["more"].text == "Read more"
    for container in ("trash", "row", "wrapper"):
        assert not by_id[container].is_leaf, container
    assert [e.text for e in elements if e.parent == by_id["row"].ref] == ["Bob", "Lunch"]
    assert any("icon-trash" in e.classes and e.parent == by_id["trash"].ref for e in elements)


def test_what_a_box_of_no_size_holds_is_still_seen(run, page, local_url):
    """A zero-height wrapper around an absolutely positioned checkbox shows that checkbox; one that clips its
    overflow, or is not displayed, shows nothing."""
    run(page.goto(local_url("atomic.html")))
    ids = {e.id for e in run(page.observe()) if e.id}
    assert "toggle-all" in ids
    assert "clipped" not in ids and "undisplayed" not in ids


def test_an_element_whose_elements_show_nothing_is_one_leaf_with_its_text(run, page, local_url):
    """An accordion header holding an empty icon and its words is one target reading them (as the demo importer
    reads it), not an unclickable container beside loose text; on MiniWoB's accordion the click then expands."""
    run(page.goto(local_url("atomic.html")))
    elements = run(page.observe())
    header = next(e for e in elements if e.id == "header")
    assert header.is_leaf and header.text == "Section #1"
    assert not any(e.parent == header.ref for e in elements)
    task = MiniWoBTask("click-collapsible-nodelay", page)
    run(task.reset(seed=3))
    before = run(page.observe())
    header = next(e for e in before if e.tag == "h3")
    assert header.is_leaf and header.text.startswith("Section #")
    run(page.act(Click(ref=header.ref)))
    after = run(page.observe())
    assert any(e.parent is not None and e.is_leaf and len(e.text) > 40 for e in after)  # the section's text shows


def test_script_markers_inside_an_element_leave_its_text_its_own(run, page, local_url):
    """emberjs brackets each bound value with <script> markers: the label is still one leaf reading "buy milk"."""
    run(page.goto(local_url("atomic.html")))
    bound = next(e for e in run(page.observe()) if e.id == "bound")
    assert bound.is_leaf and bound.text == "buy milk"


def test_an_svg_shape_and_text_carry_the_colour_of_their_fill(run, page):
    """count-shape's items are SVG shapes and letters drawn by their fill: a red circle is red (its background
    colour), a yellow "4" yellow (its text colour); CSS color and background-color alone read them all as black."""
    task = MiniWoBTask("count-shape", page)
    run(task.reset(seed=3))
    svg = run(page.evaluate("""() => [...document.querySelectorAll('svg circle, svg rect, svg polygon, svg text')]
        .map((el) => [el.localName, el.textContent, getComputedStyle(el).fill])"""))
    assert svg, "the task draws its items in an SVG"
    ours = [e for e in run(page.observe()) if e.tag in ("circle", "rect", "polygon", "text")]
    assert len(ours) == len(svg)

    def rgb(fill: str) -> tuple[float, float, float]:
        r, g, b = (float(x) / 255 for x in fill[fill.index("(") + 1:fill.index(")")].split(",")[:3])
        return (r, g, b)

    for element, (name, _, fill) in zip(ours, svg):
        shown = element.fg_color[:3] if name == "text" else element.bg_color[:3]
        assert shown == pytest.approx(rgb(fill)), (name, fill, element)
    assert len({(e.fg_color if e.tag == "text" else e.bg_color) for e in ours}) > 1  # not all one colour
