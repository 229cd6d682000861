"""Episodes per second: our env (1 and N pages of one browser) vs the official `miniwob` gymnasium env.

Both run the same scripted solvers (tests/solvers.py) on the same tasks and seeds; the official env's
observations are converted to our Observation so the very same decision functions choose the actions, which
are then sent as the official CLICK_ELEMENT / FOCUS_ELEMENT_AND_TYPE_TEXT actions (no screenshots on either side).

The machine is shared and noisy, so each (task, config) is measured ``--repeats`` times, interleaved (official, then
ours with each page count, then again), and the table gives medians. Next to episodes/s it gives the CPU time
per episode of each side's whole process tree (Python + Playwright driver + Chromium, or Python + chromedriver +
Chrome), which other load on the machine disturbs less than wall-clock rates.

    python benchmarks/env_throughput.py [--episodes 60] [--repeats 3] [--pages 1 4 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.solvers import SOLVERS  # noqa: E402
from webagent.browser import AsyncBrowser  # noqa: E402
from webagent.core import Click, DOMElement, Goal, Observation, Terminate, Type  # noqa: E402
from webagent.tasks import EnvPool  # noqa: E402
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

TASKS = ("click-button", "login-user", "click-checkboxes")
RESULTS = ROOT / "benchmarks" / "results"
COMMAND = "python benchmarks/env_throughput.py"


def tree_cpu_s() -> float:
    """CPU seconds used so far by this process and every live descendant (Linux /proc; 0.0 elsewhere)."""
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    children: dict[int, list[int]] = {}
    stats: dict[int, list[str]] = {}
    try:
        pids = [int(d) for d in os.listdir("/proc") if d.isdigit()]
    except OSError:
        return 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        stats[pid] = fields
        children.setdefault(int(fields[1]), []).append(pid)
    total, todo = 0.0, [os.getpid()]
    while todo:
        pid = todo.pop()
        if pid in stats:
            total += (int(stats[pid][11]) + int(stats[pid][12])) / tick  # utime + stime
        todo += children.get(pid, [])
    return total


class Measured:
    """One batch: episodes/s, CPU milliseconds per episode (whole process tree) and success rate."""

    def __init__(self, episodes: int, seconds: float, cpu_s: float, wins: int) -> None:
        self.eps, self.cpu_ms = episodes / seconds, 1000 * cpu_s / episodes
        self.success = wins / episodes


async def ours_batch(pool: EnvPool, task: str, seeds: list[int]) -> Measured:
    cpu, start = tree_cpu_s(), time.perf_counter()
    episodes = await pool.run(SOLVERS[task], seeds=seeds)
    elapsed, cpu = time.perf_counter() - start, tree_cpu_s() - cpu
    return Measured(len(episodes), elapsed, cpu, sum(e.success for e in episodes))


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


def official_env(task: str, max_steps: int = 10) -> tuple[Callable[[list[int]], Measured], Callable[[], None]]:
    """(run a batch of seeds, close) on one official gymnasium env, kept open across batches like our pool."""
    import gymnasium
    import miniwob  # noqa: F401 - registers the envs
    from miniwob.action import ActionTypes

    os.environ.setdefault("MINIWOB_CHROME_BINARY", "/usr/bin/chromium")
    os.environ.setdefault("MINIWOB_CHROMEDRIVER", "/usr/bin/chromedriver")
    env = gymnasium.make(f"miniwob/{task}-v1")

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

    def batch(seeds: list[int]) -> Measured:
        cpu, start = tree_cpu_s(), time.perf_counter()
        wins = sum(episode(s) for s in seeds)
        return Measured(len(seeds), time.perf_counter() - start, tree_cpu_s() - cpu, wins)

    return batch, env.close


def machine_info() -> dict:
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "playwright": metadata.version("playwright"), "selenium": metadata.version("selenium"),
            "miniwob": metadata.version("miniwob"), "load_average_at_start": list(os.getloadavg())}


def _median(batches: list[Measured], field: str) -> float:
    return statistics.median(getattr(b, field) for b in batches)


async def measure_task(task: str, seeds: list[int], pages: list[int], repeats: int, browser: AsyncBrowser) -> dict:
    """Interleaved batches of the official env and our pools (one per page count), medians over ``repeats``."""
    official_batch, official_close = official_env(task)
    pools = {n: await EnvPool.create(f"miniwob:{task}", n_pages=n, browser=browser) for n in pages}
    batches: dict[str, list[Measured]] = {"official": [], **{f"{n}p": [] for n in pages}}
    try:
        official_batch(seeds[:2])  # warm-up: page loaded, JIT warm
        for n, pool in pools.items():
            await pool.run(SOLVERS[task], seeds=seeds[:n])
        for _ in range(repeats):
            batches["official"].append(official_batch(seeds))
            for n, pool in pools.items():
                batches[f"{n}p"].append(await ours_batch(pool, task, seeds))
    finally:
        official_close()
        for pool in pools.values():
            await pool.close()
    row: dict = {"task": task}
    for name, runs in batches.items():
        key = "official" if name == "official" else f"ours_{name}"
        row[f"{key}_eps"], row[f"{key}_cpu_ms"] = _median(runs, "eps"), _median(runs, "cpu_ms")
        row[f"{key}_success"] = min(b.success for b in runs)
        row[f"{key}_eps_runs"] = [round(b.eps, 2) for b in runs]
    for n in pages:
        row[f"ratio_{n}p"] = row[f"ours_{n}p_eps"] / row["official_eps"]
        row[f"cpu_ratio_{n}p"] = row["official_cpu_ms"] / row[f"ours_{n}p_cpu_ms"]
    return row


async def run_all(tasks: list[str], seeds: list[int], pages: list[int], repeats: int) -> tuple[list[dict], str]:
    browser = await AsyncBrowser.launch()
    try:
        rows = [await measure_task(t, seeds, pages, repeats, browser) for t in tasks]
        return rows, browser.version
    finally:
        await browser.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=60, help="episodes per batch")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved batches per config (median taken)")
    parser.add_argument("--pages", type=int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    args = parser.parse_args()
    seeds = list(range(1000, 1000 + args.episodes))
    info = {**machine_info(), "episodes_per_batch": args.episodes, "repeats": args.repeats}

    rows, info["chromium"] = asyncio.run(run_all(args.tasks, seeds, args.pages, args.repeats))

    header = (["task", "official ep/s"] + [f"ours {n}p ep/s (x)" for n in args.pages]
              + ["CPU ms/ep official / ours " + "/".join(f"{n}p" for n in args.pages), "success off/ours"])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r["task"], f"{r['official_eps']:.1f}"]
        cells += [f"{r[f'ours_{n}p_eps']:.1f} ({r[f'ratio_{n}p']:.1f}x)" for n in args.pages]
        cells.append(f"{r['official_cpu_ms']:.0f} / " + "/".join(f"{r[f'ours_{n}p_cpu_ms']:.0f}" for n in args.pages))
        cells.append(f"{r['official_success']:.2f} / {min(r[f'ours_{n}p_success'] for n in args.pages):.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)

    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "env_throughput.json").write_text(json.dumps(
        {"machine": info, "command": COMMAND, "rows": rows}, indent=2) + "\n")
    write_results_markdown(
        RESULTS / "env_throughput.md",
        "# Env throughput: ours (Playwright, N pages of one browser) vs official miniwob (Selenium)\n\n"
        f"Same scripted solvers and seeds, no screenshots. Each cell is the median of {args.repeats} interleaved "
        f"batches of {args.episodes} episodes after a warm-up; CPU ms/ep is the CPU time of each side's whole "
        "process tree (Python, driver, browser) per episode, which is less sensitive than ep/s to other load "
        "on the shared machine.\n\n"
        f"{table}\n\nMachine: `{json.dumps(info)}`\n\nReproduce: `{COMMAND}`\n")


if __name__ == "__main__":
    main()
