"""Check the TodoMVC spec on every page it lists (or the ones named): for each goal kind, set an episode up,
check that the success predicate does not hold yet, do the goal with direct Playwright calls (the scripted person
in tests/todomvc_solver.py) and check that it holds then.

    .venv/bin/python examples/todomvc/verify_pages.py                 # every page of the spec
    .venv/bin/python examples/todomvc/verify_pages.py vanillajs polymer

Prints one line per page ("ok", or what failed) and exits 1 when any failed.
"""

from __future__ import annotations

import asyncio
import random
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.todomvc_solver import solve  # noqa: E402
from webagent.browser import AsyncBrowser  # noqa: E402
from webagent.tasks import AsyncWebEnv  # noqa: E402
from webagent.tasks.site import SiteSpec  # noqa: E402

SPEC = REPO / "examples" / "todomvc" / "todomvc.json"
# The predicate is read again for this long after the scripted actions: some apps render a frame later.
SETTLE_S = 1.0


def seeds_by_kind(spec: SiteSpec) -> dict[str, int]:
    """A seed for each goal kind, on a task of one page (the task draws its page before its goal)."""
    assert spec.goals is not None
    found: dict[str, int] = {}
    seed = 0
    while len(found) < len(spec.goals.kinds):
        rng = random.Random(seed)
        rng.choice([None])
        found.setdefault(spec.goals.sample(rng, "train").goal.fields["kind"], seed)
        seed += 1
    return found


async def verify_page(browser: AsyncBrowser, spec: SiteSpec, name: str) -> dict[str, str]:
    env = await AsyncWebEnv.create(f"site:{SPEC}#{name}", browser=browser)
    results = {}
    try:
        for kind, seed in seeds_by_kind(spec).items():
            try:
                obs, _ = await env.reset(seed)
                before = await env.task.outcome()
                await solve(env.page.raw, obs.goal)
                deadline, after = time.monotonic() + SETTLE_S, None
                while after is None and time.monotonic() < deadline:
                    after = await env.task.outcome()
                    await asyncio.sleep(0.05)
                ok = before is None and after is not None and after.reward > 0
                results[kind] = "ok" if ok else f"predicate before {before}, after {after}"
            except Exception as error:  # noqa: BLE001 - a report of whatever went wrong, then the next kind
                results[kind] = f"{type(error).__name__}: {str(error).splitlines()[0][:160]}"
    finally:
        await env.close()
    return results


async def main(names: list[str]) -> int:
    spec = SiteSpec.load(SPEC)
    browser = await AsyncBrowser.launch()
    failed = 0
    try:
        for name in names or spec.page_names():
            results = await verify_page(browser, spec, name)
            bad = {kind: why for kind, why in results.items() if why != "ok"}
            failed += bool(bad)
            print(f"{name}: " + ("ok" if not bad else "; ".join(f"{k}: {v}" for k, v in bad.items())), flush=True)
    finally:
        await browser.close()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main(sys.argv[1:])))
