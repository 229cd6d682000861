"""A scripted person for TodoMVC goals: direct Playwright calls on the page (fill + Enter, a click on the
toggle, a double-click to edit, hover then the destroy button), written once against the TodoMVC spec's shared
markup (ids in older implementations, classes in newer ones). Used to check the site spec's set-up and success
predicate on real implementations, not by the agent."""

from __future__ import annotations

import re

from playwright.async_api import Page
from playwright.async_api import TimeoutError as PlaywrightTimeoutError

from webagent.core import Goal

NEW_TODO = "#new-todo, .new-todo, input[placeholder*='needs to be done']"
ROW = "#todo-list li, .todo-list li, #todo-list .view, .todo-list .view"
CLEAR_COMPLETED = "#clear-completed, .clear-completed"
TOGGLE_ALL = "#toggle-all, .toggle-all"
TIMEOUT_MS = 5000
EDITOR = "#todo-list .edit, .todo-list .edit"
ALL_CHECKED_JS = "(css) => Array.from(document.querySelectorAll(css)).every((box) => box.checked)"
# A text input other than the new-todo one has the focus (through shadow roots).
EDITOR_FOCUSED_JS = """() => {
  let active = document.activeElement;
  while (active && active.shadowRoot && active.shadowRoot.activeElement) active = active.shadowRoot.activeElement;
  return Boolean(active && active.tagName === 'INPUT' && active.type === 'text' && !active.matches('#new-todo, .new-todo'));
}"""


def row(page: Page, title: str):
    return page.locator(ROW).filter(has=page.get_by_text(re.compile(rf"^\s*{re.escape(title)}\s*$"))).first


async def solve(page: Page, goal: Goal) -> None:
    """Do what ``goal`` asks, the way a person would."""
    fields = goal.fields
    kind = fields["kind"]
    if kind == "add":
        new = page.locator(NEW_TODO).first
        await new.fill(fields["title"], timeout=TIMEOUT_MS)
        await new.press("Enter", timeout=TIMEOUT_MS)
    elif kind == "complete":
        await row(page, fields["title"]).locator(".toggle").click(timeout=TIMEOUT_MS)
    elif kind == "delete":
        target = row(page, fields["title"])
        await target.hover(timeout=TIMEOUT_MS)  # the destroy button shows on hover only
        await target.locator(".destroy").click(timeout=TIMEOUT_MS)
    elif kind == "rename":
        await row(page, fields["title"]).locator("label").dblclick(timeout=TIMEOUT_MS)
        # The editor gets the focus (TodoMVC's spec), whatever it is: an .edit input, a widget's own (dojo's comes
        # a moment later). Type once it has it.
        try:
            await page.wait_for_function(EDITOR_FOCUSED_JS, timeout=1000)
        except PlaywrightTimeoutError:  # an editor that shows without taking the focus (somajs): click into it
            await page.locator(EDITOR).filter(visible=True).first.click(timeout=TIMEOUT_MS)
        await page.keyboard.press("ControlOrMeta+A")
        await page.keyboard.type(fields["new_title"])
        await page.keyboard.press("Enter")
    elif kind == "clear_completed":
        await page.locator(CLEAR_COMPLETED).filter(visible=True).first.click(timeout=TIMEOUT_MS)
    elif kind == "complete_all":
        checkboxes = ", ".join(f"{r} input.toggle, {r} .toggle input" for r in ROW.split(", "))  # dojo wraps it
        toggle_all = page.locator(TOGGLE_ALL).first
        if await toggle_all.is_visible():
            await toggle_all.click(timeout=TIMEOUT_MS)
            try:  # the rows follow when the app has re-rendered (cujo takes a moment)
                await page.wait_for_function(ALL_CHECKED_JS, arg=checkboxes, timeout=1000)
                return
            except PlaywrightTimeoutError:
                pass
        # Where the toggle-all is hidden (restyled through its label), or ignores its own click (angularjs_require:
        # the handler reads the model before the click updates it), one row at a time.
        for toggle in await page.locator(checkboxes).all():
            if not await toggle.is_checked():
                await toggle.click(timeout=TIMEOUT_MS)
    else:
        raise ValueError(f"no script for goal kind {kind!r}")
