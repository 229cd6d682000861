"""Export: DOMnet -> ONNX + policy manifest, and ONNX-vs-torch parity on real MiniWoB observations."""

from __future__ import annotations

import asyncio
import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from webagent.core import Click, Observation, Type
from webagent.export import ExportError, PolicyNameError, check_parity, export_policy
from webagent.export.example import synthetic_page
from webagent.export.onnx_export import onnx_bytes
from webagent.policies.domnet import OUTPUT_NAMES, to_tensors
from webagent.policies.action_coding import ACTION_KINDS, decode_action
from webagent.policies.featurize import DECODE_OUTPUTS, collate
from webagent.policies.manifest import ManifestError, load_manifest, sha256_of
from webagent.policies.neural_policy import NeuralPolicy
from webagent.runtime.inference import OnnxPolicy
from webagent.tasks import AsyncWebEnv

SHARED = Path(os.environ.get("WEBAGENT_SHARED", Path(__file__).parents[1].parent / "shared"))
DEMOS = SHARED / "demos" / "miniwob" / "2017-10-16_second-turk"
PARITY_TASKS = ("click-button", "login-user", "click-checkboxes", "email-inbox", "enter-text", "click-tab-2")


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[NeuralPolicy, Path]:
    torch.manual_seed(0)  # parity needs no training: a fixed random initialisation
    policy = NeuralPolicy(greedy=True)
    root = tmp_path_factory.mktemp("export")
    manifest = export_policy(policy, "parity", models_dir=root / "models", policies_dir=root / "policies",
                             provenance={"task": "miniwob:click-button"}, metrics={"test_success": 0.25})
    return policy, manifest


def test_manifest_describes_the_model(exported: tuple[NeuralPolicy, Path]) -> None:
    policy, path = exported
    manifest = load_manifest(path)
    model = manifest.model_path(path)
    assert manifest.model.path == "../models/parity.onnx" and model.is_file()
    assert manifest.model.sha256 == sha256_of(model)
    assert manifest.featurizer == policy.featurizer.config
    assert manifest.goal_kind == "structured" and manifest.limits.max_steps == 10
    assert manifest.limits.allowed_origins == ()  # same origin only unless the exporter says more
    assert manifest.metrics == {"test_success": 0.25}
    assert manifest.provenance["task"] == "miniwob:click-button"
    assert manifest.provenance["network"] == policy.model.config.model_dump()
    assert manifest.workflows is None


def test_manifest_errors_name_the_file(tmp_path: Path, exported: tuple[NeuralPolicy, Path]) -> None:
    with pytest.raises(ManifestError, match="no such policy manifest"):
        load_manifest(tmp_path / "absent.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ManifestError, match="bad.json: not a readable JSON"):
        load_manifest(bad)
    data = json.loads(exported[1].read_text())
    data["model"]["sha256"] = "xyz"
    bad.write_text(json.dumps(data))
    with pytest.raises(ManifestError, match="model.sha256"):
        load_manifest(bad)
    bad.write_text(json.dumps({**data, "format_version": 99}))
    with pytest.raises(ManifestError, match="version 99"):
        load_manifest(bad)
    good = json.loads(exported[1].read_text())
    good["model"]["input_names"] = [n if n != "tree_spans" else "tree_groups" for n in good["model"]["input_names"]]
    bad.write_text(json.dumps(good))  # a network that takes another webagent's inputs
    with pytest.raises(ManifestError, match="not this webagent's featurizer outputs"):
        load_manifest(bad)


def test_bad_policy_name_is_refused(tmp_path: Path) -> None:
    with pytest.raises(PolicyNameError):
        export_policy(NeuralPolicy(), "../escape", models_dir=tmp_path, policies_dir=tmp_path)


def test_export_keeps_only_what_its_goal_kind_decodes(tmp_path: Path) -> None:
    import onnxruntime

    torch.manual_seed(0)
    policy = NeuralPolicy()
    for kind, language in (("structured", False), ("language", True)):
        manifest = load_manifest(export_policy(policy, kind, models_dir=tmp_path, policies_dir=tmp_path, goal_kind=kind))
        graph = onnxruntime.InferenceSession(str(tmp_path / f"{kind}.onnx"), providers=["CPUExecutionProvider"])
        assert tuple(o.name for o in graph.get_outputs()) == manifest.model.output_names == \
            DECODE_OUTPUTS[language] + ("stop_logp",)  # and the stop head, which the runtime reads too
        assert manifest.model.stop_head and manifest.model.action_kinds == ACTION_KINDS
    full = onnx_bytes(policy.model)  # the default keeps every output, critic included
    assert [o.name for o in onnxruntime.InferenceSession(full).get_outputs()] == list(OUTPUT_NAMES)
    assert check_parity(policy.model, full).worst <= 1e-4
    with pytest.raises(ExportError, match="choose among"):
        onnx_bytes(policy.model, ("value", "logits"))


def test_parity_check_catches_a_different_network() -> None:
    torch.manual_seed(1)
    one, other = NeuralPolicy(), NeuralPolicy()
    with pytest.raises(ExportError, match="differ"):
        check_parity(other.model, onnx_bytes(one.model))


def _random_action(obs: Observation, rng: np.random.Generator) -> Click | Type:
    targets = obs.leaves()
    element = targets[int(rng.integers(len(targets)))]
    values = list(obs.goal.fields.values())
    if element.is_typeable and values:
        return Type(ref=element.ref, text=values[int(rng.integers(len(values)))])
    return Click(ref=element.ref)


async def _collect(browser, task: str, n: int, seed: int) -> list[Observation]:
    """``n`` real observations from a MiniWoB task, driven by uniformly random actions (new episode when done)."""
    rng, out = np.random.default_rng(seed), []
    async with await AsyncWebEnv.create(f"miniwob:{task}", browser=browser, max_steps=6) as env:
        episode = 0
        while len(out) < n:
            obs, _ = await env.reset(seed=seed * 1000 + episode)
            episode += 1
            done = False
            while not done and len(out) < n and obs.leaves():
                out.append(obs)
                obs, _, terminated, truncated, _ = await env.step(_random_action(obs, rng))
                done = terminated or truncated
    return out


@pytest.fixture(scope="module")
def real_observations(run, browser) -> list[Observation]:
    async def collect_all() -> list[list[Observation]]:
        return await asyncio.gather(*[_collect(browser, t, 36, i) for i, t in enumerate(PARITY_TASKS)])

    observations = [o for per_task in run(collect_all()) for o in per_task]
    if DEMOS.is_dir():  # real human demos too, where the shared data is present
        from webagent.demos import import_miniwob_file

        for task in PARITY_TASKS[:4]:
            for path in sorted((DEMOS / task).glob("*.json*"))[:3]:
                observations.extend(demo.observation for demo in import_miniwob_file(path).steps)
    return observations


@pytest.mark.browser
def test_onnx_matches_torch_on_real_observations(exported: tuple[NeuralPolicy, Path],
                                                 real_observations: list[Observation]) -> None:
    policy, manifest = exported
    onnx = OnnxPolicy.load(manifest)
    assert len(real_observations) >= 200
    assert len({o.url.split("/")[-1] for o in real_observations if o.url}) >= len(PARITY_TASKS)
    worst = 0.0
    for obs in real_observations:
        features = onnx.featurizer.featurize(obs)
        got = onnx.infer(features)
        with torch.no_grad():
            want = policy.model.run(to_tensors(collate([features])))
        assert tuple(got) == DECODE_OUTPUTS[features.is_language] + ("stop_logp",)  # only what the runtime reads
        for name in got:
            g, w = got[name], getattr(want, name)[0].numpy()
            assert g.shape == w.shape, name
            np.testing.assert_array_equal(np.isneginf(g), np.isneginf(w), err_msg=name)
            finite = np.isfinite(w)
            worst = max(worst, float(np.abs(g[finite] - w[finite]).max(initial=0.0)))
        # the greedy choice from each network's outputs (what NeuralActor and the runtime each do)
        torch_outputs = {name: getattr(want, name)[0].numpy() for name in got}
        assert decode_action(got, features)[0] == decode_action(torch_outputs, features)[0]
    for obs in real_observations[::25]:  # and the runtime's own path (featurize + fetch only decoding outputs)
        assert onnx.decide(obs).action == policy.start(obs.goal, np.random.default_rng(0)).act(obs)
    assert worst <= 1e-4, worst


def test_export_cli_writes_a_loadable_policy(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from webagent.cli.main import app

    torch.manual_seed(0)
    NeuralPolicy().save(tmp_path / "run" / "best.pt")
    (tmp_path / "run" / "summary.json").write_text(json.dumps({"task": "miniwob:login-user", "metrics": {"test": 0.9}}))
    args = ["export", str(tmp_path / "run"), "--name", "cli", "--models-dir", str(tmp_path / "models"),
            "--policies-dir", str(tmp_path / "policies"), "--max-steps", "7"]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 0, done.output
    manifest = load_manifest(tmp_path / "policies" / "cli.json")
    assert manifest.limits.max_steps == 7 and manifest.metrics == {"test": 0.9}
    assert manifest.provenance["task"] == "miniwob:login-user"
    assert OnnxPolicy.load(tmp_path / "policies" / "cli.json").manifest.name == "cli"
    missing = CliRunner().invoke(app, ["export", str(tmp_path / "nothing"), "--name", "x"])
    assert missing.exit_code != 0 and "neither a policy checkpoint" in missing.output


def _sharpened(factor: float) -> NeuralPolicy:
    """A network whose scores are ``factor`` times larger, as training makes them: log-probabilities of unlikely
    actions in the thousands, where float32 rounds ONNX Runtime's and torch's results apart by more than 1e-4."""
    torch.manual_seed(0)
    policy = NeuralPolicy(greedy=True)
    with torch.no_grad():
        for name, parameter in policy.model.named_parameters():
            if name.split(".")[0] in ("select_queries", "action_type", "value_queries", "head", "element_proj"):
                parameter.mul_(factor)
    return policy


def test_parity_judges_probabilities_and_actions_not_raw_log_probabilities(tmp_path: Path) -> None:
    """The reported failure: a trained policy stopped at 'ONNX outputs differ from torch by 3.05e-04 > 1e-04'.
    Its probabilities and greedy actions agree; that is what the check compares, with a tolerance that grows
    with the size of the log-probabilities."""
    import onnxruntime

    policy = _sharpened(30.0)
    graph = onnx_bytes(policy.model, DECODE_OUTPUTS[False])
    session = onnxruntime.InferenceSession(graph, providers=["CPUExecutionProvider"])
    features = policy.featurizer.featurize(synthetic_page(41))
    batch = collate([features])
    raw = dict(zip(DECODE_OUTPUTS[False], session.run(list(DECODE_OUTPUTS[False]), {k: batch[k] for k in batch})))
    with torch.no_grad():
        want = policy.model.run(to_tensors(batch))
    finite = np.isfinite(want.element_logp.numpy())
    assert np.abs(raw["element_logp"][finite] - want.element_logp.numpy()[finite]).max() > 1e-4  # the old test fails
    report = check_parity(policy.model, graph)
    assert report.worst <= report.worst_allowed and report.pages == 3
    manifest = export_policy(policy, "sharp", models_dir=tmp_path, policies_dir=tmp_path)
    assert "same greedy action" in load_manifest(manifest).provenance["parity"]


def test_parity_failures_say_what_differed(tmp_path: Path) -> None:
    torch.manual_seed(1)
    one, other = NeuralPolicy(), NeuralPolicy()
    with pytest.raises(ExportError, match=r"(ONNX picks .* and torch picks|ONNX probabilities .* differ) .*on the "
                                          r"synthetic page"):
        check_parity(other.model, onnx_bytes(one.model))
    broken = NeuralPolicy()  # a diverged run: NaN weights give NaN in both engines, which agree and are useless
    with torch.no_grad():
        broken.model.head.weight.fill_(float("nan"))
    with pytest.raises(ExportError, match="is NaN .* the network itself is broken"):
        check_parity(broken.model, onnx_bytes(broken.model))
    with pytest.raises(ExportError, match="NaN"):
        export_policy(broken, "broken", models_dir=tmp_path / "models", policies_dir=tmp_path / "policies")
    assert not (tmp_path / "models").exists() and not (tmp_path / "policies").exists()  # nothing half-written


@pytest.mark.browser
def test_parity_runs_on_real_observations(exported: tuple[NeuralPolicy, Path],
                                          real_observations: list[Observation]) -> None:
    policy, _ = exported
    report = check_parity(policy.model, onnx_bytes(policy.model, DECODE_OUTPUTS[False] + ("stop_logp",)),
                          real_observations)
    assert report.observations == 64 and report.pages == 3 + 64  # evenly spaced over all of them
    assert report.worst <= 1e-4


def test_export_cli_refuses_a_broken_network_and_keeps_the_checkpoint(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from webagent.cli.main import app

    torch.manual_seed(0)
    broken = NeuralPolicy()
    with torch.no_grad():
        broken.model.head.weight.fill_(float("nan"))
    checkpoint = broken.save(tmp_path / "run" / "best.pt")
    before = checkpoint.read_bytes()
    args = ["export", str(tmp_path / "run"), "--name", "broken", "--models-dir", str(tmp_path / "models"),
            "--policies-dir", str(tmp_path / "policies")]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 1 and "NaN" in done.output and "nothing was written" in done.output, done.output
    assert checkpoint.read_bytes() == before and not (tmp_path / "models").exists()
    too_many = CliRunner().invoke(app, [*args, "--max-steps", "5000"])
    assert too_many.exit_code == 2 and "--max-steps" in too_many.output
