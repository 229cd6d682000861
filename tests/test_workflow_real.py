"""Induction on real human demos, executed greedily on fresh seeds of the real MiniWoB page (real Chromium)."""

from __future__ import annotations

import asyncio
import os
from pathlib import Path

import numpy as np
import pytest

from webagent.demos.miniwob_import import import_miniwob_file
from webagent.tasks.env import AsyncWebEnv, rollout
from webagent.workflows.induction import induce_lattice
from webagent.workflows.policy import WorkflowPolicy
from webagent.workflows.render import render_workflows

SHARED = Path(os.environ.get("WEBAGENT_SHARED", Path(__file__).parents[1].parent / "shared"))
DEMOS = SHARED / "demos" / "miniwob" / "2017-10-16_second-turk"

pytestmark = [pytest.mark.browser, pytest.mark.skipif(not DEMOS.is_dir(), reason=f"no demos at {DEMOS}")]


def first_successful_demos(task: str, n: int) -> list:
    demos = []
    for path in sorted((DEMOS / task).glob("*.json*")):
        demo = import_miniwob_file(path)
        if demo.reward is not None and demo.reward >= 1:
            demos.append(demo)
        if len(demos) == n:
            break
    return demos


async def greedy_rewards(task: str, policy: WorkflowPolicy, seeds: list[int], max_steps: int) -> list[float]:
    env = await AsyncWebEnv.create(f"miniwob:{task}", max_steps=max_steps)
    try:
        rng = np.random.default_rng(0)
        return [(await rollout(env, policy.greedy(), seed=s, split="test", rng=rng)).reward for s in seeds]
    finally:
        await env.close()


@pytest.mark.parametrize(("task", "max_steps"), [("login-user", 10), ("click-checkboxes", 7), ("enter-time", 10),
                                                   ("enter-date", 10)])
def test_induced_workflow_succeeds_greedily_on_fresh_seeds(task: str, max_steps: int) -> None:
    policy = WorkflowPolicy([induce_lattice(d) for d in first_successful_demos(task, 10)])
    rewards = asyncio.run(greedy_rewards(task, policy, [424242, 424243, 424244], max_steps))
    assert sum(r > 0 for r in rewards) >= 2, rewards  # untrained: the induced steps already generalise
    if task == "login-user":
        assert 'Type(Tag("input_text"),Field("username"))' in render_workflows(policy)
    if task == "enter-time":  # the demos' "22:38" is the goal's "10:38PM": typed from the goal, not as a literal
        assert 'Type(Tag("input_time"),Field(' in render_workflows(policy)
    if task == "enter-date":  # likewise "2019-02-08" is the goal's "02/08/2019"
        assert 'Type(Tag("input_date"),Field(' in render_workflows(policy)
        assert 'Lit("' not in render_workflows(policy)


def test_explore_updates_pi_w_and_fills_the_buffer() -> None:
    from webagent.tasks.pool import EnvPool
    from webagent.workflows.buffer import ReplayBuffer
    from webagent.workflows.explore import explore

    policy = WorkflowPolicy([induce_lattice(d) for d in first_successful_demos("enter-text", 3)])
    before = [v.copy() for lat in policy.logits for v in lat]

    async def run() -> tuple:
        pool = await EnvPool.create("miniwob:enter-text", n_pages=2)
        try:
            buffer = ReplayBuffer()
            return await explore(pool, policy, 16, buffer, seed=0, buffer_target=1), buffer
        finally:
            await pool.close()

    stats, buffer = asyncio.run(run())
    assert stats.episodes == 16 and len(stats.rewards) == 16
    assert len(buffer) == stats.successes and all(e.success for g in buffer.groups.values() for e in g)
    assert any(not np.allclose(a, b) for a, b in zip(before, (v for lat in policy.logits for v in lat)))
    assert stats.time.observe > 0 and stats.time.act > 0 and stats.time.policy > 0


def test_social_media_demo_induces_the_same_tweet_step() -> None:
    """The right "more" button is neither near the username nor in its row or column; InGroup (the tweet) is the
    relation that picks it, and induction makes it the demo's best first step."""
    from webagent.workflows.render import best_workflow

    demo = first_successful_demos("social-media", 1)[0]
    assert "Mute" in (demo.goal.utterance or "")
    best = best_workflow(WorkflowPolicy([induce_lattice(demo)]), 0)
    assert best == ['Click(And(InGroup(Text(Field("user"))),Class("more")))', 'Click(Like(Field("button")))']


def test_icon_buttons_are_named_by_the_goal_field() -> None:
    """A tweet's Like / Reply / Retweet buttons are text-less spans named by their class. The step that names the
    class by the goal's button field beats the demo's literal class (which fits only goals for the same button),
    so pi_w's first try on a new goal is right."""
    from webagent.workflows.render import best_workflow

    demos = [d for d in first_successful_demos("social-media", 10) if d.goal.fields.get("button") == "Like"]
    assert demos
    best = best_workflow(WorkflowPolicy([induce_lattice(demos[0])]), 0)
    assert best == ['Click(And(InGroup(Text(Field("user"))),Class(Field("button"))))']


def test_choosing_from_a_select_is_typing_a_goal_value_into_it() -> None:
    """A recording shows only the click that opened a <select>'s native list, never the option chosen in it. The
    click becomes a Type of a goal value into the select, which picks the option by its label on a live page."""
    from webagent.workflows.render import best_workflow

    demos = first_successful_demos("choose-list", 3)
    policy = WorkflowPolicy([induce_lattice(d) for d in demos])
    first = best_workflow(policy, 0)[0]
    assert first.startswith('Type(Tag("select"),Field('), first
    rewards = asyncio.run(greedy_rewards("choose-list", policy, list(range(424242, 424252)), 4))
    assert all(r > 0 for r in rewards), rewards  # a wrong or unchanged option fails (reward -1)


def _until_edges(demo) -> list[tuple[int, str]]:
    lattice = induce_lattice(demo)
    return [(i, str(e)) for i, out in enumerate(lattice.edges) for e in out if e.kind == "until"]


def test_prev_clicks_until_the_goals_month_become_one_until_step() -> None:
    """choose-date-nodelay's demos click Prev until the picker shows the goal's month: that run is a step repeated
    until the page shows Field("month"), past the run; a demo of a December goal (no Prev) has none, and the click
    that opened the picker (no month shown before it) is no such step."""
    demos = first_successful_demos("choose-date-nodelay", 10)
    by_month = {demo.goal.fields["month"]: demo for demo in demos}
    september = by_month["9"]
    until = _until_edges(september)
    assert until and all(text.endswith('until Shows(Field("month"))') for _, text in until)
    first = min(i for i, _ in until)
    lattice = induce_lattice(september)
    runs_to = {e.target for e in lattice.edges[first] if e.kind == "until"}
    clicked = [s.observation.by_ref[s.action.ref].text for s in september.steps if hasattr(s.action, "ref")]
    assert clicked[first:first + 3] == ["Prev"] * 3 and clicked[first + 3] != "Prev"  # December -> September
    assert runs_to == {first + 3}
    assert all(i >= 1 for i, _ in until)  # not the click that opened the picker (step 0)


def test_an_until_step_clicks_prev_as_often_as_each_goal_needs() -> None:
    """The September demo's lattice, greedy, on fresh goals of other months: the until step clicks Prev as often as
    the goal's month needs (none for December), where the demo's own count of Prev clicks fits one month only."""
    demos = first_successful_demos("choose-date-nodelay", 10)
    september = next(d for d in demos if d.goal.fields["month"] == "9")
    policy = WorkflowPolicy([induce_lattice(september)])

    async def run() -> list[tuple[str, int, float]]:
        env = await AsyncWebEnv.create("miniwob:choose-date-nodelay", max_steps=20)
        try:
            out = []
            for seed in range(40):
                episode = await rollout(env, policy.greedy(), seed=seed, split="test", rng=np.random.default_rng(0))
                prevs = sum(1 for s in episode.steps
                            if "prev" in (s.observation.by_ref[s.action.ref].text.lower()
                                          if getattr(s.action, "ref", None) in s.observation.by_ref else ""))
                out.append((episode.goal.fields["month"], prevs, episode.reward))
            return out
        finally:
            await env.close()

    results = asyncio.run(run())
    months = {month for month, _, _ in results}
    assert len(months) >= 4, results  # the seeds ask for several months
    assert all(prevs == 12 - int(month) for month, prevs, _ in results), results
    assert sum(reward > 0 for _, _, reward in results) >= 0.9 * len(results), results


def _each_edges(demo) -> list[tuple[int, int, str]]:
    lattice = induce_lattice(demo)
    return [(i, e.target, str(e)) for i, out in enumerate(lattice.edges) for e in out if e.kind == "each"]


def test_clicking_every_shade_of_the_goals_colour_becomes_one_step_for_each() -> None:
    """click-shades' demos click every shade of the goal's colour, then Submit: that run is one step taken on each
    element Shade(Field("target")) selects, ending where Submit is clicked. click-button-sequence's demos click the
    two buttons the goal names in its order, and a step for each would lose the order: none there."""
    for demo in first_successful_demos("click-shades", 10):
        each = _each_edges(demo)
        clicks = [s.action for s in demo.steps if hasattr(s.action, "ref")]
        submit = next(i for i, s in enumerate(demo.steps) if getattr(s.action, "ref", None) == clicks[-1].ref)
        assert (0, submit, 'Click(Shade(Field("target"))) for each') in each, (demo.goal, each)
    assert not any(_each_edges(demo) for demo in first_successful_demos("click-button-sequence", 10))


def test_a_step_for_each_clicks_every_shade_once_whatever_their_number() -> None:
    """One demo's lattice, greedy, on fresh goals: the step for each clicks every shade of the goal's colour once
    (twice would unselect one), however many there are, and Submit follows; the demo's own count fits few goals."""
    demo = first_successful_demos("click-shades", 1)[0]
    policy = WorkflowPolicy([induce_lattice(demo)])

    async def run() -> list[tuple[int, float]]:
        env = await AsyncWebEnv.create("miniwob:click-shades", max_steps=20)
        try:
            out = []
            for seed in range(20):
                episode = await rollout(env, policy.greedy(), seed=seed, split="test", rng=np.random.default_rng(0))
                out.append((len(episode.steps), episode.reward))
            return out
        finally:
            await env.close()

    results = asyncio.run(run())
    assert len({steps for steps, _ in results}) >= 2, results  # the goals need different numbers of clicks
    assert all(reward > 0 for _, reward in results), results
