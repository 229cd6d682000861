"""The embedded webmail demo (examples/webmail) in real Chromium: seeded inboxes, splits, goals and every flow.

The flows are driven the way an agent drives them: real mouse clicks on elements and real key events.
"""

from __future__ import annotations

import functools
import http.server
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Error as PlaywrightError, Page, sync_playwright

pytestmark = pytest.mark.browser

APP_DIR = Path(__file__).parents[1] / "examples" / "webmail"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run",
]
TIMEOUT_MS = 5_000
VIEWPORT = {"width": 400, "height": 600}
MANY_SEEDS = 200


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - signature fixed by the base class
        pass


@pytest.fixture(scope="module")
def base_url() -> Iterator[str]:
    handler = functools.partial(_QuietHandler, directory=str(APP_DIR))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/index.html"
    server.shutdown()
    server.server_close()
    thread.join(timeout=5)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}")
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=30_000)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport=VIEWPORT)
    tab = context.new_page()
    tab.set_default_timeout(TIMEOUT_MS)
    errors: list[str] = []
    tab.on("pageerror", lambda exc: errors.append(str(exc)))
    yield tab
    context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"


def open_app(page: Page, base_url: str, query: str = "") -> None:
    page.goto(base_url + query, wait_until="load")


def senders(page: Page) -> list[str]:
    return page.evaluate("webmail.inbox().map(e => e.sender)")


def open_email_from(page: Page, sender: str) -> None:
    page.locator(".email-row", has=page.locator(".sender", has_text=sender)).click()
    page.locator(".email-view .sender", has_text=sender).wait_for()


def check(page: Page, fields: dict[str, str]) -> bool:
    return page.evaluate("goal => webmail.check(goal)", fields)


# ---------- inboxes ----------


def test_default_inbox_is_friendly_and_fits_the_viewport(page: Page, base_url: str) -> None:
    open_app(page, base_url)
    names = senders(page)
    assert {"Bob", "Carol"} <= set(names) and "Alice" not in names
    assert page.locator(".email-row").count() == len(names)
    assert page.locator(".email-row").first.locator(".snippet").inner_text().startswith("Are you free")
    # Every row is on screen at 400x600 and the view stays small enough for an agent to read whole.
    last_box = page.locator(".email-row").last.bounding_box()
    assert last_box is not None and last_box["y"] + last_box["height"] <= VIEWPORT["height"]
    visible = page.evaluate(
        "[...document.querySelectorAll('#app *')].filter(e => e.getBoundingClientRect().width > 0).length"
    )
    assert 15 <= visible <= 80


def test_seeded_inbox_is_deterministic_and_matches_generate(page: Page, base_url: str) -> None:
    open_app(page, base_url, "?seed=7")
    first = page.evaluate("webmail.inbox()")
    open_app(page, base_url, "?seed=7")
    assert page.evaluate("webmail.inbox()") == first
    assert page.evaluate("webmail.generate(7, 'train')") == first
    assert page.locator(".email-row .sender").all_inner_texts() == [e["sender"] for e in first]

    inboxes = page.evaluate(f"[...Array({MANY_SEEDS}).keys()].map(s => webmail.generate(s, 'train'))")
    sizes = {len(inbox) for inbox in inboxes}
    assert sizes == {3, 4, 5, 6}
    for inbox in inboxes:
        names = [e["sender"] for e in inbox]
        assert len(set(names)) == len(names), names
        assert len({e["subject"] for e in inbox}) == len(inbox)
    distinct = {tuple(e["sender"] for e in inbox) for inbox in inboxes}
    assert len(distinct) > MANY_SEEDS * 0.95


def test_splits_draw_from_disjoint_name_lists(page: Page, base_url: str) -> None:
    open_app(page, base_url, "?seed=3&split=test")
    train = page.evaluate("webmail.names('train')")
    test = page.evaluate("webmail.names('test')")
    assert len(train) >= 150 and len(test) >= 30
    assert len(set(train)) == len(train) and len(set(test)) == len(test)
    assert not set(train) & set(test)
    # No name inside another, so a name found in an utterance is never a fragment of a longer one.
    lowered = [n.lower() for n in train + test]
    assert not [(a, b) for a in lowered for b in lowered if a != b and a in b]
    assert set(senders(page)) <= set(test)
    for split, names in (("train", set(train)), ("test", set(test))):
        drawn = page.evaluate(
            f"[...Array({MANY_SEEDS}).keys()].flatMap(s => webmail.generate(s, '{split}').map(e => e.sender))"
        )
        assert set(drawn) <= names
    assert page.evaluate("webmail.generate(3, 'train')") != page.evaluate("webmail.inbox()")


def test_bad_query_shows_an_error_instead_of_an_inbox(page: Page, base_url: str) -> None:
    open_app(page, base_url, "?seed=abc")
    assert "seed" in page.evaluate("webmail.error")
    assert page.locator(".error").inner_text().startswith("Invalid ?seed=abc")
    assert page.locator(".email-row").count() == 0
    open_app(page, base_url, "?seed=1&split=dev")
    assert "split" in page.evaluate("webmail.error")


def test_page_loads_nothing_from_outside_localhost(browser: Browser, base_url: str) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    tab = context.new_page()
    urls: list[str] = []
    tab.on("request", lambda request: urls.append(request.url))
    tab.goto(base_url + "?seed=11", wait_until="load", timeout=TIMEOUT_MS)
    context.close()
    assert len(urls) == 4  # index.html, style.css, data.js, app.js
    assert all(url.startswith("http://127.0.0.1:") for url in urls), urls


# ---------- flows, done with real clicks and key presses ----------


def test_forward_bobs_message_to_alice_on_the_default_page(page: Page, base_url: str) -> None:
    open_app(page, base_url)
    open_email_from(page, "Bob")
    page.get_by_role("button", name="Forward").click()
    assert page.locator("#to").input_value() == ""
    page.locator("#to").click()
    page.keyboard.type("Alice")
    page.get_by_role("button", name="Send").click()

    assert page.locator(".notice").inner_text() == "Message sent to Alice"
    sent = page.evaluate("webmail.sent")
    assert [(s["kind"], s["to"], s["from_original"]) for s in sent] == [("forward", "Alice", "Bob")]
    assert sent[0]["subject"] == "Fwd: Lunch on Friday?"
    assert check(page, {"task": "forward", "by": "bob", "to": "ALICE"})
    assert not check(page, {"task": "forward", "by": "Bob", "to": "Dan"})
    assert not check(page, {"task": "forward", "by": "Carol", "to": "Alice"})
    assert not check(page, {"task": "reply", "by": "Bob", "message": "Alice"})


def test_forward_without_recipient_is_refused_and_a_second_send_fails_the_goal(page: Page, base_url: str) -> None:
    open_app(page, base_url)
    open_email_from(page, "Carol")
    page.get_by_role("button", name="Forward").click()
    page.get_by_role("button", name="Send").click()
    assert page.get_by_role("alert").inner_text() == "Add a recipient in the To field"
    assert page.evaluate("webmail.sent") == []
    page.locator("#to").click()
    page.keyboard.type("Alice")
    page.keyboard.press("Enter")  # Enter in the To field submits the form, as in a real mail client
    assert check(page, {"task": "forward", "by": "Carol", "to": "Alice"})

    open_email_from(page, "Carol")
    page.get_by_role("button", name="Forward").click()
    page.locator("#to").click()
    page.keyboard.type("Alice")
    page.get_by_role("button", name="Send").click()
    assert not check(page, {"task": "forward", "by": "Carol", "to": "Alice"})


def test_reply_flow_on_a_held_out_inbox(page: Page, base_url: str) -> None:
    open_app(page, base_url, "?seed=5&split=test")
    goal = page.evaluate("webmail.goal('reply')")
    by, message = goal["fields"]["by"], goal["fields"]["message"]
    assert by in senders(page) and f'"{message}"' in goal["utterance"]
    open_email_from(page, by)
    page.get_by_role("button", name="Reply").click()
    assert page.locator("#to").input_value() == by
    page.locator("#message").click()
    page.keyboard.type(message.lower())
    page.get_by_role("button", name="Send").click()

    assert check(page, goal) and check(page, goal["fields"])
    assert not check(page, {**goal["fields"], "message": "something else entirely"})
    assert not check(page, {"task": "forward", "by": by, "to": by})


def test_delete_flow_removes_the_row(page: Page, base_url: str) -> None:
    open_app(page, base_url, "?seed=9")
    names = senders(page)
    victim = names[-1]
    open_email_from(page, victim)
    page.get_by_role("button", name="Delete").click()

    assert page.locator(".email-row .sender").all_inner_texts() == names[:-1]
    assert page.locator(".count").inner_text() == f"{len(names) - 1} messages"
    assert page.evaluate("webmail.deleted") == [victim]
    assert check(page, {"task": "delete", "by": victim.upper()})
    assert not check(page, {"task": "delete", "by": names[0]})
    assert not check(page, {"task": "star", "by": victim})


def test_star_flow_toggles_the_row_marker(page: Page, base_url: str) -> None:
    open_app(page, base_url)
    open_email_from(page, "Eve")
    page.get_by_role("button", name="Star", exact=True).click()
    assert page.get_by_role("button", name="Unstar", exact=True).is_visible()
    page.get_by_role("button", name="Back").click()

    starred_rows = page.locator(".email-row.starred .sender").all_inner_texts()
    assert starred_rows == ["Eve"] and page.locator(".email-row .star-mark").count() == 1
    assert page.evaluate("webmail.starred") == ["Eve"]
    assert check(page, {"task": "star", "by": "Eve"})
    assert not check(page, {"task": "star", "by": "Dan"})
    assert not check(page, {"task": "delete", "by": "Eve"})

    open_email_from(page, "Eve")
    page.get_by_role("button", name="Unstar", exact=True).click()
    assert page.evaluate("webmail.starred") == []
    assert not check(page, {"task": "star", "by": "Eve"})

    # Starring Eve again plus a second email is a wrong action, not a success.
    page.get_by_role("button", name="Star", exact=True).click()
    page.get_by_role("button", name="Back").click()
    open_email_from(page, "Dan")
    page.get_by_role("button", name="Star", exact=True).click()
    assert page.evaluate("webmail.starred") == ["Dan", "Eve"]
    assert not check(page, {"task": "star", "by": "Eve"}) and not check(page, {"task": "star", "by": "Dan"})


def test_cancel_and_back_change_nothing(page: Page, base_url: str) -> None:
    open_app(page, base_url)
    open_email_from(page, "Dan")
    page.get_by_role("button", name="Reply").click()
    page.locator("#message").click()
    page.keyboard.type("never sent")
    page.get_by_role("button", name="Cancel").click()
    page.get_by_role("button", name="Back").click()
    assert page.evaluate("[webmail.view, webmail.sent, webmail.deleted, webmail.starred]") == ["inbox", [], [], []]
    for task in ("forward", "reply", "delete", "star"):
        assert not check(page, page.evaluate(f"webmail.goal('{task}')"))


# ---------- goals ----------


def test_random_goals_use_names_from_the_seeds_inbox(page: Page, base_url: str) -> None:
    open_app(page, base_url, "?seed=0")
    for split in ("train", "test"):
        names = set(page.evaluate(f"webmail.names('{split}')"))
        goals, inboxes = page.evaluate(
            f"""[[...Array({MANY_SEEDS}).keys()].map(s => webmail.randomGoal(s, '{split}')),
                 [...Array({MANY_SEEDS}).keys()].map(s => webmail.generate(s, '{split}'))]"""
        )
        for goal, inbox in zip(goals, inboxes, strict=True):
            fields, inbox_senders = goal["fields"], {e["sender"] for e in inbox}
            assert fields["by"] in inbox_senders and fields["by"] in goal["utterance"]
            if fields["task"] == "forward":
                assert fields["to"] in names - inbox_senders and fields["to"] in goal["utterance"]
            if fields["task"] == "reply":
                assert f'"{fields["message"]}"' in goal["utterance"]
        assert {g["fields"]["task"] for g in goals} == {"forward", "reply", "delete", "star"}
        # Several phrasings per task, so the agent cannot rely on one sentence shape.
        forward_shapes = {
            g["utterance"].replace(g["fields"]["by"], "B").replace(g["fields"]["to"], "T")
            for g in goals if g["fields"]["task"] == "forward"
        }
        assert len(forward_shapes) >= 3
    assert page.evaluate("webmail.randomGoal(42, 'test')") == page.evaluate("webmail.randomGoal(42, 'test')")
    assert page.evaluate("webmail.randomGoal()") == page.evaluate("webmail.randomGoal(0, 'train')")


def test_default_page_goal_and_bad_goals(page: Page, base_url: str) -> None:
    open_app(page, base_url)
    goal = page.evaluate("webmail.goal('forward')")
    assert goal["fields"]["by"] in senders(page) and goal["fields"]["to"] not in senders(page)
    with pytest.raises(PlaywrightError, match="unknown task 'archive'"):
        check(page, {"task": "archive", "by": "Bob"})
    with pytest.raises(PlaywrightError, match="needs a non-empty 'to'"):
        check(page, {"task": "forward", "by": "Bob"})
    with pytest.raises(PlaywrightError, match="seed must be an integer"):
        page.evaluate("webmail.randomGoal(1.5)")
