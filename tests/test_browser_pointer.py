"""Clicks land on their target: at its centre when that is where the browser hit-tests it, else at a visible
point of it that does, and never on whatever covers it (ElementCoveredError when something covers all of it)."""

from __future__ import annotations

import pytest

from webagent.browser import ElementCoveredError, StaleRefError
from webagent.core import Click

pytestmark = pytest.mark.browser

CLICKS_JS = "() => window.__clicks"


def _ref(elements, id_):
    return next(e.ref for e in elements if e.id == id_)


def test_a_partly_covered_button_is_clicked_where_it_shows(run, page, local_url):
    run(page.goto(local_url("covered.html")))
    elements = run(page.observe())
    run(page.act(Click(ref=_ref(elements, "partly"))))
    assert run(page.evaluate(CLICKS_JS)) == ["partly"]  # the lid over its centre got nothing


def test_a_covered_or_unreachable_button_is_not_clicked_and_the_error_says_why(run, page, local_url):
    run(page.goto(local_url("covered.html")))
    elements = run(page.observe())
    with pytest.raises(ElementCoveredError, match=r"ref \d+ is covered .*by <div>#slab\.cover"):
        run(page.act(Click(ref=_ref(elements, "buried"))))
    with pytest.raises(ElementCoveredError, match=r"ref \d+ has no point in view to click"):
        run(page.act(Click(ref=_ref(elements, "offside"))))
    assert run(page.evaluate(CLICKS_JS)) == []
    assert issubclass(ElementCoveredError, StaleRefError)  # training records it as a failed step, as a stale ref


def test_a_click_waits_for_a_cover_on_its_way_out(run, page, local_url):
    """The veil over the button fades for 300 ms after it was observed (a picker closing after its choice): the
    click goes to the button once the veil is gone, not to the veil, and not as an error."""
    run(page.goto(local_url("covered.html")))
    elements = run(page.observe())
    run(page.evaluate("() => window.liftVeil()"))
    run(page.act(Click(ref=_ref(elements, "waiting"))))
    assert run(page.evaluate(CLICKS_JS)) == ["waiting"]


def test_clicks_through_a_label_or_a_target_that_takes_no_clicks_still_count(run, page, local_url):
    """A checkbox under its own label's drawn box is clicked through the label (which toggles it), and a span
    with pointer-events none is clicked on the element under it, as a person's click there would be."""
    run(page.goto(local_url("covered.html")))
    elements = run(page.observe())
    run(page.act(Click(ref=_ref(elements, "agree"))))
    assert run(page.evaluate("() => document.getElementById('agree').checked")) is True
    run(page.act(Click(ref=_ref(elements, "icon"))))
    assert run(page.evaluate(CLICKS_JS))[-1] == "icon-button"
