"""Record demonstrations on the example webmail app, with a script acting as the person.

The script serves this folder on 127.0.0.1, opens ``index.html?seed=N&split=train`` under webagent's Recorder,
takes the goal the page draws for the task (``webmail.goal('forward' | 'reply')``), and does what a person would:
real mouse clicks at element centres and real key presses. The recorder turns those into Click/Type steps with
the page observed just before each, and ends the episode when ``webmail.check(goal)`` holds (reward +1).

    python examples/webmail/record_demos.py            # writes examples/webmail/demos/*.json.gz

Each demo's ``task`` is the site task ``site:examples/webmail/task.json`` (run training from the repository root)
and its provenance holds the seed; replay one with ``replay(demo, url=<served or file:// URL>)``.
"""

from __future__ import annotations

import argparse
import asyncio
from collections.abc import Awaitable, Callable
from pathlib import Path

from webagent.browser import AsyncBrowser, AsyncBrowserPage
from webagent.core import Goal
from webagent.demos import Demo, load_demo_dir, save_demo, summarise
from webagent.demos.recorder import Recorder, RecorderConfig
from webagent.tasks.server import StaticServer

HERE = Path(__file__).resolve().parent
DEMOS_DIR = HERE / "demos"
TASK = "site:examples/webmail/task.json"
VIEWPORT = {"width": 400, "height": 600}  # the size the app is laid out for (README)
FORWARD_SEEDS = tuple(range(10))
REPLY_SEEDS = (100, 101, 102)
DELETE_SEEDS = (200, 201)
STAR_SEEDS = (300, 301)


async def click(page: AsyncBrowserPage, selector: str) -> None:
    """A person's click: the mouse goes to the middle of what they see and presses."""
    box = await page.raw.locator(selector).first.bounding_box(timeout=5000)
    if box is None:
        raise RuntimeError(f"{selector} is not visible on {page.url}")
    await page.raw.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


async def type_into(page: AsyncBrowserPage, selector: str, text: str) -> None:
    await click(page, selector)
    await page.raw.keyboard.type(text)


async def forward(page: AsyncBrowserPage, goal: Goal) -> None:
    await click(page, f"li.email-row[data-sender='{goal.fields['by']}']")
    await click(page, "#forward")
    await type_into(page, "#to", goal.fields["to"])
    await click(page, "#send")


async def reply(page: AsyncBrowserPage, goal: Goal) -> None:
    await click(page, f"li.email-row[data-sender='{goal.fields['by']}']")
    await click(page, "#reply")
    await type_into(page, "#message", goal.fields["message"])
    await click(page, "#send")


def open_and_press(button: str) -> Callable[[AsyncBrowserPage, Goal], Awaitable[None]]:
    """A person who opens the email from ``by`` and presses one button (Delete, Star)."""

    async def person(page: AsyncBrowserPage, goal: Goal) -> None:
        await click(page, f"li.email-row[data-sender='{goal.fields['by']}']")
        await click(page, button)

    return person


PERSONS = {"forward": forward, "reply": reply, "delete": open_and_press("#delete"), "star": open_and_press("#star")}


async def record_one(browser: AsyncBrowser, server: StaticServer, task: str, seed: int) -> Demo:
    url = f"{server.base_url}index.html?seed={seed}&split=train"
    drawn = f"webmail.goal('{task}')"  # the page's own draw for this seed: the same on every call
    async with await Recorder.open(url, browser=browser, goal_js=drawn, success=f"webmail.check({drawn})",
                                   config=RecorderConfig(timeout_s=20, viewport=VIEWPORT)) as recorder:
        goal = await recorder.start(seed=seed)
        await PERSONS[task](recorder.page, goal)
        demo = await recorder.finish()
    return demo.model_copy(update={"task": TASK})


async def main(out: Path) -> None:
    server = StaticServer(HERE)
    browser = await AsyncBrowser.launch(headless=True)
    try:
        jobs = ([("forward", s) for s in FORWARD_SEEDS] + [("reply", s) for s in REPLY_SEEDS]
                + [("delete", s) for s in DELETE_SEEDS] + [("star", s) for s in STAR_SEEDS])
        for task, seed in jobs:
            demo = await record_one(browser, server, task, seed)
            path = save_demo(demo, out / f"{task}_seed{seed}.json.gz")
            print(f"{path.relative_to(HERE)}: {len(demo.steps)} steps, reward {demo.reward:g}, {path.stat().st_size} bytes"
                  f" - {demo.goal}")
    finally:
        await browser.close()
        server.close()
    demos, errors = load_demo_dir(out)
    print(f"{len(demos)} demos in {out} ({sum(d.success for d in demos)} successful), {len(errors)} bad files")
    if demos:
        print(summarise(demos[0]))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEMOS_DIR, help="where to write the demos (default: %(default)s)")
    asyncio.run(main(parser.parse_args().out))
