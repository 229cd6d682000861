"""Record demonstrations on TodoMVC implementations, with a script acting as the person.

For each seed, webagent's Recorder opens ``site:examples/todomvc/todomvc.json#IMPL``: a fresh browser context, the
spec's goal for that seed (train phrasings only), and the todos the goal needs, entered by the spec's set-up. The
script then does what a person would with real mouse and keyboard input: click the new-todo field, type, press
Enter; click a row's checkbox; move the mouse onto a row so its destroy button shows, then click it; double-click
a title, type the new one, press Enter; click "Clear completed" or the toggle-all box. The recorder turns that into
Click/Type/Press/DoubleClick/Hover steps with the page observed just before each, and ends the episode when the
spec's success predicate holds (reward +1).

    python examples/todomvc/record_demos.py            # writes examples/todomvc/demos/IMPL/KIND_seedN.json.gz

The package must be provisioned first (``webagent sites fetch examples/todomvc/todomvc.json``, which install.sh
runs). Demos are written with ``save_demo``, which never replaces a file: record into an empty folder.
"""

from __future__ import annotations

import argparse
import asyncio
import re
from collections import Counter
from pathlib import Path

from playwright.async_api import Locator

from webagent.browser import AsyncBrowser, AsyncBrowserPage
from webagent.core import Goal
from webagent.demos import Demo, load_demo_dir, save_demo, summarise
from webagent.demos.recorder import Recorder, RecorderConfig

HERE = Path(__file__).resolve().parent
SPEC = HERE / "todomvc.json"
TASK = "site:examples/todomvc/todomvc.json"
DEMOS_DIR = HERE / "demos"
TRAIN_PAGES = ("vanillajs", "backbone", "react")
PER_KIND = 2  # per implementation: 6 demos of each goal kind in all
KINDS = ("add", "complete", "delete", "rename", "clear_completed", "complete_all")
SEED0 = 1000  # recording seeds (1000 more per implementation); training draws its own from 0 up
NEW_TODO = "#new-todo, .new-todo"
ROWS = "#todo-list li, .todo-list li"


async def centre(locator: Locator) -> tuple[float, float]:
    box = await locator.bounding_box(timeout=5000)
    if box is None:
        raise RuntimeError(f"{locator} is not visible")
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def row(page: AsyncBrowserPage, title: str) -> Locator:
    exact = re.compile(rf"^\s*{re.escape(title)}\s*$")
    return page.raw.locator(ROWS).filter(has=page.raw.locator("label", has_text=exact)).first


async def click(page: AsyncBrowserPage, locator: Locator) -> None:
    await page.raw.mouse.click(*await centre(locator))


async def add(page: AsyncBrowserPage, goal: Goal) -> None:
    await click(page, page.raw.locator(NEW_TODO).first)
    await page.raw.keyboard.type(goal.fields["title"])
    await page.raw.keyboard.press("Enter")


async def complete(page: AsyncBrowserPage, goal: Goal) -> None:
    await click(page, row(page, goal.fields["title"]).locator(".toggle"))


async def delete(page: AsyncBrowserPage, goal: Goal) -> None:
    """Away from the list, then onto the row the way a hand moves: its destroy button shows only on :hover."""
    target = row(page, goal.fields["title"])
    await page.raw.mouse.move(5, 5)
    x, y = await centre(target.locator("label"))
    await page.raw.mouse.move(x, y, steps=8)
    await page.raw.mouse.move(*await centre(target.locator(".destroy")), steps=4)
    await page.raw.mouse.down()
    await page.raw.mouse.up()


async def rename(page: AsyncBrowserPage, goal: Goal) -> None:
    await page.raw.mouse.dblclick(*await centre(row(page, goal.fields["title"]).locator("label")))
    await page.raw.keyboard.press("Control+A")  # the editor holds the old title: replace it
    await page.raw.keyboard.type(goal.fields["new_title"])
    await page.raw.keyboard.press("Enter")


async def clear_completed(page: AsyncBrowserPage, goal: Goal) -> None:
    await click(page, page.raw.locator("#clear-completed, .clear-completed").first)


async def complete_all(page: AsyncBrowserPage, goal: Goal) -> None:
    box = page.raw.locator("#toggle-all, .toggle-all").first
    if await box.bounding_box() is None or not await box.is_visible():  # a styled label stands in for it
        box = page.raw.locator("label[for='toggle-all']").first
    await click(page, box)


PERSONS = {"add": add, "complete": complete, "delete": delete, "rename": rename,
           "clear_completed": clear_completed, "complete_all": complete_all}


async def record(browser: AsyncBrowser, impl: str, seed: int, wanted: Counter[str]) -> Demo | None:
    """The demo of ``seed`` on ``impl`` when its goal kind still needs demos, else None (nothing recorded)."""
    config = RecorderConfig(timeout_s=20)
    async with await Recorder.open(f"{TASK}#{impl}", browser=browser, config=config) as recorder:
        goal = await recorder.start(seed=seed)
        kind = goal.fields["kind"]
        if wanted[kind] <= 0:
            return None
        await PERSONS[kind](recorder.page, goal)
        demo = await recorder.finish()
    wanted[kind] -= 1
    return demo.model_copy(update={"task": f"{TASK}#{impl}"})


async def main(out: Path, pages: tuple[str, ...], per_kind: int) -> None:
    browser = await AsyncBrowser.launch(headless=True)
    try:
        for index, impl in enumerate(pages):
            wanted = Counter({kind: per_kind for kind in KINDS})
            first = seed = SEED0 + 1000 * index
            while sum(wanted.values()) > 0 and seed < first + 50 * per_kind * len(KINDS):
                demo = await record(browser, impl, seed, wanted)
                if demo is not None:
                    kind = demo.goal.fields["kind"]
                    path = save_demo(demo, out / impl / f"{kind}_seed{seed}.json.gz")
                    print(f"{path.relative_to(out)}: {len(demo.steps)} steps, reward {demo.reward:g}: "
                          f"{' '.join(str(s.action) for s in demo.steps)} - {demo.goal.utterance}")
                seed += 1
    finally:
        await browser.close()
    demos, errors = load_demo_dir(out)
    print(f"{len(demos)} demos in {out} ({sum(d.success for d in demos)} successful), {len(errors)} bad files")
    if demos:
        print(summarise(demos[0]))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEMOS_DIR, help="where to write the demos (default: %(default)s)")
    parser.add_argument("--pages", default=",".join(TRAIN_PAGES), help="implementations (default: %(default)s)")
    parser.add_argument("--per-kind", type=int, default=PER_KIND, help="demos per goal kind and implementation")
    args = parser.parse_args()
    asyncio.run(main(args.out, tuple(args.pages.split(",")), args.per_kind))
