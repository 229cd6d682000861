"""One TodoMVC policy on every implementation in the npm package: does it transfer to apps it never saw?

For each implementation the spec lists (``examples/todomvc/todomvc.json``; the ones that do not load offline are
listed there with the reason), test-split goals (phrasings and titles training never used) are spread evenly over
the goal kinds, and each episode starts from a fresh browser context with the todos the goal needs entered through
the UI. Three methods run on the same seeds:

- ``policy``: the exported policy through the torch-free runtime (ONNX + Playwright, ``AsyncAgent.run``) with only the
  goal's words. It runs as a user's run on a bare URL does: the spec's success predicate is watched, not obeyed,
  and only the policy's own stop head or a limit ends the run. An episode counts as a success when the policy
  stopped by itself and the predicate holds on the page where it stopped. Stops are ``exact`` (on the first page
  where the predicate held), ``late`` (after more actions, the task still done), ``undone`` (a later action undid
  it), ``early`` (before the task was done) or ``never`` (a limit ended the run); ``done`` is the share where the
  predicate held at some point.
- ``workflow``: pi_w alone (the run's learned workflow scores, greedy), which ends when its workflow does.
- ``macro``: what record-and-replay tools do: the first demo of the goal's kind, replayed by its elements' selectors
  (id, else tag and classes, with the element's text where it has some), the demo's field values in typed text and
  selected texts swapped for the goal's.

    python benchmarks/todomvc_transfer.py --episodes 12 --trained-episodes 30    # resumable: rows already in the
                                                                                  # JSON are kept
"""

from __future__ import annotations

import argparse
import asyncio
import json
import platform
import random
import re
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

from webagent.browser import AsyncBrowser, AsyncBrowserPage
from webagent.core import Click, DoubleClick, Goal, Hover, Observation, Press, Type
from webagent.demos import Demo
from webagent.runtime import AsyncAgent
from webagent.runtime.episode import check_goal
from webagent.runtime.agent import parsed_goal
from webagent.runtime.goals import ParsedGoal
from webagent.runtime.errors import GoalRefusedError
from webagent.tasks import AsyncWebEnv, rollout
from webagent.tasks.provision import load_or_skip
from webagent.tasks.site import SiteTask
from webagent.tasks.site_goals import PLACEHOLDER
from webagent.training.demo_source import select_demos
from webagent.training.evaluate import wilson_interval
from webagent.workflows.induction import induce_lattice
from webagent.workflows.policy import WorkflowPolicy, WorkflowPolicyConfig
try:  # `python benchmarks/X.py` puts benchmarks/ on sys.path; `python -m benchmarks.X` puts the repo root there
    from results_io import write_results_markdown
except ModuleNotFoundError:
    from benchmarks.results_io import write_results_markdown

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SPEC = ROOT / "examples" / "todomvc" / "todomvc.json"
TEST_SEED0 = 2_000_000
METHODS = ("policy", "workflow", "macro")
STOP_KINDS = ("exact", "late", "undone", "early", "never")  # where the policy's runs ended (``run_policy``)


def balanced_seeds(spec: Any, impl: str, n: int) -> list[int]:
    """``n`` test seeds whose goals cycle through the kinds (SiteTask.reset draws the page, then the goal)."""
    kinds = list(spec.goals.kinds)
    wanted = [kinds[i % len(kinds)] for i in range(n)]
    seeds, seed = [], TEST_SEED0
    while wanted:
        rng = random.Random(seed)
        rng.choice([impl])
        kind = spec.goals.sample(rng, "test").goal.fields[spec.goals.kind_field]
        if kind in wanted:
            wanted.remove(kind)
            seeds.append(seed)
        seed += 1
    return seeds


async def fresh_task(browser: AsyncBrowser, spec: Any, impl: str, seed: int, phrasings: str = "test"
                     ) -> tuple[AsyncBrowserPage, SiteTask, Goal]:
    page = await browser.new_page()
    task = SiteTask(spec, page, pages=[impl])
    goal = await task.reset(seed, "test")
    return page, task, (goal if phrasings == "test" else reworded(spec, goal, seed))


def reworded(spec: Any, goal: Goal, seed: int) -> Goal:
    """``goal`` said in one of its kind's training phrasings (drawn by ``seed``): the same test titles and set-up,
    so the implementation transfer is measured apart from the phrasing transfer."""
    kind = spec.goals.kinds[goal.fields[spec.goals.kind_field]]
    template = random.Random(seed).choice(kind.phrasings.train)
    return Goal(utterance=PLACEHOLDER.sub(lambda m: goal.fields[m.group(1)], template), fields=goal.fields)


class Watched:
    """A site task whose success predicate is watched, not obeyed: its outcome never ends a run with success (a
    failure, such as leaving the site, still does), so the run goes on until the policy stops by itself. Notes the
    number of actions taken when the predicate first held (``on_step`` counts them)."""

    def __init__(self, task: SiteTask) -> None:
        self._task, self.actions, self.done_at = task, 0, None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._task, name)

    def on_step(self, _record: Any) -> None:
        self.actions += 1

    async def outcome(self) -> Any:
        outcome = await self._task.outcome()
        if outcome is not None and outcome.reward > 0:
            if self.done_at is None:
                self.done_at = self.actions
            return None
        return outcome


async def run_policy(agent: AsyncAgent, page: AsyncBrowserPage, task: SiteTask, goal: Goal) -> dict[str, Any]:
    words = Goal(utterance=goal.utterance)  # what a user types: no fields
    # The goal check on its own (measured, not applied: this table is about acting): on a bare URL the words are
    # all the runtime has; on the site (`webagent run --site`) the spec's phrasings parse them into fields first.
    refused = _refused(words, agent, None)
    sampler = task.spec.goals
    parsed = sampler.parse(goal.utterance or "") if sampler is not None else None
    refused_on_site = _refused(words, agent, None if parsed is None or sampler is None else parsed_goal(
        task, Goal(utterance=goal.utterance, fields={sampler.kind_field: parsed[0], **parsed[1]})))
    watched = Watched(task)
    result = await agent.run(words, page, task=watched, check_goal=False, learned_stop=True,  # type: ignore[arg-type]
                             on_step=watched.on_step)
    final = await task.outcome()
    done_now = final is not None and final.reward > 0
    stopped = result.stop == "policy_done"
    if watched.done_at is None:
        stop = "early" if stopped else "never"
    elif not stopped:
        stop = "never"
    else:
        stop = "undone" if not done_now else "exact" if watched.done_at == len(result.steps) else "late"
    return {"success": stopped and done_now, "done": watched.done_at is not None, "stop": stop,
            "steps": len(result.steps), "reason": result.reason[:160], "refused": refused,
            "refused_on_site": refused_on_site}


def _refused(words: Goal, agent: AsyncAgent, parsed: ParsedGoal | None) -> bool:
    try:
        check_goal(words, agent.policy, can_parse=parsed is not None, parsed=parsed)
        return False
    except GoalRefusedError:
        return True


async def run_workflow(policy: WorkflowPolicy, browser: AsyncBrowser, spec: Any, impl: str, seed: int
                       ) -> tuple[dict[str, Any], Goal]:
    env = await AsyncWebEnv.create(lambda page: SiteTask(spec, page, pages=[impl]), browser=browser,
                                   max_steps=spec.max_steps)
    try:
        episode = await rollout(env, policy, seed=seed, split="test")
    finally:
        await env.close()
    return {"success": episode.success, "done": episode.success, "steps": len(episode.steps),
            "reason": episode.reason[:160]}, episode.goal


# --- the recorded-macro baseline ----------------------------------------------------------------------------------

def _css(element: Any) -> str:
    if element.id:
        return f"#{element.id}"
    return element.tag.split("_")[0] + "".join(f".{c}" for c in element.classes
                                               if re.fullmatch(r"[A-Za-z_-][\w-]*", c))


def subtree_text(obs: Observation, ref: int) -> str:
    children: dict[int, list[Any]] = defaultdict(list)
    for e in obs.elements:
        if e.parent is not None:
            children[e.parent].append(e)
    texts, todo = [], [ref]
    while todo:
        for child in children.get(todo.pop(), []):
            texts.append(child.text)
            todo.append(child.ref)
    element = obs.element(ref)
    return " ".join([element.text if element is not None else "", *texts])


def selector_of(obs: Observation, ref: int, demo: Demo) -> tuple[str, str, str]:
    """(CSS selector, its text, an anchor) of the demo's target, as a macro recorder writes it: the element's
    id, else its tag and classes with its own text; an element without text (a checkbox, an icon button, a row)
    is anchored in the nearest element, itself or an ancestor, whose content shows one of the demo's field values
    ("the checkbox in the row that says 'buy milk'"), so the macro finds the same row again. The anchor is
    "ANCESTOR_CSS|VALUE" ("|VALUE": the element itself shows it) or ""."""
    element = obs.element(ref)
    assert element is not None
    if element.id:
        return _css(element), "", ""
    if element.text.strip():
        return _css(element), element.text.strip(), ""
    values = [v for v in demo.goal.fields.values() if len(v) > 2]
    at: Any = element
    while at is not None:
        shown = next((v for v in values if v.lower() in subtree_text(obs, at.ref).lower()), None)
        if shown is not None:
            return _css(element), "", f"{'' if at is element else _css(at)}|{shown}"
        at = obs.element(at.parent) if at.parent is not None else None
    return _css(element), "", ""


def substitute(text: str, demo: Demo, goal: Goal) -> str:
    for key, value in demo.goal.fields.items():
        if key in goal.fields and value and value in text:
            text = text.replace(value, goal.fields[key])
    return text


async def run_macro(demo: Demo, page: AsyncBrowserPage, task: SiteTask, goal: Goal) -> dict[str, Any]:
    raw = page.raw
    for i, step in enumerate(demo.steps):
        action = step.action
        css, text, anchor = selector_of(step.observation, action.ref, demo)  # type: ignore[union-attr]
        if anchor:
            scope_css, shown = anchor.split("|", 1)
            scope = raw.locator(scope_css or css).filter(has_text=substitute(shown, demo, goal))
            locator = scope.locator(css) if scope_css else scope
        else:
            locator = raw.locator(css)
        if text:
            wanted = substitute(text, demo, goal)
            locator = locator.filter(has_text=re.compile(rf"^\s*{re.escape(wanted)}\s*$"))
        target = locator.filter(visible=True).first  # what a person could act on; hidden editors are not
        try:
            if isinstance(action, Click):
                await target.click(timeout=2000)
            elif isinstance(action, DoubleClick):
                await target.dblclick(timeout=2000)
            elif isinstance(action, Hover):
                await target.hover(timeout=2000)
            elif isinstance(action, Press):
                await target.press(action.key, timeout=2000)
            elif isinstance(action, Type):
                await target.fill(substitute(action.text, demo, goal), timeout=2000)
        except Exception as error:  # a selector that finds nothing on this implementation: the macro breaks
            return {"success": False, "done": False, "steps": i, "reason": f"step {i + 1} ({css}): "
                    f"{str(error).splitlines()[0][:120]}"}
    await asyncio.sleep(0.1)  # let the app render what the last event did
    outcome = await task.outcome()
    success = outcome is not None and outcome.reward > 0
    return {"success": success, "done": success, "steps": len(demo.steps),
            "reason": outcome.reason if outcome is not None else "the predicate does not hold"}


# --- the table -----------------------------------------------------------------------------------------------------

def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    n, wins = len(rows), sum(r["success"] for r in rows)
    low, high = wilson_interval(wins, n)
    kinds: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in rows:
        kinds[r["kind"]][0] += r["success"]
        kinds[r["kind"]][1] += 1
    return {"episodes": n, "success": wins / n if n else None, "ci95": [low, high],
            "done": sum(r["done"] for r in rows) / n if n else None,
            "stops": dict(Counter(r.get("stop", "") for r in rows if "stop" in r)),
            "goal_check_refused": sum(r.get("refused", False) for r in rows),
            "goal_check_refused_on_site": sum(r.get("refused_on_site", False) for r in rows),
            "per_kind": {k: v[0] / v[1] for k, v in sorted(kinds.items())}}


def markdown(data: dict[str, Any]) -> str:
    trained = set(data["trained"])
    lines = [f"# TodoMVC transfer: one policy, {len(data['pages'])} implementations", "",
             f"Command: `{data['command']}`", f"Machine: {data['machine']}", "",
             "Success on test goals (unseen phrasings and titles); trained implementations marked *. `policy` "
             "counts an episode only when the policy also stopped by itself on the done page.", "",
             "| implementation | " + " | ".join(data["methods"]) + " | policy: task done | policy stops (" + "/".join(STOP_KINDS) + ") |",
             "|---|" + "---|" * (len(data["methods"]) + 2)]
    means: dict[str, list[float]] = defaultdict(list)
    for impl, row in sorted(data["pages"].items()):
        if "error" in row:
            lines.append(f"| {impl} | failed to load: {row['error']} |")
            continue
        cells = []
        for method in data["methods"]:
            s = row.get(method)
            cells.append("" if s is None else f"{s['success']:.2f} ({s['episodes']})")
            if s is not None and impl not in trained:
                means[method].append(s["success"])
        p = row.get("policy") or {}
        stops = p.get("stops", {})
        lines.append(f"| {impl}{'*' if impl in trained else ''} | " + " | ".join(cells)
                     + f" | {p.get('done', 0):.2f} | " + "/".join(str(stops.get(k, 0)) for k in STOP_KINDS) + " |")
    lines += ["", "Mean over the implementations not trained on: "
              + ", ".join(f"{m} {sum(v) / len(v):.3f} ({len(v)} implementations)" for m, v in means.items() if v), ""]
    policy_rows = [row["policy"] for row in data["pages"].values() if "policy" in row]
    if any("goal_check_refused_on_site" in p for p in policy_rows):
        asked = sum(p["episodes"] for p in policy_rows)
        lines += [f"Goal check on the policy's test goals: {sum(p['goal_check_refused'] for p in policy_rows)} of "
                  f"{asked} refused on a bare URL (the words alone), "
                  f"{sum(p['goal_check_refused_on_site'] for p in policy_rows)} on the site (the spec parses the words "
                  "into fields first).", ""]
    for name, reason in sorted(data.get("excluded", {}).items()):
        lines.append(f"- {name}: not run ({reason})")
    return "\n".join(lines) + "\n"


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=ROOT / "policies" / "todomvc.json")
    parser.add_argument("--demos", type=Path, default=ROOT / "examples" / "todomvc" / "demos")
    parser.add_argument("--scores", type=Path, default=None, help="pi_w's learned scores (workflow_scores.json of "
                        "the training run); default: the manifest's")
    parser.add_argument("--trained", default="vanillajs,backbone,react")
    parser.add_argument("--episodes", type=int, default=60, help="per implementation not trained on")
    parser.add_argument("--trained-episodes", type=int, default=200, help="per trained implementation")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--phrasings", choices=("test", "train"), default="test", help="the goals' words: their "
                        "test phrasings, or the same goals in training phrasings (implementation transfer alone; "
                        "policy and macro only)")
    parser.add_argument("--pages", default=None, help="implementations to run (default: all the spec lists)")
    parser.add_argument("--out", type=Path, default=RESULTS / "todomvc_transfer.json")
    parser.add_argument("--merge", type=Path, nargs="*", default=None, help="only merge these result files (runs "
                        "of disjoint --pages, e.g. one per core) into --out and write its table")
    args = parser.parse_args()
    if args.merge:
        merged = json.loads(args.merge[0].read_text())
        for part in args.merge[1:]:
            merged["pages"].update(json.loads(part.read_text())["pages"])
        args.out.write_text(json.dumps(merged, indent=1))
        write_results_markdown(args.out.with_suffix(".md"), markdown(merged))
        print(markdown(merged))
        return
    spec = load_or_skip(SPEC)
    methods = args.methods.split(",")
    trained = args.trained.split(",")
    data: dict[str, Any] = json.loads(args.out.read_text()) if args.out.exists() else {"pages": {}}
    data.update({"command": "python benchmarks/todomvc_transfer.py " + " ".join(__import__("sys").argv[1:]),
                 "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores", "trained": trained,
                 "methods": methods, "excluded": dict(spec.excluded_pages)})
    agent = AsyncAgent.load(args.policy)
    demos = select_demos(args.demos).demos
    workflow = WorkflowPolicy([induce_lattice(d) for d in demos], WorkflowPolicyConfig(greedy=True))
    scores = args.scores or None
    if scores is None and agent.manifest.workflows is not None and agent.manifest.workflows.scores:
        scores_path = Path("/tmp/todomvc_scores.json")
        scores_path.write_text(json.dumps(agent.manifest.workflows.scores))
        scores = scores_path
    if scores is not None and "workflow" in methods:
        workflow.load_scores(scores)
    macros = {}
    for demo in sorted(demos, key=lambda d: d.task or ""):
        macros.setdefault(demo.goal.fields["kind"], demo)  # the first demo of each kind (by implementation name)
    pages = args.pages.split(",") if args.pages else spec.page_names()
    browser = await AsyncBrowser.launch(headless=True)
    try:
        for impl in pages:
            row = data["pages"].setdefault(impl, {})
            n = args.trained_episodes if impl in trained else args.episodes
            seeds = balanced_seeds(spec, impl, n)
            for method in methods:
                if method in row and row[method]["episodes"] >= n:
                    continue
                episodes, started = [], time.perf_counter()
                for seed in seeds:
                    try:
                        if method == "workflow":  # the env resets the page itself and keeps the goal it drew
                            result, goal = await run_workflow(workflow, browser, spec, impl, seed)
                        else:
                            page, task, goal = await fresh_task(browser, spec, impl, seed, args.phrasings)
                            try:
                                result = (await run_policy(agent, page, task, goal) if method == "policy"
                                          else await run_macro(macros[goal.fields["kind"]], page, task, goal))
                            finally:
                                await page.close()
                    except Exception as error:  # the implementation fails to set up: say so, go on
                        row.setdefault("errors", []).append(f"{method} seed {seed}: {str(error)[:200]}")
                        result = {"success": False, "done": False, "steps": 0, "reason": f"error: {error}"[:160]}
                        goal = Goal(utterance="?", fields={"kind": "?"})
                    episodes.append({"seed": seed, "kind": goal.fields.get("kind", "?"), **result})
                row[method] = {**summarise(episodes), "seconds": round(time.perf_counter() - started, 1),
                               "failures": [e for e in episodes if not e["success"]][:12]}
                print(f"{impl:28s} {method:9s} {row[method]['success']:.2f} of {n}  "
                      f"done {row[method]['done']:.2f}  {row[method].get('stops', '')}", flush=True)
                args.out.write_text(json.dumps(data, indent=1))
    finally:
        await browser.close()
    args.out.write_text(json.dumps(data, indent=1))
    write_results_markdown(args.out.with_suffix(".md"), markdown(data))
    print(markdown(data))


if __name__ == "__main__":
    asyncio.run(main())
