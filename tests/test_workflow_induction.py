"""Workflow induction and the lattice's shortcut edges on hand-built demos; pi_w's update rule and persistence."""

from __future__ import annotations

import numpy as np
import pytest

from webagent.core import Click, DOMElement, Episode, EpisodeStep, Goal, Observation, Terminate, Type
from webagent.demos.format import Demo, DemoStep, Provenance, Unresolved
from webagent.workflows.buffer import ReplayBuffer, ReplayBufferError
from webagent.workflows.constraints import ClickStep, Field, Lit, Tag, TypeStep
from webagent.workflows.induction import (
    InductionConfig,
    calendar_date,
    candidate_steps,
    induce_lattice,
    time_of_day,
)
from webagent.workflows.lattice import dom_diff
from webagent.workflows.parse import parse_step
from webagent.workflows.policy import WorkflowPolicy, WorkflowPolicyConfig, WorkflowScoresError, goal_similarity_weights
from webagent.workflows.render import render_workflows
from webagent.workflows.scene import scene_of

GOAL = Goal(utterance='Enter the username "bob" and press login.', fields={"username": "bob"})


def login_page(value: str = "", goal: Goal = GOAL, tampered_button: bool = False) -> Observation:
    return Observation(goal=goal, elements=(
        DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
        DOMElement(ref=2, parent=1, tag="div", left=0, top=0, width=160, height=50, depth=2),
        DOMElement(ref=3, parent=1, tag="label", text="Username", left=5, top=60, width=60, height=16, depth=2),
        DOMElement(ref=4, parent=1, tag="input_text", value=value, left=5, top=78, width=120, height=20, depth=2),
        DOMElement(ref=5, parent=1, tag="button", text="Login", left=5, top=145, width=50, height=20, depth=2,
                   tampered=tampered_button),
    ))


def make_demo(steps: list[tuple[Observation, Click | Type | Unresolved]], final: Observation) -> Demo:
    return Demo(task="miniwob:login-user", goal=GOAL, reward=1.0, final_observation=final,
                steps=tuple(DemoStep(observation=o, action=a) for o, a in steps),
                provenance=Provenance(recorder="hand-built test"))


def test_candidates_contain_the_demonstrated_action_and_prefer_small_sets() -> None:
    obs = login_page()
    ranked = candidate_steps(obs, [Click(ref=5)], InductionConfig())
    assert ranked and all(step.contains(scene_of(obs), Click(ref=5)) for step, _ in ranked)
    sizes = [size for _, size in ranked]
    assert sizes == sorted(sizes) and sizes[0] == 1
    assert ClickStep(Tag("button")) in dict(ranked)
    typed = dict(candidate_steps(obs, [Type(ref=4, text="bob")], InductionConfig()))
    assert TypeStep(Tag("input_text"), Field("username")) in typed


def test_pruning_keeps_the_best_and_sets_init_logits() -> None:
    config = InductionConfig(max_candidates=5)
    demo = make_demo([(login_page(), Click(ref=5))], login_page(tampered_button=True))
    edges = induce_lattice(demo, config).edges[0]
    assert len(edges) == 5
    # Tag("button"), Text("Login"), Like("Login") select only the button; the rest select more.
    assert {str(e.step) for e in edges[:3]} == {'Click(Tag("button"))', 'Click(Text("Login"))', 'Click(Like("Login"))'}
    sizes = [len(e.step.actions(login_page())) for e in edges]
    assert sizes[:3] == [1, 1, 1] and min(sizes[3:]) > 1
    # Authors' initialisation (size_prior 0): 1 for the smallest sets, 0 for the others.
    authors = induce_lattice(demo, InductionConfig(max_candidates=5, size_prior=0.0)).edges[0]
    assert [e.init_logit for e in authors] == [1.0, 1.0, 1.0, 0.0, 0.0]
    # Ours: additionally size_prior * log(1/|z(s)|): a step that picks the demonstrated action 1 time in 3 starts lower.
    prior = config.size_prior
    assert prior > 0 and [e.init_logit for e in edges] == pytest.approx([1.0] * 3 + [-prior * np.log(s) for s in sizes[3:]])


def test_no_op_click_gets_a_skip_edge_and_a_shortcut() -> None:
    # A stray click on the banner div changes nothing; then the username is typed and login clicked.
    demo = make_demo([(login_page(), Click(ref=2)), (login_page(), Type(ref=4, text="bob")),
                      (login_page("bob"), Click(ref=5))], login_page("bob", tampered_button=True))
    lattice = induce_lattice(demo)
    out0 = lattice.edges[0]
    assert any(e.is_skip and e.target == 1 for e in out0)
    shortcut = [e for e in out0 if e.kind == "shortcut" and e.target == 2]  # 0 -> 2 does the typing directly
    assert TypeStep(Tag("input_text"), Field("username")) in [e.step for e in shortcut]
    assert not any(e.is_skip for e in lattice.edges[1])  # the typing changed the page: not skippable


def test_last_action_is_never_skipped() -> None:
    # The final submit often leaves the recorded DOM unchanged: that must not make it skippable.
    demo = make_demo([(login_page(), Type(ref=4, text="bob")), (login_page("bob"), Click(ref=5))], login_page("bob"))
    lattice = induce_lattice(demo)
    assert all(e.target <= 1 for e in lattice.edges[0]) and not any(e.is_skip for e in lattice.edges[1])


def test_split_typing_collapses_into_one_type() -> None:
    demo = make_demo([(login_page(), Type(ref=4, text="bo")), (login_page("bo"), Type(ref=4, text="b")),
                      (login_page("bob"), Click(ref=5))], login_page("bob", tampered_button=True))
    lattice = induce_lattice(demo)
    collapsed = [e.step for e in lattice.edges[0] if e.target == 2]
    assert TypeStep(Tag("input_text"), Field("username")) in collapsed  # "bo" + "b" = the field value
    assert all(isinstance(s, TypeStep) and s.texts(GOAL) == ["bob"] for s in collapsed)


def test_unresolved_step_is_skippable() -> None:
    demo = make_demo([(login_page(), Unresolved(reason="hotkey Ctrl+Z")), (login_page(), Type(ref=4, text="bob")),
                      (login_page("bob"), Click(ref=5))], login_page("bob", tampered_button=True))
    out0 = induce_lattice(demo).edges[0]
    assert [(e.kind, e.target) for e in out0 if e.target == 1] == [("skip", 1)]  # no action expresses it
    assert {e.kind for e in out0 if e.target == 2} == {"shortcut"}  # 0 -> 2 types directly


def test_dom_diff_ignores_position_and_focus() -> None:
    a = login_page()
    moved = Observation(goal=GOAL, elements=tuple(e.model_copy(update={"top": e.top + 5, "focused": True})
                                                  for e in a.elements))
    assert dom_diff(a, moved) == []
    assert dom_diff(a, login_page("x")) == [4]
    assert dom_diff(a, login_page(tampered_button=True)) == [5]
    assert dom_diff(a, login_page(tampered_button=True), with_tampered=False) == []


def _episode_on_login_page(policy: WorkflowPolicy, rng: np.random.Generator) -> tuple[float, object]:
    """A tiny deterministic login task on hand-built pages: +1 iff 'bob' is typed and then Login clicked."""
    actor = policy.start(GOAL, rng)
    obs, typed = login_page(), ""
    for _ in range(4):
        action = actor.act(obs)
        if isinstance(action, Terminate):
            return -1.0, actor.trace
        if isinstance(action, Type):
            typed = action.text
            obs = login_page(typed)
        elif isinstance(action, Click) and action.ref == 5:
            return (1.0 if typed == "bob" else -1.0), actor.trace
    return -1.0, actor.trace


def test_reinforce_learns_the_successful_workflow() -> None:
    demo = make_demo([(login_page(), Click(ref=2)), (login_page(), Type(ref=4, text="bob")),
                      (login_page("bob"), Click(ref=5))], login_page("bob", tampered_button=True))
    policy = WorkflowPolicy([induce_lattice(demo)])
    rng = np.random.default_rng(0)
    first = [_episode_on_login_page(policy, rng)[0] for _ in range(50)]  # no learning: the initial rate
    for _ in range(300):
        reward, trace = _episode_on_login_page(policy, rng)
        policy.update(trace, reward)
    last = [_episode_on_login_page(policy, rng)[0] for _ in range(50)]
    assert np.mean(np.array(last) > 0) > max(0.9, np.mean(np.array(first) > 0))
    greedy = [_episode_on_login_page(policy.greedy(), rng)[0] for _ in range(5)]
    assert greedy == [1.0] * 5
    assert "Field(\"username\")" in render_workflows(policy)


def test_update_is_the_gradient_of_the_marginal_likelihood() -> None:
    demo = make_demo([(login_page(), Click(ref=5))], login_page(tampered_button=True))
    policy = WorkflowPolicy([induce_lattice(demo, InductionConfig(max_candidates=2))])
    policy.logits[0][0][:] = 0.0
    actor = policy.start(GOAL, np.random.default_rng(0))
    actor.act(login_page())
    step = actor.trace.steps[0]
    assert step.likelihood.tolist() == [1.0, 1.0]  # both candidates contain Click(5), each of size 1
    step.likelihood[:] = [1.0, 0.0]  # as if only the first contained the action
    policy.update(actor.trace, 1.0)
    assert policy.logits[0][0] == pytest.approx([0.4, -0.4])  # 0.8 * (posterior - pi) * (1 - 0)
    assert policy.baseline[0][0] == pytest.approx(0.1)


def test_scores_round_trip_and_mismatch_is_an_error(tmp_path) -> None:
    demo = make_demo([(login_page(), Click(ref=5))], login_page(tampered_button=True))
    policy = WorkflowPolicy([induce_lattice(demo)])
    policy.logits[0][0][3] = 7.5
    path = policy.save_scores(tmp_path / "scores.json")
    fresh = WorkflowPolicy([induce_lattice(demo)])
    fresh.load_scores(path)
    assert fresh.logits[0][0][3] == 7.5
    other = WorkflowPolicy([induce_lattice(demo, InductionConfig(max_candidates=3))])
    with pytest.raises(WorkflowScoresError):
        other.load_scores(path)


def test_demo_choice_by_goal_keys() -> None:
    goals = [Goal(fields={"a": "1"}), Goal(fields={"a": "1", "b": "2"}), Goal(fields={"a": "3"})]
    assert goal_similarity_weights(Goal(fields={"a": "x"}), goals).tolist() == [0.5, 0.0, 0.5]
    weights = goal_similarity_weights(Goal(fields={"c": "x"}), goals)  # no exact match: 1/(|sym diff|+1)^2
    assert weights == pytest.approx(np.array([1 / 9, 1 / 16, 1 / 9]) / (2 / 9 + 1 / 16))


def test_replay_buffer_groups_caps_and_round_trips(tmp_path) -> None:
    buffer = ReplayBuffer(max_per_group=2)
    step = EpisodeStep(observation=login_page(), action=Click(ref=5))
    for k in range(3):
        assert buffer.add(Episode(task="t", goal=GOAL, steps=(step,), reward=1.0, seed=k))
    assert not buffer.add(Episode(task="t", goal=GOAL, steps=(step,), reward=-1.0))
    buffer.add(Episode(task="t", goal=Goal(utterance="hi"), steps=(step,), reward=1.0))
    assert len(buffer) == 3 and sorted(buffer.groups) == ["", "username"]
    assert [e.seed for e in buffer.groups["username"]] == [1, 2]
    assert len(buffer.sample(10, np.random.default_rng(0), min_group_size=2)) == 10
    assert buffer.sample(1, np.random.default_rng(0), min_group_size=3) == []
    loaded = ReplayBuffer.load(buffer.save(tmp_path / "buffer.json.gz"))
    assert len(loaded) == 3 and loaded.groups["username"][0] == buffer.groups["username"][0]
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ReplayBufferError):
        ReplayBuffer.load(tmp_path / "bad.json")


def test_saving_again_after_evictions_writes_exactly_the_kept_episodes(tmp_path) -> None:
    """Saves reuse each episode's JSON; an evicted episode's JSON goes with it."""
    buffer = ReplayBuffer(max_per_group=2)
    step = EpisodeStep(observation=login_page(), action=Click(ref=5))
    for k in range(6):
        buffer.add(Episode(task="t", goal=GOAL, steps=(step,), reward=1.0, seed=k))  # unreferenced: ids recycle
        loaded = ReplayBuffer.load(buffer.save(tmp_path / "buffer.json.gz"))
        assert [e.seed for e in loaded.groups["username"]] == [max(0, k - 1), k][-min(k + 1, 2):]
        assert list(loaded.groups["username"]) == list(buffer.groups["username"])
        assert len(buffer._json) <= len(buffer)  # what the buffer no longer holds, it no longer encodes


def test_parsed_paper_step_evaluates() -> None:
    step = parse_step('Type(Near(Like("Username")),Field("username"))')
    assert step.actions(login_page()) == [Type(ref=4, text="bob")]


# ---------------------------------------------------------------- fixes found on the real demos


def test_time_of_day_reads_goal_and_input_formats() -> None:
    assert time_of_day("10:38PM") == (22, 38) == time_of_day("22:38") == time_of_day("10:38 pm")
    assert time_of_day("12:05AM") == (0, 5) and time_of_day("12:05PM") == (12, 5)
    assert time_of_day("13:00PM") is None and time_of_day("25:00") is None and time_of_day("hello") is None


def test_calendar_date_reads_goal_and_input_formats() -> None:
    assert calendar_date("02/08/2019") == (2019, 2, 8) == calendar_date("2019-02-08") == calendar_date(" 2/8/2019 ")
    assert calendar_date("13/01/2019") is None and calendar_date("2019-02-32") is None
    assert calendar_date("10:38PM") is None and calendar_date("02/08/19") is None


def test_type_into_a_time_input_reads_the_goal_field() -> None:
    # The importer records the value the time input took ("22:38"); the goal says "10:38PM". The step must type
    # Field("target") (which sets the same time on a fresh goal), not the literal "22:38".
    goal = Goal(utterance="Enter 10:38 PM as the time and press submit.", fields={"target": "10:38PM"})
    page = Observation(goal=goal, elements=(
        DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
        DOMElement(ref=2, parent=1, tag="input_time", left=5, top=60, width=120, height=20, depth=2),
        DOMElement(ref=3, parent=1, tag="button", text="Submit", left=5, top=100, width=50, height=20, depth=2),
    ))
    steps = dict(candidate_steps(page, [Type(ref=2, text="22:38")], InductionConfig()))
    assert TypeStep(Tag("input_time"), Field("target")) in steps
    assert not any(isinstance(s, TypeStep) and isinstance(s.string, Lit) for s in steps)


def _checkbox_page(checked: tuple[bool, bool], goal: Goal, first_text_ref: int) -> Observation:
    """Two labelled checkboxes in a container div; text pseudo-elements get fresh refs per snapshot, as in real ones."""
    elements = [DOMElement(ref=1, tag="body", is_leaf=False, width=160, height=210),
                DOMElement(ref=2, parent=1, tag="div", is_leaf=False, left=0, top=50, width=160, height=60, depth=2)]
    for k, word in enumerate(("lIGSrIb", "kVaC")):
        label, box, top = 10 + 2 * k, 11 + 2 * k, 55 + 25 * k
        elements += [DOMElement(ref=label, parent=2, tag="label", is_leaf=False, left=5, top=top, width=80, height=20, depth=3),
                     DOMElement(ref=box, parent=label, tag="input_checkbox", checked=checked[k], left=5, top=top,
                                width=13, height=13, depth=4),
                     DOMElement(ref=first_text_ref - k, parent=label, tag="t", text=word, left=20, top=top,
                                width=50, height=16, depth=4)]
    elements.append(DOMElement(ref=20, parent=1, tag="button", text="Submit", left=5, top=150, width=50, height=20, depth=2))
    return Observation(goal=goal, elements=tuple(elements))


CHECKBOX_GOAL = Goal(utterance="Select lIGSrIb, kVaC and click Submit.",
                     fields={"target 0": "lIGSrIb", "target 1": "kVaC", "button": "submit"})


def test_dom_diff_matches_renumbered_text_pseudo_elements() -> None:
    a = _checkbox_page((False, False), CHECKBOX_GOAL, first_text_ref=-3)
    assert dom_diff(a, _checkbox_page((False, False), CHECKBOX_GOAL, first_text_ref=-19)) == []
    assert dom_diff(a, _checkbox_page((True, False), CHECKBOX_GOAL, first_text_ref=-19)) == [11]


def test_unresolved_container_clicks_follow_what_the_page_did() -> None:
    # Real recording (click-checkboxes ..._d6): a click on label 0 (flips checkbox 11), a click on the container
    # div (changes nothing), a click on checkbox 13, Submit.
    pages = [_checkbox_page(c, CHECKBOX_GOAL, r) for c, r in
             (((False, False), -3), ((True, False), -19), ((True, False), -31), ((True, True), -43))]
    actions = [Unresolved(reason="click on non-leaf <label>", ref=10), Unresolved(reason="click on non-leaf <div>", ref=2),
               Click(ref=13), Click(ref=20)]
    demo = Demo(task="miniwob:click-checkboxes", goal=CHECKBOX_GOAL, reward=1.0, final_observation=pages[-1],
                steps=tuple(DemoStep(observation=o, action=a) for o, a in zip(pages, actions)),
                provenance=Provenance(recorder="hand-built test"))
    lattice = induce_lattice(demo)
    label_click = [e.step for e in lattice.edges[0] if e.target == 1 and not e.is_skip]
    assert label_click and all(s.contains(scene_of(pages[0]), Click(ref=11)) for s in label_click)
    # The container click did nothing: a skip, not a click on one of its leaves (that would untick a box).
    assert [(e.kind, e.target) for e in lattice.edges[1] if e.target == 2] == [("skip", 2)]
    # A page word that spells a goal value is the goal value: Field("target 0"), never the literal "lIGSrIb".
    steps = {str(s) for s in label_click}
    assert 'Click(Near(Text(Field("target 0"))))' in steps and not any('"lIGSrIb"' in s for s in steps)


def test_exploration_samples_only_steps_that_can_act() -> None:
    # On a page whose button says "Sign in", Click(Text("Login")) selects nothing: the authors' pi_w would end the
    # episode there when it samples it; ours samples among executable steps, and its update stays finite.
    demo = make_demo([(login_page(), Click(ref=5))], login_page(tampered_button=True))
    lattice = induce_lattice(demo)
    renamed = Observation(goal=GOAL, elements=tuple(
        e.model_copy(update={"text": "Sign in"}) if e.ref == 5 else e for e in login_page().elements))
    assert any(e.step is not None and e.step.size(scene_of(renamed)) == 0 for e in lattice.edges[0])
    rng = np.random.default_rng(0)
    for executable_only, expect_terminate in ((True, False), (False, True)):
        policy = WorkflowPolicy([lattice], WorkflowPolicyConfig(executable_only=executable_only))
        actors = [policy.start(GOAL, rng) for _ in range(200)]
        first = [a.act(renamed) for a in actors]
        assert any(isinstance(x, Terminate) for x in first) == expect_terminate
        for actor in actors[:20]:
            policy.update(actor.trace, -1.0)
        assert all(np.isfinite(v).all() for v in policy.logits[0])


def test_demo_choice_follows_the_goals_kind() -> None:
    """Demos of several goal kinds with the same field keys: pi_w walks a demo of the goal's own kind (a closed
    field's value), and falls back to every same-key demo when no demo has that kind."""
    kinds = ["add", "delete", "complete"] * 4
    goals = [Goal(fields={"kind": k, "title": f"title {i}"}) for i, k in enumerate(kinds)]
    weights = goal_similarity_weights(Goal(fields={"kind": "delete", "title": "new"}), goals)
    assert [round(w, 3) for w in weights] == [0.0, 0.25, 0.0] * 4
    unseen = goal_similarity_weights(Goal(fields={"kind": "rename", "title": "new"}), goals)
    assert np.allclose(unseen, 1 / 12)
