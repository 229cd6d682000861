"""``run_cli``: what ``webagent run`` does, so the command itself stays a thin typer wrapper.

Loads the policy (checks first), opens ``url`` (or a ``site:``/``miniwob:`` task, whose own goal and outcome are
used; or ``url`` under a site spec, whose set-up and success predicate are used), prints each action and the
outcome, and returns the RunResult (exit code: 0 on success)."""

from __future__ import annotations

import asyncio
import os
from pathlib import Path

from rich.console import Console

from webagent.browser import AsyncBrowser
from webagent.core.goal import Goal
from webagent.runtime.agent import Agent, AsyncAgent, RunSetupError
from webagent.runtime.episode import as_goal
from webagent.runtime.episode import check_goal as check_goal_fits
from webagent.core.text import markup_safe
from webagent.runtime.result import RunResult
from webagent.tasks.factory import make_task


def run_cli(
    goal: str | None, policy: str | os.PathLike[str], url: str | None = None, *, task: str | None = None,
    headed: bool = False, trace: Path | None = None, log: Path | None = None, screenshots: Path | None = None,
    max_steps: int | None = None, max_seconds: float | None = None, dry_run: bool = False, allowed_origins: tuple[str, ...] | None = None,
    success: str | None = None, fields: str | None = None, seed: int | None = None, check_goal: bool = True,
    learned_stop: bool | None = None,
    site: str | None = None, console: Console | None = None,
) -> RunResult:
    """``task``: ``site:examples/webmail/task.json`` (the goal's fields come from the site's parse_goal, success
    from its check) or ``miniwob:NAME`` (the task draws the goal for ``seed``; ``goal`` must be None).
    ``site``: a site spec (``SPEC.json`` or ``SPEC.json#PAGE``) for a run on ``url`` (default: the spec's page):
    the goal's fields come from the spec's phrasings, its set-up runs first, its predicate is the success check."""
    console = console or Console()
    if site is not None and (task is not None or success is not None):
        raise RunSetupError("a site spec brings its own task and success check: leave out --task and --success")
    agent = Agent.load(policy)
    if goal is not None:  # an empty or malformed goal, or one the policy refuses: said before a browser starts
        check_goal_fits(as_goal(goal), agent.policy,  # on a site, grounded by the spec's parse (Agent.run)
                        can_parse=fields is not None or task is not None or site is not None,
                        ground=check_goal and site is None)
    console.print(f"policy [bold]{markup_safe(agent.name)}[/bold] ({agent.manifest.goal_kind} goals)", highlight=False)
    options = dict(max_steps=max_steps, max_seconds=max_seconds, dry_run=dry_run, allowed_origins=allowed_origins,
                   success=success, fields=fields, screenshots=screenshots, check_goal=check_goal,
                   learned_stop=learned_stop)
    if site is not None:
        if not goal:
            raise RunSetupError("a run on a site spec needs a goal (what to do there)")
        return agent.run(goal, url=url, site=site, headed=headed, trace=trace, log=log, console=console, **options)
    if task is None:
        if url is None or not goal:
            raise RunSetupError("give a goal and a url (or a task)")
        return agent.run(goal, url=url, headed=headed, trace=trace, log=log, console=console, **options)
    return asyncio.run(_run_task(AsyncAgent(agent.policy), goal, task, seed, headed, trace, log, console, options))


async def _run_task(agent: AsyncAgent, goal: str | None, spec: str, seed: int | None, headed: bool, trace: Path | None,
                    log: Path | None, console: Console, options: dict) -> RunResult:
    browser = await AsyncBrowser.launch(headless=not headed)
    try:
        page = await browser.new_page()
        kwargs = {"goal": Goal(utterance=goal)} if goal and not spec.startswith("miniwob:") else {}
        if goal and spec.startswith("miniwob:"):
            raise RunSetupError("a miniwob: task draws its own goal; leave the goal out and pick a --seed")
        the_task = make_task(spec, page, **kwargs)
        drawn = await the_task.reset(seed)  # opens the page; a site task turns the utterance into fields
        console.print(f"goal: {markup_safe(drawn)}", highlight=False)  # the goal and page are not markup
        return await agent.run(drawn, page, task=the_task, trace=trace, log=log, console=console, **options)
    finally:
        await browser.close()
