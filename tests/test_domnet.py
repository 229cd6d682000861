"""DOMnet and NeuralPolicy on MiniWoB-shaped pages: shapes, masking, gradients, learning, ONNX parity, persistence."""

from __future__ import annotations

import asyncio
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from test_domnet_pages import (
    ALL_PAGES,
    click_checkboxes_page,
    date_picker_page,
    flight_results_page,
    email_forward_page,
    email_inbox_page,
    large_form_page,
    login_user_page,
    shapes_page,
    todo_rows_page,
)
from webagent.core import (
    Action,
    Click,
    DoubleClick,
    Episode,
    EpisodeStep,
    Hover,
    Observation,
    Press,
    Terminate,
    Type,
    validate_action,
)
from webagent.policies.domnet import (
    DYNAMIC_AXES,
    DOMnetConfig,
    ONNX_OPSET,
    OUTPUT_NAMES,
    DOMnet,
    DOMnetOutput,
    action_log_probs,
    gather_rows,
    run_mean,
    to_tensors,
)
from webagent.policies.action_coding import (
    ACTION_KINDS,
    CONTINUE,
    TYPE,
    decode_action,
    encode_action,
    stack_action_indices,
)
from webagent.policies.featurize import INPUT_NAMES, Features, Featurizer, collate
from webagent.policies.featurizer_config import FeaturizerConfig
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.page_structure import ORDER_NAMES
from webagent.policies.neural_policy import NeuralPolicy, PolicyLoadError, WordDropout

# (page, demonstrated action) pairs a trained pi_n should reproduce: every kind of action DOMnet chooses among.
DEMO_PAIRS: list[tuple[Observation, Action]] = [
    (login_user_page(), Type(ref=7, text="ashlea")),
    (login_user_page(typed_user="ashlea"), Type(ref=10, text="k0UQp")),
    (click_checkboxes_page(), Click(ref=9)),  # the "kd" checkbox
    (click_checkboxes_page(checked=(False, True, False, False)), Click(ref=15)),  # then "6D"
    (email_inbox_page(), Click(ref=6)),  # Ilka's email
    (email_forward_page(), Type(ref=7, text="Kiley")),
    (email_inbox_page("Open the email from Bob."), DoubleClick(ref=14)),  # Bob's email
    (click_checkboxes_page(targets=("Ab",)), Hover(ref=12)),  # the "Ab" checkbox
    (email_forward_page("Send the email to Kiley."), Press(ref=7, key="Enter")),
    (email_forward_page("Cancel the email to Kiley."), Press(ref=11, key="Escape")),
]


def _forward(model: DOMnet, pages: list[Features]) -> DOMnetOutput:
    return model.run(to_tensors(collate(pages)))


@pytest.fixture(scope="module")
def pages() -> list[Features]:
    return [Featurizer().featurize(make()) for make in ALL_PAGES]


def test_shapes_and_normalised_distributions(pages: list[Features]) -> None:
    torch.manual_seed(0)
    out = _forward(DOMnet(), pages)
    b, e, u = len(pages), max(p.n_elements for p in pages), max(p.n_units for p in pages)
    assert out.element_logp.shape == (b, e) and out.type_logp.shape == (b, e, len(ACTION_KINDS))
    assert out.field_logp.shape == (b, e, u) and out.span_logp.shape == (b, e, u, u) and out.value.shape == (b,)
    assert out.stop_logp.shape == (b, 2)
    torch.testing.assert_close(out.element_logp.exp().sum(1), torch.ones(b))
    torch.testing.assert_close(out.type_logp.exp().sum(-1), torch.ones(b, e))  # over every action kind
    torch.testing.assert_close(out.stop_logp.exp().sum(-1), torch.ones(b))
    for i, p in enumerate(pages):
        n, k = p.n_elements, p.n_units
        torch.testing.assert_close(out.field_logp[i, :n, :k].exp().sum(-1), torch.ones(n))
        torch.testing.assert_close(out.span_logp[i, :n].exp().sum((-1, -2)), torch.ones(n))


def test_masking_non_targets_non_typeables_and_spans(pages: list[Features]) -> None:
    torch.manual_seed(0)
    out = _forward(DOMnet(), pages)
    for i, p in enumerate(pages):
        n, k = p.n_elements, p.n_units
        targets = torch.as_tensor(p.arrays["target_mask"])
        logp = out.element_logp[i]
        assert torch.isneginf(logp[:n][~targets]).all() and torch.isfinite(logp[:n][targets]).all()
        assert torch.isneginf(logp[n:]).all()  # padding
        typeable = torch.as_tensor(p.arrays["typeable_mask"])
        assert torch.isneginf(out.type_logp[i, :n, TYPE][~typeable]).all()
        assert torch.isfinite(out.type_logp[i, :n, TYPE][typeable]).all()
        others = [k for k in range(len(ACTION_KINDS)) if k != TYPE]  # every other kind on any element
        assert torch.isfinite(out.type_logp[i, :n][:, others]).all()
        start, end = torch.meshgrid(torch.arange(out.span_logp.shape[2]), torch.arange(out.span_logp.shape[3]),
                                    indexing="ij")  # fmt: skip
        impossible = (start > end) | (end >= k)
        assert torch.isneginf(out.span_logp[i, :n][:, impossible]).all()
        assert torch.isneginf(out.field_logp[i, :n, k:]).all()
    # sampled typed spans stay inside the utterance with start <= end (language-goal forward page, its inputs)
    forward_page = pages[3]
    assert forward_page.is_language
    one = {name: value[3].detach().numpy().copy() for name, value in out._asdict().items()}
    typeable = forward_page.arrays["typeable_mask"]
    one["element_logp"][: forward_page.n_elements][~typeable] = -np.inf  # only inputs, and always type into them
    one["type_logp"][: forward_page.n_elements][typeable] = np.where(np.arange(len(ACTION_KINDS)) == TYPE, 0.0, -np.inf)
    rng, obs = np.random.default_rng(0), email_forward_page()
    spans = set()
    for _ in range(200):
        action, index = decode_action(one, forward_page, rng)
        assert isinstance(action, Type) and 0 <= index.start <= index.end < forward_page.n_units
        assert action.text in (obs.goal.utterance or "")
        validate_action(action, obs)
        spans.add((index.start, index.end))
    assert len(spans) > 10  # an untrained net spreads over many spans, all of them valid


def test_padding_does_not_change_a_page(pages: list[Features]) -> None:
    torch.manual_seed(0)
    model = DOMnet().eval()
    alone = _forward(model, pages[:1])
    padded = _forward(model, pages)
    n, k = pages[0].n_elements, pages[0].n_units
    torch.testing.assert_close(alone.element_logp[0, :n], padded.element_logp[0, :n])
    torch.testing.assert_close(alone.field_logp[0, :n, :k], padded.field_logp[0, :n, :k])
    torch.testing.assert_close(alone.value, padded.value[:1])


def test_run_mean_is_exact() -> None:
    torch.manual_seed(0)
    values = torch.randn(2, 6, 3)
    start = torch.randint(0, 7, (2, 6, 4))
    spans = torch.stack([start, start + torch.randint(0, 7, (2, 6, 4))], -1).clamp(max=6)
    out = run_mean(values, spans)
    for b in range(2):
        for e in range(6):
            for k in range(4):
                s, t = spans[b, e, k].tolist()
                expected = values[b, s:t].mean(0) if t > s else torch.zeros(3)
                torch.testing.assert_close(out[b, e, k], expected)


def test_gather_rows_indexes_each_batch_row() -> None:
    values = torch.randn(3, 5, 2)
    index = torch.randint(0, 5, (3, 4, 2))
    want = torch.stack([values[b][index[b]] for b in range(3)])
    torch.testing.assert_close(gather_rows(values, index), want)


def test_factored_projections_equal_the_direct_formulas(pages: list[Features]) -> None:
    """The match embedding and the field/span queries are computed per goal unit, not per element; check them
    against the wide per-element formulas they replace, on real-shaped pages of both goal kinds."""
    torch.manual_seed(0)
    model = DOMnet().eval()
    c = model.config
    captured: dict[str, torch.Tensor] = {}
    model.action_type.register_forward_hook(lambda mod, args, out: captured.__setitem__("hidden", args[0]))
    model.utterance_conv.register_forward_hook(lambda mod, args, out: captured.__setitem__("conv", out))
    batch = to_tensors(collate(pages))
    with torch.no_grad():
        out = model.run(batch)
        unit_mask = batch["unit_mask"].bool()
        is_language = batch["goal_is_language"].float().view(-1, 1, 1)
        units = model.unit_proj(torch.cat([model.key_bag(batch["unit_key_pieces"]),
                                           model.unit_bag(batch["unit_value_pieces"])], -1)).relu()
        units = units * unit_mask.unsqueeze(-1)
        units = (units + is_language * captured["conv"].relu().transpose(1, 2)) * unit_mask.unsqueeze(-1)
        n_batch, n_elements = batch["tag_ids"].shape
        queries = model.value_queries(captured["hidden"]).reshape(n_batch, n_elements, 3, c.goal_dim)
        field = torch.einsum("bed,bud->beu", queries[:, :, 0], units).masked_fill(~unit_mask.unsqueeze(1), -1e9)
        want = torch.log_softmax(field, -1)
        finite = torch.isfinite(out.field_logp)
        torch.testing.assert_close(out.field_logp[finite], want[finite], atol=1e-5, rtol=1e-5)
        span = torch.einsum("bed,bud->beu", queries[:, :, 1], units).unsqueeze(-1) + torch.einsum(
            "bed,bud->beu", queries[:, :, 2], units).unsqueeze(-2)
        ok = torch.isfinite(out.span_logp)  # start <= end, short enough, both real tokens
        flat = span.masked_fill(~ok, -1e9).reshape(n_batch, n_elements, -1)
        want_span = torch.log_softmax(flat, -1).reshape(span.shape)
        rows = ok.flatten(2).any(-1)  # elements of language pages
        torch.testing.assert_close(out.span_logp[ok], want_span[ok], atol=1e-4, rtol=1e-4)
        assert rows.any()


# The default network, and one that reads the whole instruction by a learned attention (``instruction_query``).
NETWORK_CONFIGS = [DOMnetConfig(), DOMnetConfig(read_instruction=True, instruction_query=True)]


@pytest.mark.parametrize("config", NETWORK_CONFIGS, ids=["default", "instruction_query"])
def test_gradients_reach_every_parameter(config: DOMnetConfig) -> None:
    torch.manual_seed(0)
    policy = NeuralPolicy(model_config=config)
    observations = [o for o, _ in DEMO_PAIRS]
    features = policy.featurize(observations)
    loss = -policy.log_probs(observations, [a for _, a in DEMO_PAIRS]).sum() + policy.values(observations).pow(2).sum()
    loss = loss - policy.score_states(features, [None] * len(features), [CONTINUE] * len(features)).stop.sum()
    loss.backward()
    missing = [name for name, p in policy.model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert not missing, f"no gradient reaches {missing}"
    assert all(torch.isfinite(p.grad).all() for p in policy.model.parameters())


def test_supervised_sanity_run_fits_demonstrations() -> None:
    # Some initialisations stall for 100 steps with the Send / Cancel pair at 50:50; the test is about what the
    # network can fit, so it starts from one that does not.
    torch.manual_seed(0)
    policy = NeuralPolicy(greedy=True)
    features = policy.featurize([o for o, _ in DEMO_PAIRS])
    indices = [encode_action(a, f) for (_, a), f in zip(DEMO_PAIRS, features)]
    batch = to_tensors(collate(features))
    targets = {k: torch.as_tensor(v) for k, v in stack_action_indices(indices, features).items()}
    is_language = batch["goal_is_language"]
    optimizer = torch.optim.Adam(policy.model.parameters(), lr=3e-3)
    losses = []
    for _ in range(100):
        loss = -action_log_probs(policy.model.run(batch), targets, is_language).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < 0.1 * losses[0], losses[::10]
    rng = np.random.default_rng(0)
    for obs, action in DEMO_PAIRS:  # the greedy actor now reproduces every demonstrated action
        assert policy.start(obs.goal, rng).act(obs) == action


def test_the_instruction_steers_which_element_is_acted_on() -> None:
    """One page, one title, two verbs: "Complete X" clicks X's checkbox, "Delete X" hovers X's label (which shows
    its delete button). A network reading the instruction by its learned attention fits both, and carries the verb
    over to a title it was not fitted on."""
    torch.manual_seed(0)
    policy = NeuralPolicy(model_config=DOMnetConfig(read_instruction=True, instruction_query=True), greedy=True)
    pairs = [(todo_rows_page(f'{verb} "{title}"'), action(ref=ref))
             for title, checkbox in (("Walk the dog", 9), ("Call mom", 12))
             for verb, action, ref in (("Complete", Click, checkbox), ("Delete", Hover, checkbox + 1))]
    features = policy.featurize([obs for obs, _ in pairs])
    indices = [encode_action(a, f) for (_, a), f in zip(pairs, features)]
    batch = to_tensors(collate(features))
    targets = {k: torch.as_tensor(v) for k, v in stack_action_indices(indices, features).items()}
    optimizer = torch.optim.Adam(policy.model.parameters(), lr=3e-3)
    for _ in range(80):
        loss = -action_log_probs(policy.model.run(batch), targets, batch["goal_is_language"]).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    rng = np.random.default_rng(0)
    assert [policy.start(obs.goal, rng).act(obs) for obs, _ in pairs] == [action for _, action in pairs]
    for verb, action in (("Delete", Hover(ref=7)), ("Complete", Click(ref=6))):  # a title it was not fitted on
        held_out = todo_rows_page(f'{verb} "Buy milk"')
        assert policy.start(held_out.goal, rng).act(held_out) == action


def test_typed_text_at_several_spans_counts_every_span() -> None:
    """"Kiley" occurs twice in the utterance: log pi(Type "Kiley") is the log of the summed probability of both
    spans, so a policy typing it from the second place is not scored as if it typed something else."""
    torch.manual_seed(0)
    policy = NeuralPolicy()
    obs = email_forward_page("Forward Kiley's email from Ilka to Kiley.")
    page = policy.featurize([obs])[0]
    index = encode_action(Type(ref=7, text="Kiley"), page)
    targets = stack_action_indices([index], [page])
    kiley = [i for i, t in enumerate(page.unit_texts) if t == "Kiley"]
    assert len(kiley) == 2 and np.argwhere(targets["spans"][0]).tolist() == [[k, k] for k in kiley]
    out = policy.forward([page])
    span_logp = out.span_logp[0, index.element]
    want = out.element_logp[0, index.element] + out.type_logp[0, index.element, 1] + torch.logsumexp(
        torch.stack([span_logp[k, k] for k in kiley]), 0)
    got = action_log_probs(out, {k: torch.as_tensor(v) for k, v in targets.items()}, torch.tensor([True]))
    torch.testing.assert_close(got[0], want)
    got[0].backward()  # and the gradient is finite
    assert all(p.grad is None or torch.isfinite(p.grad).all() for p in policy.model.parameters())


@pytest.mark.parametrize("config", NETWORK_CONFIGS, ids=["default", "instruction_query"])
def test_onnx_export_matches_torch(tmp_path: Path, pages: list[Features], config: DOMnetConfig) -> None:
    ort = pytest.importorskip("onnxruntime")
    torch.manual_seed(0)
    model = DOMnet(config=config).eval()
    example = to_tensors(collate(pages[:2]))
    path = tmp_path / "domnet.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation notice
        torch.onnx.export(model, tuple(example[n] for n in INPUT_NAMES), str(path), input_names=list(INPUT_NAMES),
                          output_names=list(OUTPUT_NAMES), dynamic_axes=DYNAMIC_AXES, opset_version=ONNX_OPSET,
                          dynamo=False)  # fmt: skip
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    big = Featurizer().featurize(large_form_page(120))
    for batch_pages in (pages, pages[2:3], [big, pages[3]]):  # other batch sizes, element and unit counts
        batch = collate(batch_pages)
        got = session.run(list(OUTPUT_NAMES), {n: batch[n] for n in INPUT_NAMES})
        with torch.no_grad():
            want = model.run(to_tensors(batch))
        for name, g, w in zip(OUTPUT_NAMES, got, want):
            w = w.numpy()
            assert g.shape == w.shape, name
            np.testing.assert_array_equal(np.isneginf(g), np.isneginf(w), err_msg=name)
            finite = np.isfinite(w)
            np.testing.assert_allclose(g[finite], w[finite], atol=1e-4, rtol=0, err_msg=name)


def test_actor_acts_validly_and_greedy_is_deterministic() -> None:
    torch.manual_seed(0)
    sampling, greedy = NeuralPolicy(), NeuralPolicy(greedy=True)
    greedy.model.load_state_dict(sampling.model.state_dict())
    for make in ALL_PAGES:
        obs = make()
        actor = sampling.start(obs.goal, np.random.default_rng(1))
        seen = {actor.act(obs) for _ in range(20)}
        assert len(seen) > 1  # an untrained policy samples more than one action
        for action in seen:
            validate_action(action, obs)
        first = greedy.start(obs.goal, np.random.default_rng(1)).act(obs)
        assert greedy.start(obs.goal, np.random.default_rng(2)).act(obs) == first


def test_features_are_made_once_per_observation_object() -> None:
    """Replay re-scores buffered observations: the policy featurises each observation object once."""
    policy = NeuralPolicy()
    for make in ALL_PAGES:
        obs = make()
        first = policy.features_of(obs)
        assert policy.features_of(obs) is first
        again = make()  # an equal page in another object: featurised afresh, to the same arrays
        other = policy.features_of(again)
        assert other is not first
        for name in INPUT_NAMES:
            np.testing.assert_array_equal(other.arrays[name], first.arrays[name])


def test_episode_log_probs_sum_steps_and_skip_terminate() -> None:
    torch.manual_seed(0)
    policy = NeuralPolicy()
    login = [EpisodeStep(observation=o, action=a) for o, a in DEMO_PAIRS[:2]]
    login.append(EpisodeStep(observation=login_user_page(typed_user="ashlea"), action=Terminate()))
    email = [EpisodeStep(observation=o, action=a) for o, a in DEMO_PAIRS[4:6]]
    episodes = [Episode(task="login-user", goal=login[0].observation.goal, steps=tuple(login), reward=1.0),
                Episode(task="email", goal=email[0].observation.goal, steps=tuple(email), reward=1.0)]  # fmt: skip
    result = policy.episode_log_probs(episodes)
    assert result.steps == [2, 2] and result.skipped == 1
    with torch.no_grad():
        expected = [sum(policy.log_prob(s.observation, s.action) for s in steps[:2]) for steps in (login, email)]
    torch.testing.assert_close(result.log_probs.detach(), torch.stack(expected))
    assert result.log_probs.requires_grad


@pytest.mark.parametrize("old_version", [5, 6, 7, 8, 9])
def test_an_older_checkpoint_loads_and_computes_what_it_did(tmp_path: Path, old_version: int) -> None:
    """DOMnet 6 appended the names_unit_date match channel, DOMnet 7 the unit_is_place channel and the ``order``
    input, DOMnet 8 the said_with_unit channel, DOMnet 9 the two colour channels, DOMnet 10 the two affix channels;
    a DOMnet 5 to 9 checkpoint loads with zero weights for what it lacks, so on pages where the new features are
    on it scores as it did (here: a network whose weights for them are zero)."""
    torch.manual_seed(0)
    policy = NeuralPolicy()
    config = policy.model.config
    n_old = {5: MATCH_CHANNELS.index("names_unit_date"), 6: MATCH_CHANNELS.index("unit_is_place"),
             7: MATCH_CHANNELS.index("said_with_unit"), 8: MATCH_CHANNELS.index("colour_is_unit"),
             9: MATCH_CHANNELS.index("starts_with_unit")}[old_version]
    n_order = len(ORDER_NAMES) if old_version < 7 else 0  # the order columns it lacks
    at = policy.model.neighbour_affine.weight.shape[1] - config.match_dim - len(ORDER_NAMES)
    with torch.no_grad():
        policy.model.match_index[n_old:] = 0.0
        policy.model.match_proj.weight[:, n_old * config.goal_dim:len(MATCH_CHANNELS) * config.goal_dim] = 0.0
        for layer in (policy.model.neighbour_affine, policy.model.element_proj):
            layer.weight[:, at:at + n_order] = 0.0
    blob = torch.load(policy.save(tmp_path / "new.pt"), weights_only=True)
    state = blob["state_dict"]
    units, slots = state["match_proj.weight"].split([len(MATCH_CHANNELS) * config.goal_dim, config.match_dim], dim=1)
    state["match_index"] = state["match_index"][:n_old]
    state["match_proj.weight"] = torch.cat([units[:, :n_old * config.goal_dim], slots], dim=1)
    for name in ("neighbour_affine.weight", "element_proj.weight"):
        state[name] = torch.cat([state[name][:, :at], state[name][:, at + n_order:]], dim=1)
    torch.save({**blob, "domnet": old_version, "state_dict": state}, tmp_path / "old.pt")
    loaded = NeuralPolicy.load(tmp_path / "old.pt")
    pages = [date_picker_page(shown="September", fields={"date": "09/15/2016"}), date_picker_page(),
             flight_results_page("Press \"Book flight for $129\", the 2nd."),
             shapes_page(fields={"color": "lime", "shade": "green"})]
    arrays = [Featurizer().featurize(page).arrays for page in pages]
    assert arrays[0]["match"][..., MATCH_CHANNELS.index("names_unit_date")].any()  # the new features are on
    assert arrays[2]["match"][..., MATCH_CHANNELS.index("unit_is_place")].any() and arrays[2]["order"].any()
    assert arrays[2]["match"][..., MATCH_CHANNELS.index("said_with_unit")].any()
    assert arrays[3]["match"][..., MATCH_CHANNELS.index("colour_is_unit")].any()
    assert arrays[3]["match"][..., MATCH_CHANNELS.index("shade_of_unit")].any()
    assert arrays[2]["match"][..., MATCH_CHANNELS.index("starts_with_unit")].any()  # "Book" begins a price button
    assert arrays[2]["match"][..., MATCH_CHANNELS.index("ends_with_unit")].any()  # and "129" ends one
    with torch.no_grad():
        for new, old in zip(policy.forward(policy.featurize(pages)), loaded.forward(loaded.featurize(pages))):
            torch.testing.assert_close(old, new)


def test_save_load_round_trip(tmp_path: Path) -> None:
    torch.manual_seed(0)
    policy = NeuralPolicy()
    path = policy.save(tmp_path / "pi_n.pt")
    loaded = NeuralPolicy.load(path)
    assert loaded.featurizer.config == policy.featurizer.config and loaded.model.config == policy.model.config
    observations = [o for o, _ in DEMO_PAIRS]
    with torch.no_grad():
        torch.testing.assert_close(loaded.values(observations), policy.values(observations))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(PolicyLoadError, match="junk.pt"):
        NeuralPolicy.load(tmp_path / "junk.pt")
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    with pytest.raises(PolicyLoadError, match="not a webagent.domnet checkpoint"):
        NeuralPolicy.load(tmp_path / "other.pt")


def _miniwob_env_or_skip():  # noqa: ANN202
    try:
        from webagent.tasks.env import AsyncWebEnv
    except ImportError as error:
        pytest.skip(f"webagent.tasks is not importable yet: {error}")
    if not Path("/usr/bin/chromium").exists() and shutil.which("chromium") is None:
        pytest.skip("Chromium is not installed")
    return AsyncWebEnv


@pytest.mark.browser
def test_on_real_miniwob_login_user() -> None:
    env_class = _miniwob_env_or_skip()

    async def run() -> None:
        torch.manual_seed(0)
        policy = NeuralPolicy()
        env = await env_class.create("miniwob:login-user")
        try:
            obs, _ = await env.reset(seed=0)
            features = policy.featurizer.featurize(obs)
            inputs = {e.ref for e in obs.leaves() if e.is_typeable}
            assert len(inputs) == 2 and {int(r) for r, t in zip(features.refs, features.arrays["typeable_mask"]) if t} == inputs
            out = policy.forward([features])
            assert torch.isfinite(out.element_logp[0][torch.as_tensor(features.arrays["target_mask"])]).all()
            (-out.element_logp[0][features.arrays["target_mask"].argmax()] + out.value.sum()).backward()
            # the demonstrated first action (type the username into its field) is representable and scorable
            user = next(e for e in obs.leaves() if e.tag == "input_text")
            assert torch.isfinite(policy.log_prob(obs, Type(ref=user.ref, text=obs.goal.fields["username"])))
            action = policy.start(obs.goal, np.random.default_rng(0)).act(obs)
            validate_action(action, obs)
            await env.step(action)
        finally:
            await env.close()

    asyncio.run(run())


def _shared_demos() -> Path:
    import os

    shared = Path(os.environ.get("WEBAGENT_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
    demos = shared / "demos" / "miniwob"
    if not demos.is_dir():
        pytest.skip(f"no real MiniWoB demos at {demos}")
    return demos


@pytest.mark.parametrize("task", ["login-user", "click-checkboxes", "email-inbox-nl-turk", "social-media"])
def test_real_demonstrations_are_scored(task: str) -> None:
    """Real human demos (structured and language goals): their actions encode, score finitely and backprop."""
    from webagent.demos.format import Unresolved
    from webagent.demos.miniwob_import import import_miniwob_file

    files = sorted(_shared_demos().glob(f"*/{task}/*.json*"))[:2]
    if not files:
        pytest.skip(f"no demos of {task}")
    torch.manual_seed(0)
    policy = NeuralPolicy()
    observations, actions = [], []
    for path in files:
        for step in import_miniwob_file(path).steps:
            if not isinstance(step.action, Unresolved):
                observations.append(step.observation)
                actions.append(step.action)
    assert observations
    features = policy.featurize(observations)
    for action, page in zip(actions, features):
        index = encode_action(action, page)  # every resolved step of these tasks is in DOMnet's action space
        if isinstance(action, Type):
            assert page.unit_texts[index.field] == action.text if index.field >= 0 else index.start <= index.end
    log_probs = policy.log_probs(observations, actions)
    assert torch.isfinite(log_probs).all() and (log_probs < 0).all()
    (-log_probs.sum()).backward()
    assert policy.model.element_proj.weight.grad.abs().sum() > 0


def test_word_dropout_hides_utterance_words_in_training_forwards_only() -> None:
    """WordDropout zeroes utterance tokens' word pieces in a training forward (shape keys and matches stay);
    structured goals and acting are untouched."""
    torch.manual_seed(0)
    policy = NeuralPolicy(FeaturizerConfig(utterance_keys="shape"))
    language, structured = email_forward_page("Forward Kiley's email from Ilka to Kiley."), login_user_page()
    pages = policy.featurize([language, structured])
    batch = collate(pages)
    WordDropout(1.0 - 1e-9, np.random.default_rng(0)).apply(batch)
    assert not batch["unit_value_pieces"][0].any() and batch["unit_key_pieces"][0].any()
    assert batch["match"][0].any()
    np.testing.assert_array_equal(batch["unit_value_pieces"][1], collate(pages)["unit_value_pieces"][1])
    some = collate(pages)
    WordDropout(0.5, np.random.default_rng(0)).apply(some)
    hidden = ~some["unit_value_pieces"][0].any(-1) & collate(pages)["unit_value_pieces"][0].any(-1)
    assert 0 < hidden.sum() < pages[0].n_units
    before = policy.forward(pages).element_logp.detach()
    actor_before = policy.start(language.goal, np.random.default_rng(1)).act(language)
    plain = NeuralPolicy(policy.featurizer.config, policy.model.config, model=policy.model)
    policy.word_dropout = WordDropout(1.0 - 1e-9, np.random.default_rng(0))
    assert not torch.allclose(policy.forward(pages).span_logp[0], plain.forward(pages).span_logp[0])
    assert policy.start(language.goal, np.random.default_rng(1)).act(language) == actor_before
    policy.word_dropout = None
    torch.testing.assert_close(policy.forward(pages).element_logp.detach(), before)


def test_a_typed_span_never_reaches_across_a_quotation_mark() -> None:
    """Whatever the network scores highest, a language goal's typed text is one quoted value or words outside the
    quotes: never 'buy milk" to "call mom' from one quoted title to the next."""
    obs = email_forward_page('Rename "buy milk" to "call mom"')
    page = Featurizer().featurize(obs)
    u, element = page.n_units, int(np.flatnonzero(page.arrays["typeable_mask"])[0])
    texts = list(page.unit_texts)
    first, last = texts.index("buy"), len(texts) - 1 - texts[::-1].index("mom")
    span_logp = np.full((page.n_elements, u, u), -np.inf)
    for s in range(u):
        span_logp[:, s, s:] = -5.0
    span_logp[:, first, last] = 0.0  # the network's favourite: across the quotes
    span_logp[:, texts.index("call"), last] = -1.0  # its second: the new title
    outputs = {"element_logp": np.where(np.arange(page.n_elements) == element, 0.0, -np.inf),
               "type_logp": np.tile(np.where(np.arange(len(ACTION_KINDS)) == TYPE, 0.0, -np.inf), (page.n_elements, 1)),
               "span_logp": span_logp}
    action, _ = decode_action(outputs, page)
    assert action == Type(ref=int(page.refs[element]), text="call mom")
    for seed in range(20):  # sampling keeps to the same spans
        sampled, _ = decode_action(outputs, page, np.random.default_rng(seed))
        assert '"' not in sampled.text, sampled
