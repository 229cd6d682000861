"""Which pages of a site family work here: open each, run the spec's set-up for a few seeded goals, and check that
the success predicate does not already hold before anyone acted (a predicate that is true on the start page
would reward doing nothing). Generic: it knows the spec, not the app."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from webagent.browser import AsyncBrowser
from webagent.core.errors import WebAgentError
from webagent.tasks.env import AsyncWebEnv
from webagent.tasks.site import SITE_PREFIX, PAGES_MARK, SiteSpec


@dataclass
class PageProbe:
    page: str
    ok: bool
    reason: str = ""
    reset_ms: list[float] = field(default_factory=list)


async def probe_pages(spec_path: str, pages: list[str] | None = None, seeds: int = 2,
                      browser: AsyncBrowser | None = None) -> list[PageProbe]:
    """One PageProbe per page (all of the spec's when ``pages`` is None), each tried with seeds 0..seeds-1."""
    spec = SiteSpec.load(spec_path)
    names = spec.page_names(pages)
    own = browser is None
    browser = browser or await AsyncBrowser.launch()
    results = []
    try:
        for name in names:
            results.append(await _probe(browser, f"{SITE_PREFIX}{spec_path}{PAGES_MARK}{name}", name, seeds))
    finally:
        if own:
            await browser.close()
    return results


async def _probe(browser: AsyncBrowser, task: str, name: str, seeds: int) -> PageProbe:
    result = PageProbe(page=name, ok=True)
    try:
        env = await AsyncWebEnv.create(task, browser=browser)
    except WebAgentError as error:
        return PageProbe(page=name, ok=False, reason=f"{type(error).__name__}: {error}")
    try:
        for seed in range(seeds):
            started = time.perf_counter()
            obs, _ = await env.reset(seed)
            result.reset_ms.append((time.perf_counter() - started) * 1e3)
            outcome = await env.task.outcome() if env.task is not None else None
            if outcome is not None:
                return PageProbe(page=name, ok=False, reset_ms=result.reset_ms,
                                 reason=f"seed {seed} ({obs.goal}): over before any action ({outcome.reason})")
    except WebAgentError as error:
        result.ok, result.reason = False, f"{type(error).__name__}: {str(error).splitlines()[0]}"
    finally:
        await env.close()
    return result
