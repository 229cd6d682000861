"""Episodes per second: our env (1 and N pages of one browser) vs the official `miniwob` gymnasium env.

Both run the same scripted solvers (tests/solvers.py) on the same tasks and seeds; the official env's
observations are converted to our Observation so the very same decision functions choose the actions, which
are then sent as the official CLICK_ELEMENT / FOCUS_ELEMENT_AND_TYPE_TEXT actions (no screenshots on either side).

    python benchmarks/env_throughput.py [--episodes 40] [--pages 1 4 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.solvers import SOLVERS  # noqa: E402
from webagent.browser import Browser  # noqa: E402
from webagent.core import Click, DOMElement, Goal, Observation, Terminate, Type  # noqa: E402
from webagent.tasks import EnvPool  # noqa: E402

TASKS = ("click-button", "login-user", "click-checkboxes")
RESULTS = ROOT / "benchmarks" / "results"
COMMAND = "python benchmarks/env_throughput.py"


async def ours(task: str, seeds: list[int], n_pages: int, browser: Browser) -> tuple[float, float]:
    """(episodes/s, success rate) for an EnvPool of n_pages on a shared browser."""
    pool = await EnvPool.create(f"miniwob:{task}", n_pages=n_pages, browser=browser)
    try:
        await pool.run(SOLVERS[task], seeds=seeds[:n_pages])  # warm-up: pages loaded, JIT warm
        start = time.perf_counter()
        episodes = await pool.run(SOLVERS[task], seeds=seeds)
        elapsed = time.perf_counter() - start
    finally:
        await pool.close()
    return len(episodes) / elapsed, sum(e.success for e in episodes) / len(episodes)


def _official_observation(raw: dict) -> Observation:
    elements = []
    for e in raw["dom_elements"]:
        tag = e["tag"].lower()
        is_check = tag in ("input_checkbox", "input_radio")
        elements.append(DOMElement(
            ref=e["ref"], parent=e["parent"] or None, tag=tag, text=e["text"],
            value=None if is_check else e["value"], checked=(e["value"] == "True") if is_check else None,
            id=e["id"], classes=tuple(e["classes"].split()), left=float(e["left"][0]), top=float(e["top"][0]),
            width=float(e["width"][0]), height=float(e["height"][0]), focused=bool(e["flags"][0]),
            tampered=bool(e["flags"][1]), is_leaf=bool(e["flags"][3])))
    goal = Goal(utterance=raw["utterance"], fields=dict(raw["fields"]))
    return Observation(goal=goal, elements=tuple(elements))


def official(task: str, seeds: list[int], max_steps: int = 10) -> tuple[float, float]:
    import gymnasium
    import miniwob  # noqa: F401 - registers the envs
    from miniwob.action import ActionTypes

    os.environ.setdefault("MINIWOB_CHROME_BINARY", "/usr/bin/chromium")
    os.environ.setdefault("MINIWOB_CHROMEDRIVER", "/usr/bin/chromedriver")
    env = gymnasium.make(f"miniwob/{task}-v1")
    try:
        def episode(seed: int) -> bool:
            raw, _ = env.reset(seed=seed, options={"record_screenshots": False})
            obs = _official_observation(raw)
            actor = SOLVERS[task].start(obs.goal, None)  # type: ignore[arg-type]
            for _ in range(max_steps):
                action = actor.act(obs)
                if isinstance(action, Terminate):
                    return False
                if isinstance(action, Click):
                    act = env.unwrapped.create_action(ActionTypes.CLICK_ELEMENT, ref=action.ref)
                else:
                    assert isinstance(action, Type)
                    act = env.unwrapped.create_action(ActionTypes.FOCUS_ELEMENT_AND_TYPE_TEXT, ref=action.ref,
                                                      text=action.text)
                raw, reward, terminated, truncated, info = env.step(act)
                if terminated:
                    return info["raw_reward"] > 0
                obs = _official_observation(raw)
            return False

        episode(seeds[0])  # warm-up
        start = time.perf_counter()
        wins = [episode(s) for s in seeds]
        elapsed = time.perf_counter() - start
    finally:
        env.close()
    return len(seeds) / elapsed, sum(wins) / len(wins)


def machine_info() -> dict:
    import playwright

    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "playwright": getattr(playwright, "__version__", "?")}


async def run_ours(tasks: tuple[str, ...], seeds: list[int], pages: list[int]) -> tuple[dict, str]:
    browser = await Browser.launch()
    try:
        results = {t: {n: await ours(t, seeds, n, browser) for n in pages} for t in tasks}
        return results, browser.version
    finally:
        await browser.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--pages", type=int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    args = parser.parse_args()
    seeds = list(range(1000, 1000 + args.episodes))

    ours_results, chromium = asyncio.run(run_ours(tuple(args.tasks), seeds, args.pages))
    rows = []
    for task in args.tasks:
        base_eps, base_success = official(task, seeds)
        row = {"task": task, "official_eps": base_eps, "official_success": base_success}
        for n in args.pages:
            eps, success = ours_results[task][n]
            row[f"ours_{n}p_eps"], row[f"ours_{n}p_success"], row[f"ratio_{n}p"] = eps, success, eps / base_eps
        rows.append(row)

    header = ["task", "official ep/s"] + [f"ours {n}p ep/s (x)" for n in args.pages] + ["success off/ours"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r["task"], f"{r['official_eps']:.1f}"]
        cells += [f"{r[f'ours_{n}p_eps']:.1f} ({r[f'ratio_{n}p']:.1f}x)" for n in args.pages]
        cells.append(f"{r['official_success']:.2f} / {min(r[f'ours_{n}p_success'] for n in args.pages):.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)

    info = {**machine_info(), "chromium": chromium, "episodes_per_config": args.episodes}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "env_throughput.json").write_text(json.dumps(
        {"machine": info, "command": COMMAND, "rows": rows}, indent=2) + "\n")
    (RESULTS / "env_throughput.md").write_text(
        "# Env throughput: ours (Playwright, N pages of one browser) vs official miniwob (Selenium)\n\n"
        f"Same scripted solvers and seeds, no screenshots, {args.episodes} episodes per cell after a warm-up.\n\n"
        f"{table}\n\nMachine: `{json.dumps(info)}`\n\nReproduce: `{COMMAND}`\n")


if __name__ == "__main__":
    main()
