"""The episode step limit comes from the demos (the actions they take, with headroom), not from a table of task
names: stray clicks that changed nothing do not count, every action that did does."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from webagent.core.limits import DEFAULT_MAX_STEPS
from webagent.training.demo_source import select_demos
from webagent.training.step_limits import EXTRA_STEPS, HEADROOM, actions_needed, demo_step_limit
from webagent.workflows.induction import induce_lattice

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("WEBAGENT_SHARED", ROOT.parent / "shared")) / "demos" / "miniwob" / "2017-10-16_second-turk"


def test_login_demos_need_their_three_actions() -> None:
    lattices = [induce_lattice(d) for d in select_demos(ROOT / "tests" / "fixtures" / "demos" / "login-user").demos]
    assert {actions_needed(lattice) for lattice in lattices} == {3}  # username, password, Login
    assert demo_step_limit(lattices) == math.ceil(HEADROOM * 3) + EXTRA_STEPS
    assert demo_step_limit([]) == DEFAULT_MAX_STEPS


@pytest.mark.skipif(not SHARED.is_dir(), reason="needs the human demos in ../shared")
def test_a_humans_stray_clicks_do_not_lengthen_the_limit() -> None:
    """social-media's longest human demo clicks around for 16 steps; the actions that did something are few."""
    demos = select_demos(SHARED / "social-media", limit=10, min_reward=1.0).demos
    lattices = [induce_lattice(d) for d in demos]
    longest = max(demos, key=lambda d: len(d.steps))
    assert actions_needed(induce_lattice(longest)) < len(longest.steps) // 2
    assert demo_step_limit(lattices) < max(len(d.steps) for d in demos)


@pytest.mark.skipif(not SHARED.is_dir(), reason="needs the human demos in ../shared")
def test_every_action_that_changes_the_page_counts() -> None:
    """use-spinner's demos click an arrow up to 10 times, each one changing the number."""
    demos = select_demos(SHARED / "use-spinner", limit=10, min_reward=1.0).demos
    assert demo_step_limit([induce_lattice(d) for d in demos]) > max(len(d.steps) for d in demos)


@pytest.mark.skipif(not SHARED.is_dir(), reason="needs the human demos in ../shared")
def test_a_demo_of_a_small_goal_is_scaled_to_the_largest_goal() -> None:
    """One click-checkboxes-soft demo ticks one box; other goals name up to five: the limit must leave room."""
    demo = select_demos(SHARED / "click-checkboxes-soft", limit=1, min_reward=1.0).demos[0]
    lattice = induce_lattice(demo)
    fields = len(demo.goal.fields)
    assert demo_step_limit([lattice], most_fields=3 * fields) == math.ceil(HEADROOM * 3 * actions_needed(lattice)) \
        + EXTRA_STEPS
    assert demo_step_limit([lattice], most_fields=fields) == demo_step_limit([lattice])  # never lowered
