"""DOMnet 4: one head over every action kind, a learned stop head, and what stays as it was for older networks.

Encode/decode round trips for each kind, the stop head learning on a tiny synthetic set (and its exported graph
stopping where torch does), the termination measure, the runtime's learned stop, manifests of both versions, and
clear errors for checkpoints of older networks. The shipped DOMnet 3 policies must load and act as before.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from test_domnet_pages import click_checkboxes_page, email_forward_page, email_inbox_page, login_user_page
from webagent.browser import PageSnapshot, StaleRefError
from webagent.core import (
    PRESS_KEYS,
    Click,
    DOMElement,
    DoubleClick,
    Episode,
    EpisodeStep,
    Goal,
    Hover,
    Observation,
    Press,
    Type,
    validate_action,
)
from webagent.core.actions import history_of
from webagent.demos.format import Demo, DemoStep, Provenance
from webagent.export import ExportError, check_parity, export_policy
from webagent.export.onnx_export import onnx_bytes
from webagent.policies.action_coding import (
    ACTION_KINDS,
    LEGACY_ACTION_KINDS,
    STOP,
    TYPE,
    ActionIndex,
    decode_action,
    encode_action,
    kind_of,
    stack_action_indices,
)
from webagent.policies.domnet import DOMNET_VERSION, action_log_probs
from webagent.policies.featurize import DECODE_OUTPUTS, Features, Featurizer
from webagent.policies.manifest import MANIFEST_VERSION, ManifestError, load_manifest, sha256_of
from webagent.policies.neural_policy import CHECKPOINT_FORMAT, NeuralPolicy, PolicyLoadError
from webagent.runtime.episode import MAX_STALE_RETRIES, Act, ActFailed, AskOutcome, Evaluate, LockOrigins, Observe, \
    RunOptions, Screenshot, episode
from webagent.runtime.errors import ModelLoadError
from webagent.runtime.inference import OnnxPolicy
from webagent.training.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from webagent.training.evaluate import TerminationReport, termination_report
from webagent.training.losses import bc_loss, demo_examples, replay_loss

REPO = Path(__file__).parents[1]
SHIPPED = ("miniwob-email-inbox-forward-nl",)  # a DOMnet 3 policy, still shipped (webmail is DOMnet 4 now)


# ------------------------------------------------------------------------------------------------ action kinds


def _one_hot(index: ActionIndex, f: Features, width: int = len(ACTION_KINDS)) -> dict[str, np.ndarray]:
    n, u = f.n_elements, max(f.n_units, 1)
    out = {"element_logp": np.full(n, -np.inf), "type_logp": np.full((n, width), -np.inf),
           "field_logp": np.full((n, u), -np.inf), "span_logp": np.full((n, u, u), -np.inf)}
    out["element_logp"][index.element] = 0.0
    out["type_logp"][index.element, index.kind] = 0.0
    if index.field >= 0:
        out["field_logp"][index.element, index.field] = 0.0
    if index.start >= 0:
        out["span_logp"][index.element, index.start, index.end] = 0.0
    return out


def _every_action(obs: Observation) -> list:
    """Each kind on each target, and typing each goal value (structured) or a few spans (language)."""
    actions: list = []
    for e in obs.leaves():
        actions += [Click(ref=e.ref), DoubleClick(ref=e.ref), Hover(ref=e.ref)]
        actions += [Press(ref=e.ref, key=key) for key in PRESS_KEYS]
        if e.is_typeable:
            words = list(obs.goal.fields.values()) or (obs.goal.utterance or "").rstrip(".").split()[-2:]
            actions += [Type(ref=e.ref, text=word) for word in words]
    return actions


def test_action_kinds_are_one_ordered_tuple() -> None:
    assert ACTION_KINDS[:4] == ("click", "type", "double_click", "hover")
    assert ACTION_KINDS[4:] == tuple(f"press:{key}" for key in PRESS_KEYS)
    assert LEGACY_ACTION_KINDS == ("click", "type") == ACTION_KINDS[:2] and TYPE == 1
    assert DOMNET_VERSION == 10


@pytest.mark.parametrize("make", [login_user_page, email_forward_page], ids=lambda m: m.__name__)
def test_every_kind_round_trips(make) -> None:
    obs = make()
    f = Featurizer().featurize(obs)
    actions = _every_action(obs)
    assert {kind_of(a) for a in actions} == set(ACTION_KINDS)
    rng = np.random.default_rng(0)
    for action in actions:
        index = encode_action(action, f)
        assert ACTION_KINDS[index.kind] == kind_of(action)
        decoded, again = decode_action(_one_hot(index, f), f)
        assert decoded == action and again == index
        assert decode_action(_one_hot(index, f), f, rng)[0] == action  # sampling agrees where all mass is
        validate_action(decoded, obs)
    # typing stays only into typeable elements, and only the goal's text
    button = next(e.ref for e in obs.leaves() if e.tag in ("button", "span"))
    for bad in (Type(ref=button, text="x"), Type(ref=next(e.ref for e in obs.leaves() if e.is_typeable), text="zzz")):
        with pytest.raises(Exception, match="typed text|does not accept"):
            encode_action(bad, f)


def test_a_two_wide_head_decodes_as_click_and_type() -> None:
    """The outputs of a DOMnet 3 graph: type_logp [E, 2]. They decode by column, as they always did."""
    obs = login_user_page()
    f = Featurizer().featurize(obs)
    for action in (Click(ref=11), Type(ref=7, text="ashlea")):
        index = encode_action(action, f)
        for kinds in (None, LEGACY_ACTION_KINDS):
            assert decode_action(_one_hot(index, f, width=2), f, kinds=kinds) == (action, index)
    with pytest.raises(ValueError, match="scores 2 action kinds, 9 named"):
        decode_action(_one_hot(encode_action(Click(ref=11), f), f, width=2), f, kinds=ACTION_KINDS)


def test_log_probs_of_every_kind() -> None:
    """log pi(a) = log pi(element) + log pi(kind | element) (+ the typed text); the kinds of one element sum to 1."""
    torch.manual_seed(0)
    policy = NeuralPolicy()
    obs = email_forward_page()
    f = policy.featurize([obs])[0]
    actions = [a for a in _every_action(obs) if not isinstance(a, Type)]
    indices = [encode_action(a, f) for a in actions]
    out = policy.forward([f] * len(actions))
    targets = {k: torch.as_tensor(v) for k, v in stack_action_indices(indices, [f] * len(actions)).items()}
    got = action_log_probs(out, targets, torch.zeros(len(actions), dtype=torch.bool))
    want = torch.stack([out.element_logp[i, x.element] + out.type_logp[i, x.element, x.kind]
                        for i, x in enumerate(indices)])
    torch.testing.assert_close(got, want)
    for ref in {a.ref for a in actions}:  # on an element that takes no text, these are all its actions
        e = f.index_of(ref)
        if not f.arrays["typeable_mask"][e]:
            mine = torch.stack([lp for a, lp in zip(actions, got.detach()) if a.ref == ref])
            torch.testing.assert_close(torch.logsumexp(mine, 0), out.element_logp[0, e].detach())


# ------------------------------------------------------------------------------------------------ the stop head


def _done_page(goal: Goal) -> Observation:
    """What follows a successful login: a welcome message and a logout button."""
    elements = (
        DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=160, height=210),
        DOMElement(ref=2, parent=1, tag="div", id="wrap", is_leaf=False, depth=2, width=160, height=210),
        DOMElement(ref=3, parent=2, tag="h1", text="Welcome back!", depth=3, top=60, width=150, height=20),
        DOMElement(ref=4, parent=2, tag="button", text="Log out", depth=3, top=90, width=60, height=20),
    )
    return Observation(goal=goal, elements=elements, url="miniwob:login-user", step=3)


def _login_demo(user: str, password: str) -> Demo:
    first = login_user_page(user, password)
    typed_user = login_user_page(user, password, typed_user=user)
    typed_both = typed_user.model_copy(update={"elements": tuple(
        e.model_copy(update={"value": password}) if e.ref == 10 else e for e in typed_user.elements)})
    steps = (DemoStep(observation=first, action=Type(ref=7, text=user)),
             DemoStep(observation=typed_user, action=Type(ref=10, text=password)),
             DemoStep(observation=typed_both, action=Click(ref=11)))
    return Demo(task="miniwob:login-user", goal=first.goal, steps=steps, final_observation=_done_page(first.goal),
                reward=1.0, provenance=Provenance(recorder="tests"))


@pytest.fixture(scope="module")
def stop_trained() -> tuple[NeuralPolicy, list[Demo], list[float]]:
    """A DOMnet fitted by BC (actions + stop labels) on four synthetic login demos."""
    torch.manual_seed(0)
    policy = NeuralPolicy(greedy=True)
    demos = [_login_demo(u, p) for u, p in (("ashlea", "k0UQp"), ("bob", "x9"), ("kiley", "pw1"), ("ilka", "qq7"))]
    rows = [row for per_demo in demo_examples(policy, demos) for row in per_demo]
    assert [row.stop for row in rows].count(STOP) == 4 and sum(row.action is None for row in rows) == 4
    optimizer = torch.optim.Adam(policy.model.parameters(), lr=3e-3)
    losses = []
    for _ in range(20):
        loss = bc_loss(policy, rows, stop_weight=1.0)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    return policy, demos, losses


def test_the_stop_head_learns_when_a_demo_is_done(stop_trained) -> None:
    policy, demos, losses = stop_trained
    assert losses[-1] < 0.2 * losses[0], losses[::10]
    for demo in demos:
        p_stop = policy.stop_probabilities(demo.states())
        assert (p_stop[:-1] < 0.5).all() and p_stop[-1] > 0.5, p_stop
    # an unseen user: still continue on the form, stop once logged in
    unseen = _login_demo("zed", "123")
    p_stop = policy.stop_probabilities(unseen.states())
    assert (p_stop[:-1] < 0.5).all() and p_stop[-1] > 0.5, p_stop


def test_replay_loss_trains_the_stop_head_on_successful_episodes() -> None:
    torch.manual_seed(0)
    policy = NeuralPolicy()
    demo = _login_demo("ashlea", "k0UQp")
    success = Episode(task="t", goal=demo.goal, steps=tuple(EpisodeStep(observation=s.observation, action=s.action)
                                                            for s in demo.steps),
                      final_observation=demo.final_observation, reward=1.0)
    failure = success.model_copy(update={"reward": -1.0})
    scored = policy.episode_log_probs([success, failure], with_stop=True)
    assert scored.steps == [3, 3] and scored.stop_log_probs.shape == (3 + 1 + 3,)  # no stop label on a failure
    assert policy.episode_log_probs([success]).stop_log_probs.numel() == 0  # only when asked for
    without = replay_loss(policy, [success], baseline=0.1)
    with_stop = replay_loss(policy, [success], baseline=0.1, stop_weight=2.0)
    expected = without - 2.0 * policy.episode_log_probs([success], with_stop=True).stop_log_probs.mean()
    torch.testing.assert_close(with_stop, expected)
    optimizer = torch.optim.Adam(policy.model.parameters(), lr=3e-3)
    for _ in range(20):
        loss = replay_loss(policy, [success], baseline=0.1, stop_weight=1.0)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    p_stop = policy.stop_probabilities(success.states())
    assert (p_stop[:-1] < 0.5).all() and p_stop[-1] > 0.5, p_stop


def test_termination_report_counts_where_the_head_stops() -> None:
    goal = Goal(fields={"a": "b"})
    pages = [Observation(goal=goal, url=f"p{i}", step=i) for i in range(4)]

    def make(n_steps: int, reward: float, final: bool = True) -> Episode:
        steps = tuple(EpisodeStep(observation=pages[i], action=Click(ref=1)) for i in range(n_steps))
        return Episode(task="t", goal=goal, steps=steps, reward=reward,
                       final_observation=pages[n_steps] if final else None)

    stop_on = {"p0": False, "p1": False, "p2": True, "p3": False}  # a head that says "done" on p2 only

    def scorer(observations):
        return [0.9 if stop_on[o.url] else 0.1 for o in observations]

    episodes = [make(2, 1.0), make(1, 1.0), make(3, 1.0), make(1, 1.0, final=False), make(2, -1.0), make(1, -1.0)]
    report = termination_report(scorer, episodes)
    # done at p2 (exact); done at p1 but never stops there (p0, p1); done at p3 but stopped at p2 (early);
    # a success without its final page (skipped); failures: one stopped at p2 (false stop), one never stopped
    assert report == TerminationReport(done_episodes=3, exact=1, early=1, never=1, late=0, undone_episodes=2,
                                       false_stops=1, skipped=1)
    assert report.exact_rate == pytest.approx(1 / 3) and "1/3 stop when done" in str(report)
    # a caller who knows the task was done earlier (p1 of the 3-step episode): stopping at p2 is late
    late = termination_report(scorer, [make(3, 1.0)], done_at=lambda e: 1)
    assert (late.late, late.exact, late.early) == (1, 0, 0)


# ------------------------------------------------------------------------------------------------ export and runtime


@pytest.fixture(scope="module")
def exported_stop(tmp_path_factory: pytest.TempPathFactory, stop_trained) -> tuple[NeuralPolicy, Path]:
    policy, demos, _ = stop_trained
    root = tmp_path_factory.mktemp("stop")
    observations = [obs for demo in demos for obs in demo.states()]
    return policy, export_policy(policy, "login", models_dir=root / "models", policies_dir=root / "policies",
                                 observations=observations)


def test_export_has_the_stop_head_and_the_runtime_stops_where_torch_does(exported_stop, stop_trained) -> None:
    policy, path = exported_stop
    manifest = load_manifest(path)
    assert manifest.format_version == MANIFEST_VERSION == 3
    assert manifest.model.action_kinds == ACTION_KINDS and manifest.model.stop_head
    assert manifest.model.output_names == DECODE_OUTPUTS[False] + ("stop_logp",)
    onnx = OnnxPolicy.load(path)
    assert onnx.has_stop and onnx.action_kinds == ACTION_KINDS
    for demo in stop_trained[1] + [_login_demo("zed", "123")]:
        want = policy.stop_probabilities(demo.states())
        for obs, p_torch in zip(demo.states(), want):
            decision = onnx.decide(obs)
            assert decision.stop_p == pytest.approx(p_torch, abs=1e-4) and decision.stop == (p_torch > 0.5)
            assert not onnx.decide(obs, learned_stop=False).stop  # the switch turns it off
        for step in demo.steps:  # and the greedy action is torch's
            assert onnx.decide(step.observation).action == policy.start(demo.goal, np.random.default_rng(0)).act(
                step.observation)


def test_parity_checks_the_stop_head() -> None:
    torch.manual_seed(0)
    one = NeuralPolicy()
    other = NeuralPolicy()
    other.model.load_state_dict(one.model.state_dict())
    with torch.no_grad():
        other.model.stop.bias.copy_(torch.tensor([0.0, 4.0]))  # the same network but for its stop head
    graph = onnx_bytes(one.model, DECODE_OUTPUTS[False] + ("stop_logp",))
    check_parity(one.model, graph)
    with pytest.raises(ExportError, match="stop_logp"):
        check_parity(other.model, graph)


def _forced_stop_policy(tmp_path: Path, stop_bias: float) -> OnnxPolicy:
    """An exported random network whose stop head says p(stop) = sigmoid(stop_bias) on every page."""
    torch.manual_seed(0)
    policy = NeuralPolicy(greedy=True)
    with torch.no_grad():
        policy.model.stop.weight.zero_()
        policy.model.stop.bias.copy_(torch.tensor([0.0, stop_bias]))
    return OnnxPolicy.load(export_policy(policy, "forced", models_dir=tmp_path, policies_dir=tmp_path))


def _drive(gen, page: Observation, success: bool = False) -> tuple:
    """Answer a run's page requests with one unchanging page; return (result, actions sent)."""
    acted, answer = [], None
    try:
        request = next(gen)
        while True:
            if isinstance(request, Observe):
                answer = PageSnapshot(elements=page.elements, url=page.url, doc_id="doc")
            elif isinstance(request, Evaluate):
                answer = success
            elif isinstance(request, Act):
                acted.append(request.action)
                answer = None
            else:
                assert isinstance(request, AskOutcome | LockOrigins | Screenshot)
                answer = None
            request = gen.send(answer)
    except StopIteration as stop:
        return stop.value, acted


def test_the_runtime_stops_before_acting_again_when_the_policy_judges_the_goal_done(tmp_path: Path) -> None:
    page = login_user_page().model_copy(update={"url": "http://127.0.0.1:9/login"})
    goal = page.goal
    stops = _forced_stop_policy(tmp_path / "stops", 5.0)
    result, acted = _drive(episode(stops, goal, RunOptions(), page.url), page)
    # the stop head is not asked before the first action (it never learned "done" on a page nothing was done to)
    assert result.stop == "policy_done" and len(acted) == 1 and len(result.steps) == 1 and result.success is None
    assert "judged the goal done (p(stop) = 0.99)" in result.reason
    first = stops.decide(page)
    assert first.stop_p == 0.0 and not first.stop
    assert stops.decide(page.model_copy(update={"history": history_of([acted[0]])})).stop
    # with a success check, the check decides: it did not pass on this page, so the run failed
    checked, _ = _drive(episode(stops, goal, RunOptions(success="false"), page.url), page)
    assert checked.stop == "policy_done" and checked.success is False
    # the switch off: the run acts until something else stops it
    acting, acted = _drive(episode(stops, goal, RunOptions(learned_stop=False, max_steps=3), page.url), page)
    assert acting.stop != "policy_done" and acted and acting.steps
    # a network whose head says "go on" never stops this way
    goes_on = _forced_stop_policy(tmp_path / "goes-on", -5.0)
    acting, acted = _drive(episode(goes_on, goal, RunOptions(max_steps=3), page.url), page)
    assert acting.stop != "policy_done" and acted
    with pytest.raises(ValueError, match="learned_stop"):
        RunOptions(learned_stop="yes")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_domnet3_policies_load_and_decide_as_before(name: str) -> None:
    """Their manifests are format version 2 (no action_kinds, no stop_head) and their graphs have a 2-wide
    type_logp and no stop_logp: they read as click / type networks that never stop by themselves, and decide()
    returns what decoding their outputs always gave."""
    path = REPO / "policies" / f"{name}.json"
    manifest = load_manifest(path)
    assert manifest.format_version == 2 and manifest.model.action_kinds == LEGACY_ACTION_KINDS
    assert not manifest.model.stop_head and "stop_logp" not in manifest.model.output_names
    policy = OnnxPolicy.load(path)
    assert policy.output_names(True) == DECODE_OUTPUTS[True] and not policy.has_stop
    pages = [email_inbox_page(), email_forward_page(), login_user_page(), click_checkboxes_page()]
    if manifest.goal_kind == "language":
        pages = [p.model_copy(update={"goal": Goal(utterance="Forward the email from Ilka to Kiley.")}) for p in pages]
    else:
        pages = [p.model_copy(update={"goal": Goal(utterance="Forward Bob's email to Alice",
                                                   fields={"by": "Bob", "to": "Alice"})}) for p in pages]
    for obs in pages:
        decision = policy.decide(obs)
        assert decision.stop_p is None and not decision.stop
        features = policy.featurizer.featurize(obs)
        names = list(DECODE_OUTPUTS[features.is_language])
        raw = dict(zip(names, [v[0] for v in policy.session.run(names, policy._feeds(features))]))
        assert raw["type_logp"].shape[-1] == 2
        assert decision.action == decode_action(raw, features)[0]  # the DOMnet 3 decoding, unchanged
        assert isinstance(decision.action, Click | Type)


# ------------------------------------------------------------------------------------------------ manifests


def _edited(path: Path, tmp_path: Path, edit) -> Path:
    data = json.loads(path.read_text())
    edit(data)
    out = path.parent / f"edited-{tmp_path.name}.json"
    out.write_text(json.dumps(data))
    return out


def test_manifests_say_what_the_outputs_mean_and_stay_strict(exported_stop, tmp_path: Path) -> None:
    _, path = exported_stop
    cases = [
        (lambda d: d["model"].update(action_kinds=["click", "teleport"]), "not the first of this webagent's"),
        (lambda d: d["model"].update(action_kinds=[*ACTION_KINDS, "press:F5"]), "a network from a newer webagent"),
        (lambda d: d["model"].update(action_kinds=["type", "click"]), "not the first"),
        (lambda d: d["model"].update(stop_head=False), "stop_head is False but output_names have stop_logp"),
        (lambda d: d["model"].update(stop_head="yes"), "stop_head"),
        (lambda d: d.update(format_version=2), "format version 2 manifest has no model.action_kinds"),
    ]
    for edit, message in cases:
        with pytest.raises(ManifestError, match=message):
            load_manifest(_edited(path, tmp_path, edit))
    # a manifest that names fewer kinds than its graph scores loads as a manifest and is refused by the runtime
    fewer = _edited(path, tmp_path, lambda d: d["model"].update(action_kinds=["click", "type"]))
    with pytest.raises(ModelLoadError, match="the graph scores 9 action kinds and .* names 2"):
        OnnxPolicy.load(fewer)


def test_a_shipped_manifest_copied_as_is_still_validates(tmp_path: Path) -> None:
    for sub in ("models", "policies"):
        shutil.copytree(REPO / sub, tmp_path / sub)
    for name in SHIPPED:
        data = json.loads((tmp_path / "policies" / f"{name}.json").read_text())
        assert "action_kinds" not in data["model"] and "stop_head" not in data["model"]
        assert sha256_of(tmp_path / "models" / f"{name}.onnx") == data["model"]["sha256"]
        assert OnnxPolicy.load(tmp_path / "policies" / f"{name}.json").action_kinds == LEGACY_ACTION_KINDS


# ------------------------------------------------------------------------------------------------ checkpoints


def test_checkpoints_of_older_networks_are_refused_clearly(tmp_path: Path) -> None:
    torch.manual_seed(0)
    path = NeuralPolicy().save(tmp_path / "new.pt")
    assert NeuralPolicy.load(path).model.action_type.out_features == len(ACTION_KINDS)
    blob = torch.load(path, weights_only=True)
    assert blob["domnet"] == DOMNET_VERSION
    old = {k: v for k, v in blob.items() if k != "domnet"}  # what every checkpoint before DOMnet 4 looked like
    old["state_dict"] = {k: v for k, v in old["state_dict"].items() if not k.startswith("stop.")}
    old["state_dict"]["action_type.weight"] = old["state_dict"]["action_type.weight"][:2]
    old["state_dict"]["action_type.bias"] = old["state_dict"]["action_type.bias"][:2]
    buffer = io.BytesIO()
    torch.save(old, buffer)
    (tmp_path / "old.pt").write_bytes(buffer.getvalue())
    assert old["format"] == CHECKPOINT_FORMAT
    with pytest.raises(PolicyLoadError, match=r"old.pt: a DOMnet 3 or older network; this webagent's is DOMnet 10 "
                                              r".*retrain it"):
        NeuralPolicy.load(tmp_path / "old.pt")
    # a training run's checkpoint of the previous format: resuming says so instead of failing on the weights
    save_checkpoint(tmp_path / "checkpoint.pt", {"counters": {}})
    raw = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    raw["version"] = 1
    torch.save(raw, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="version 1, this webagent reads 2 .*start a new run"):
        load_checkpoint(tmp_path / "checkpoint.pt")


def test_episodes_keep_their_final_observation() -> None:
    demo = _login_demo("ashlea", "k0UQp")
    steps = tuple(EpisodeStep(observation=s.observation, action=s.action) for s in demo.steps)
    episode_ = Episode(task="t", goal=demo.goal, steps=steps, final_observation=demo.final_observation)
    again = Episode.model_validate_json(episode_.model_dump_json())
    assert again.final_observation == demo.final_observation and again.states() == demo.states()
    assert Episode.model_validate({"task": "t", "goal": {"fields": {"a": "b"}}}).final_observation is None


def test_a_target_gone_stale_before_the_action_landed_is_looked_at_again(tmp_path: Path) -> None:
    """The page changed between the observation and the action (a framework rendering the last event late): the
    run observes again and decides again, and ends with action_failed only when that keeps happening."""
    page = login_user_page().model_copy(update={"url": "http://127.0.0.1:9/login"})
    goes_on = _forced_stop_policy(tmp_path / "goes-on", -5.0)

    def drive(stale_answers: int, max_steps: int):
        gen, acts, answer = episode(goes_on, page.goal, RunOptions(max_steps=max_steps), page.url), 0, None
        try:
            request = next(gen)
            while True:
                if isinstance(request, Observe):  # the page re-rendered: one more line of text each time
                    line = DOMElement(ref=900 + acts, parent=page.elements[0].ref, tag="t", text=f"render {acts}")
                    answer = PageSnapshot(elements=(*page.elements, line), url=page.url, doc_id="doc")
                elif isinstance(request, Act):
                    acts += 1
                    answer = ActFailed(StaleRefError("ref is stale")) if acts <= stale_answers else None
                else:
                    answer = None
                request = gen.send(answer)
        except StopIteration as stop:
            return stop.value

    once = drive(stale_answers=1, max_steps=3)
    assert once.stop == "step_limit" and [s.acted for s in once.steps] == [False, True, True]
    always = drive(stale_answers=99, max_steps=9)
    assert always.stop == "action_failed" and "stale" in always.reason
    assert len(always.steps) == MAX_STALE_RETRIES + 1 and not any(s.acted for s in always.steps)
