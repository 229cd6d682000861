"""The TodoMVC site spec (examples/todomvc/todomvc.json) on real TodoMVC implementations in real Chromium.

Its set-up enters each goal's todos through the app's own UI; its one success predicate judges every goal kind on
every implementation (ids or classes, shadow roots); a fresh context per episode; goals from words. The browser
tests skip when the package is not fetched (``webagent sites fetch examples/todomvc/todomvc.json``).
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from tests.todomvc_solver import NEW_TODO, row, solve
from webagent.core import Click, Goal, Press, Type
from webagent.tasks import AsyncWebEnv, rollout
from webagent.tasks.provision import load_or_skip
from webagent.tasks.site import SiteSpec
from webagent.tasks.site_goals import SiteGoalError

SPEC_PATH = Path(__file__).parents[1] / "examples" / "todomvc" / "todomvc.json"
KINDS = ("add", "complete", "delete", "rename", "clear_completed", "complete_all")
# The implementations the browser tests run on: plain DOM with ids, React, Vue, Backbone, AngularJS and Polymer
# (whose rows live in shadow roots).
PAGES = ("vanillajs", "react", "vue", "backbone", "angularjs", "polymer")
TODOS_JS = "() => {{ {prelude}\nreturn todos(); }}"


@pytest.fixture(scope="module")
def spec() -> SiteSpec:
    return SiteSpec.read(SPEC_PATH)


def _seed_for(spec: SiteSpec, kind: str, pages: int = 1, start: int = 0) -> int:
    """A seed whose episode (on a task of ``pages`` pages: the page is drawn first) has a goal of ``kind``."""
    assert spec.goals is not None
    for seed in range(start, start + 500):
        rng = random.Random(seed)
        rng.choice(range(pages))
        if spec.goals.sample(rng, "train").goal.fields["kind"] == kind:
            return seed
    raise AssertionError(f"no seed draws a {kind} goal")


def _todos(run, env: AsyncWebEnv) -> list[dict]:  # noqa: ANN001
    prelude = "\n".join(env.task.spec.prelude) if isinstance(env.task.spec.prelude, list) else env.task.spec.prelude
    return run(env.page.evaluate(TODOS_JS.format(prelude=prelude)))


# --- the spec and its goals (no browser) ------------------------------------------------------------------------


def test_the_spec_validates_and_has_a_json_schema(spec: SiteSpec) -> None:
    assert spec.source is not None and spec.source.npm == "todomvc@0.1.1"
    assert spec.fresh_context and spec.goals is not None and spec.setup is not None
    assert set(spec.goals.kinds) == set(KINDS)
    for kind in spec.goals.kinds.values():
        assert len(kind.phrasings.train) >= 4 and len(kind.phrasings.test) >= 2
        assert not set(kind.phrasings.train) & set(kind.phrasings.test)
    titles = spec.goals.values["titles"]
    assert len(titles.train) + len(titles.test) >= 30 and not set(titles.train) & set(titles.test)
    assert all(2 <= len(t.split()) <= 4 for t in (*titles.train, *titles.test))
    assert isinstance(spec.pages, dict) and set(PAGES) <= set(spec.pages)
    assert "properties" in SiteSpec.model_json_schema()


def test_goals_repeat_by_seed_and_test_goals_use_unseen_words(spec: SiteSpec) -> None:
    sampler = spec.goals
    assert sampler is not None
    assert sampler.sample(random.Random(7), "train") == sampler.sample(random.Random(7), "train")
    train_titles, train_phrasings = set(sampler.values["titles"].train), set(sampler.phrasings("train"))
    kinds, items = set(), 0
    for seed in range(200):
        drawn = sampler.sample(random.Random(seed), "test")
        kinds.add(drawn.goal.fields["kind"])
        titled = [v for k, v in drawn.goal.fields.items() if k != "kind"] + [i["title"] for i in drawn.items]
        assert not set(titled) & train_titles  # no title training saw, in the goal or on the page
        skeleton = drawn.goal.utterance
        for key, value in drawn.goal.fields.items():
            skeleton = skeleton.replace(value, "{" + key + "}") if key != "kind" else skeleton
        assert skeleton in sampler.kinds[drawn.goal.fields["kind"]].phrasings.test and skeleton not in train_phrasings
        assert 1 <= len(drawn.items) <= 5 and len({i["title"] for i in drawn.items}) == len(drawn.items)
        items += len(drawn.items)
    assert kinds == set(KINDS)
    # the goal's own todo is on the page where the kind needs one, with distractors beside it
    for seed in range(50):
        drawn = sampler.sample(random.Random(seed), "train")
        fields = drawn.goal.fields
        titles = [i["title"] for i in drawn.items]
        if fields["kind"] in ("complete", "delete", "rename"):
            assert fields["title"] in titles and len(titles) >= 2
        if fields["kind"] == "add":
            assert fields["title"] not in titles and titles
        if fields["kind"] == "clear_completed":
            assert any(i["completed"] for i in drawn.items) and not all(i["completed"] for i in drawn.items)
        if fields["kind"] == "complete_all":
            assert not all(i["completed"] for i in drawn.items)


def test_words_parse_back_to_the_goal_in_train_and_test_phrasings(spec: SiteSpec) -> None:
    sampler = spec.goals
    assert sampler is not None
    for split in ("train", "test"):
        seen = set()
        for seed in range(300):
            drawn = sampler.sample(random.Random(seed), split)
            seen.add(drawn.goal.utterance)
            kind, fields = sampler.parse(drawn.goal.utterance)
            assert {"kind": kind, **fields} == drawn.goal.fields, drawn.goal.utterance
        assert len(seen) > 50
    # words as people type them: other quotes, no quotes, other case, a full stop
    assert sampler.parse("Delete 'buy milk'") == ("delete", {"title": "buy milk"})
    assert sampler.parse("delete \u201cbuy milk\u201d.") == ("delete", {"title": "buy milk"})
    assert sampler.parse("Remove feed the cat from the list") == ("delete", {"title": "feed the cat"})
    assert sampler.parse('rename "call mom" to "call dad"') == ("rename", {"title": "call mom", "new_title": "call dad"})
    assert sampler.parse("Check off all the todos") == ("complete_all", {})
    assert sampler.parse("Get rid of the completed ones") == ("clear_completed", {})
    assert sampler.parse("Order a pizza for dinner") is None


# --- on real implementations ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def loaded() -> SiteSpec:
    return load_or_skip(SPEC_PATH)


@pytest.fixture
def env_on(run, browser, loaded):  # noqa: ANN001
    made: list[AsyncWebEnv] = []

    def make(page_name: str, **kwargs) -> AsyncWebEnv:  # noqa: ANN003
        made.append(run(AsyncWebEnv.create(f"site:{SPEC_PATH}#{page_name}", browser=browser, **kwargs)))
        return made[-1]

    yield make
    for env in made:
        run(env.close())


@pytest.mark.parametrize("page_name", ["vanillajs", "react", "polymer"])
def test_set_up_enters_the_todos_and_the_predicate_judges_every_kind(run, env_on, loaded, page_name: str) -> None:
    env = env_on(page_name)
    for kind in KINDS:
        seed = _seed_for(loaded, kind)
        obs, info = run(env.reset(seed))
        assert obs.goal.fields["kind"] == kind and info["goal"] == obs.goal
        # the set-up's todos are on the page (and nothing else: the context was fresh)
        shown = _todos(run, env)
        assert sorted((t["title"], t["completed"]) for t in shown) == sorted(
            (i["title"], i["completed"]) for i in env.task.items), kind
        assert run(env.task.outcome()) is None  # nothing done yet: not a success
        run(solve(env.page.raw, obs.goal))
        outcome = run(env.task.outcome())
        assert outcome is not None and outcome.reward == 1.0, (page_name, kind, outcome, _todos(run, env))


@pytest.mark.parametrize("page_name", ["vue", "backbone", "angularjs"])
def test_the_predicate_says_no_to_the_wrong_todo(run, env_on, loaded, page_name: str) -> None:
    env = env_on(page_name)
    for kind in ("complete", "delete"):
        obs, _ = run(env.reset(_seed_for(loaded, kind)))
        other = next(i["title"] for i in env.task.items if i["title"] != obs.goal.fields["title"])
        run(solve(env.page.raw, Goal(fields={**obs.goal.fields, "title": other})))  # right action, wrong todo
        assert run(env.task.outcome()) is None, (kind, _todos(run, env))
        run(solve(env.page.raw, obs.goal))  # then the right one too: the goal was that one todo only
        assert run(env.task.outcome()) is None, (kind, _todos(run, env))


def test_each_episode_starts_from_a_fresh_context(run, env_on, loaded) -> None:
    env = env_on("vanillajs")
    run(env.reset(_seed_for(loaded, "complete")))
    new = env.page.raw.locator(NEW_TODO).first
    run(new.fill("left over from last time"))
    run(new.press("Enter"))
    assert run(row(env.page.raw, "left over from last time").count()) == 1
    assert run(env.page.evaluate("() => Object.keys(localStorage).length")) > 0  # the app saved it
    run(env.reset(_seed_for(loaded, "add")))
    titles = [t["title"] for t in _todos(run, env)]
    assert "left over from last time" not in titles
    assert sorted(titles) == sorted(i["title"] for i in env.task.items)


def test_a_link_off_the_app_fails_the_episode_and_the_next_one_runs(run, env_on, loaded) -> None:
    env = env_on("vanillajs", max_steps=4)

    class LeaveThenStay:  # clicks an author's link (another site) in the first episode, completes the todo after
        episodes = 0

        def start(self, goal: Goal, rng: np.random.Generator):  # noqa: ANN201
            LeaveThenStay.episodes += 1
            return self

        def act(self, obs):  # noqa: ANN001, ANN201
            if LeaveThenStay.episodes == 1:
                return Click(ref=next(e for e in obs.elements if e.tag == "a" and e.left >= 0
                                      and e.text not in ("All", "Active", "Completed")).ref)
            title = obs.goal.fields["title"]
            label = next(e for e in obs.elements if e.tag == "label" and e.text == title)
            return Click(ref=next(e for e in obs.elements if "toggle" in e.classes and e.parent == label.parent).ref)

    seed = _seed_for(loaded, "complete")
    first = run(rollout(env, LeaveThenStay(), seed=seed))
    assert first.reward == -1.0 and first.reason.startswith("left the site"), first.reason
    second = run(rollout(env, LeaveThenStay(), seed=_seed_for(loaded, "complete", start=seed + 1)))
    assert second.reward == 1.0, second.reason


@pytest.mark.parametrize("page_name", ["vue", "mithril"])
def test_an_app_that_renders_on_a_later_tick_is_observed_after_it_has(run, env_on, loaded, page_name: str) -> None:
    """vue and mithril draw what Enter did on a later tick: the step after the Press observes the new todo, and
    the episode ends as a success there."""
    env = env_on(page_name)
    obs, _ = run(env.reset(_seed_for(loaded, "add")))
    title = obs.goal.fields["title"]
    field = next(e for e in obs.elements if e.tag == "input_text" and "new-todo" in (e.id, *e.classes))
    obs, reward, terminated, _, _ = run(env.step(Type(ref=field.ref, text=title)))
    assert not terminated
    obs, reward, terminated, _, _ = run(env.step(Press(ref=field.ref, key="Enter")))
    assert terminated and reward == 1.0
    assert title in [e.text for e in obs.elements], [e.text for e in obs.elements if e.text]


@pytest.mark.parametrize("page_name", ["vue", "mithril"])
def test_the_first_observation_shows_the_page_the_set_up_left(run, env_on, loaded, page_name: str) -> None:
    """The set-up types each todo into the new-todo field and presses Enter; an app that clears the field a frame
    later must not show the agent the last title still in it."""
    env = env_on(page_name)
    for kind in ("complete", "clear_completed"):
        obs, _ = run(env.reset(_seed_for(loaded, kind)))
        field = next(e for e in obs.elements if e.tag == "input_text" and "new-todo" in (e.id, *e.classes))
        assert field.value == "", (kind, field.value)
        titles = [e.text for e in obs.elements if e.tag == "label"]
        assert [i["title"] for i in env.task.items if i["title"] not in titles] == []


def test_a_goal_in_words_gets_its_fields_and_its_set_up(run, env_on, loaded) -> None:
    env = env_on("react", goal=Goal(utterance="Tick off 'water the plants' please"))
    with pytest.raises(SiteGoalError, match="none of its goals"):
        run(env.reset(None))
    env = env_on("react", goal=Goal(utterance="Set 'water the plants' to done"))  # a test phrasing
    obs, _ = run(env.reset(None))
    assert obs.goal.fields == {"kind": "complete", "title": "water the plants"}
    assert "water the plants" in [t["title"] for t in _todos(run, env)]
    again, _ = run(env.reset(None))  # the same words, the same page: the same distractors
    assert [t["title"] for t in _todos(run, env)] == [i["title"] for i in env.task.items]
    run(solve(env.page.raw, again.goal))
    assert run(env.task.outcome()).reward == 1.0


def test_a_task_over_several_pages_draws_one_per_episode(run, env_on, loaded) -> None:
    env = env_on("vanillajs,react")
    drawn = set()
    for seed in range(6):
        run(env.reset(seed))
        drawn.add(env.task.page_name)
        assert env.page.url.endswith(f"/examples/{env.task.page_name}/index.html") or \
            f"/examples/{env.task.page_name}/index.html#" in env.page.url
    assert drawn == {"vanillajs", "react"}


def test_recorder_opens_a_todomvc_page(run, browser, loaded) -> None:
    from webagent.demos.recorder import Recorder

    recorder = run(Recorder.open(f"site:{SPEC_PATH}#vanillajs", browser=browser, headless=True))
    try:
        goal = run(recorder.start(_seed_for(loaded, "complete")))
        assert goal.fields["kind"] == "complete"
        assert goal.fields["title"] in [t["title"] for t in run(recorder.page.evaluate(TODOS_JS.format(
            prelude="\n".join(loaded.prelude))))]
    finally:
        run(recorder.close())
