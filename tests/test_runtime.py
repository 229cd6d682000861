"""The torch-free runtime: load checks, goal checks, safety limits, run outputs, every page kind, no torch."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import onnx
import pytest
import torch

from webagent.browser import AsyncBrowserPage
from webagent.core import ELEMENT_ACTIONS, Goal, Type
from webagent.export import export_policy
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.manifest import ManifestError, sha256_of
from webagent.policies.action_coding import CLICK
from webagent.policies.neural_policy import NeuralPolicy
from webagent.runtime import (
    AsyncAgent,
    GoalNotSupportedError,
    ModelIntegrityError,
    ModelLoadError,
    ModelMissingError,
    RunResult,
    UnsafeActionError,
)
from webagent.runtime.episode import check_typed_text
from webagent.tasks import AsyncWebEnv
from webagent.tasks.server import StaticServer

REPO = Path(__file__).parents[1]

# Counts every input event the page receives, so a test can prove nothing was acted on.
FORM_HTML = """<!doctype html><html><body>
<div id="wrap"><label for="u">Username</label> <input id="u" type="text">
<button id="go" onclick="document.title='sent:'+document.getElementById('u').value">Submit</button>
<span id="note">Type a name and submit</span></div>
<script>window.__events = 0;
for (const kind of ['mousedown', 'keydown', 'click', 'input']) document.addEventListener(kind, () => window.__events++, true);
</script></body></html>"""
LINK_HTML = '<!doctype html><html><body><a id="away" href="{href}">Continue to the other site</a></body></html>'
STATE_JS = "() => [window.__events, document.getElementById('u').value, document.title, location.href]"


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("policies")
    for name, kind in (("structured", "structured"), ("language", "language")):
        policy = NeuralPolicy()
        with torch.no_grad():  # an untrained network whose kind of action is a click: the tests below follow links
            policy.model.action_type.bias[CLICK] += 10.0
        export_policy(policy, name, models_dir=root / "models", policies_dir=root / "policies", goal_kind=kind)
    return root


@pytest.fixture(scope="module")
def agent(policy_dir: Path) -> AsyncAgent:
    return AsyncAgent.load(policy_dir / "policies" / "structured.json")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("site")
    (root / "form.html").write_text(FORM_HTML)
    server = StaticServer(root)
    (root / "link.html").write_text(LINK_HTML.format(href=f"http://localhost:{server.port}/form.html"))
    yield server
    server.close()


def _copy_policy(policy_dir: Path, tmp_path: Path) -> tuple[Path, Path]:
    for sub in ("models", "policies"):
        shutil.copytree(policy_dir / sub, tmp_path / sub)
    return tmp_path / "policies" / "structured.json", tmp_path / "models" / "structured.onnx"


def test_load_errors_are_typed_and_name_the_file(policy_dir: Path, tmp_path: Path) -> None:
    manifest, model = _copy_policy(policy_dir, tmp_path)
    data = json.loads(manifest.read_text())

    manifest.write_text(json.dumps({**data, "model": {**data["model"], "sha256": "0" * 64}}))
    with pytest.raises(ModelIntegrityError, match="structured.onnx: sha256 .* does not match"):
        AsyncAgent.load(manifest)

    manifest.write_text(json.dumps(data))
    model.write_bytes(model.read_bytes()[: 4096])  # truncated: corrupt, and its sha256 now matches nothing
    with pytest.raises(ModelIntegrityError):
        AsyncAgent.load(manifest)
    data["model"]["sha256"] = sha256_of(model)  # a manifest that vouches for the corrupt file
    manifest.write_text(json.dumps(data))
    with pytest.raises(ModelLoadError, match="ONNX Runtime cannot load it"):
        AsyncAgent.load(manifest)

    # a structured policy's graph (no span head) under a manifest that says it takes language goals
    relabelled, _ = _copy_policy(policy_dir, tmp_path / "relabelled")
    relabelled.write_text(json.dumps({**json.loads(relabelled.read_text()), "goal_kind": "language"}))
    with pytest.raises(ModelLoadError, match=r"structured.onnx: the graph lacks \['span_logp'\], which a policy for language"):
        AsyncAgent.load(relabelled)

    # a graph from a newer webagent, whose goal matching has a channel this one does not compute
    newer, newer_model = _copy_policy(policy_dir, tmp_path / "newer")
    graph = onnx.load(newer_model)
    next(i for i in graph.graph.input if i.name == "match").type.tensor_type.shape.dim[3].dim_value = len(MATCH_CHANNELS) + 1
    onnx.save(graph, newer_model)
    newer.write_text(json.dumps({**data, "model": {**data["model"], "sha256": sha256_of(newer_model)}}))
    with pytest.raises(ModelLoadError, match=f"the graph takes {len(MATCH_CHANNELS) + 1} goal-match channels and this webagent computes "
                                             f"{len(MATCH_CHANNELS)} .* exported by a newer webagent"):
        AsyncAgent.load(newer)

    model.unlink()
    with pytest.raises(ModelMissingError, match="does not exist"):
        AsyncAgent.load(manifest)
    with pytest.raises(ManifestError, match="no such policy manifest"):
        AsyncAgent.load(tmp_path / "nothing.json")


@pytest.mark.browser
def test_a_graph_from_an_older_webagent_reads_the_match_channels_it_knows(run, browser) -> None:
    """The shipped MiniWoB policy is a DOMnet 2 graph: three goal-match channels, no WordNet. Channels are only
    ever appended, so it gets the first three of ours and still solves its task."""
    agent = AsyncAgent.load(REPO / "policies" / "miniwob-email-inbox-forward-nl.json")
    assert agent.policy.match_width == 3 < len(MATCH_CHANNELS)
    assert agent.policy.featurizer.config.synonyms == "none"

    async def solve() -> list[bool]:
        async with await AsyncWebEnv.create("miniwob:email-inbox-forward-nl", browser=browser) as env:
            outcomes = []
            for seed in range(3):
                obs, _ = await env.reset(seed=seed)
                outcomes.append((await agent.run(obs.goal, env.page, task=env.task, max_steps=8)).success)
            return outcomes

    assert run(solve()) == [True, True, True]  # greedy and seeded: the same outcome every run


@pytest.mark.browser
def test_unusable_goals_and_policies_act_on_nothing(run, page: AsyncBrowserPage, agent: AsyncAgent, policy_dir: Path,
                                                    site: StaticServer, tmp_path: Path) -> None:
    run(page.goto(site.base_url + "form.html"))
    before = run(page.evaluate(STATE_JS))
    too_long = " ".join(["word"] * 100)  # 100 utterance tokens > max_goal_units=64
    language = AsyncAgent.load(policy_dir / "policies" / "language.json")
    cases = [
        (agent, "Type bob and submit", "no field parser"),  # structured policy, language goal, no parser
        (agent, "   ", "goal is empty"),
        (language, Goal(fields={"username": "bob"}), "has no utterance"),
        (language, too_long, "max_goal_units"),
    ]
    for who, goal, message in cases:
        with pytest.raises(GoalNotSupportedError, match=message):
            run(who.run(goal, page))
    with pytest.raises(GoalNotSupportedError, match="found none"):  # a parser that finds no fields
        run(agent.run("Type bob", page, fields="null"))
    manifest, model = _copy_policy(policy_dir, tmp_path)
    model.write_bytes(b"not an onnx graph")
    for bad in (manifest, tmp_path / "absent.json"):
        with pytest.raises((ModelIntegrityError, ManifestError)):
            AsyncAgent.load(bad)
    assert run(page.evaluate(STATE_JS)) == before  # no event reached the page, nothing typed, no navigation


@pytest.mark.browser
def test_dry_run_reports_the_action_and_leaves_the_page_alone(run, page: AsyncBrowserPage, agent: AsyncAgent,
                                                               site: StaticServer) -> None:
    run(page.goto(site.base_url + "form.html"))
    before = run(page.evaluate(STATE_JS))
    result = run(agent.run({"username": "bob"}, page, dry_run=True))
    assert isinstance(result, RunResult) and result.stop == "dry_run"
    assert len(result.steps) == 1 and not result.steps[0].acted
    assert isinstance(result.steps[0].action, ELEMENT_ACTIONS) and result.steps[0].target_tag  # any kind DOMnet has
    assert run(page.evaluate(STATE_JS)) == before


@pytest.mark.browser
def test_real_run_outputs_and_safety_limits(run, page: AsyncBrowserPage, agent: AsyncAgent, site: StaticServer,
                                            tmp_path: Path) -> None:
    url = site.base_url + "form.html"
    result = run(agent.run({"username": "bob"}, page.raw, url=url, max_steps=3, log=tmp_path / "run.jsonl",
                            trace=tmp_path / "trace.zip", screenshots=tmp_path / "shots",
                            success="document.title.startsWith('sent:')"))  # a raw Playwright async Page
    assert result.stop in {"success", "step_limit", "no_progress", "policy_ended"}, result.reason
    assert 1 <= len(result.steps) <= 3 and all(s.acted for s in result.steps)
    assert result.success is (result.stop == "success") or result.stop in {"no_progress", "policy_ended"}
    for step in result.steps:
        assert step.timings.infer_ms > 0 and step.timings.observe_ms > 0 and Path(step.screenshot).stat().st_size
        if isinstance(step.action, Type):
            assert step.action.text == "bob"  # the only text a policy may type is the goal's
    assert run(page.evaluate("() => window.__events")) > 0  # the actions were real input events
    lines = [json.loads(line) for line in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert [line["event"] for line in lines] == ["step"] * len(result.steps) + ["result"]
    assert lines[-1]["stop"] == result.stop and (tmp_path / "trace.zip").stat().st_size > 1000


@pytest.mark.browser
def test_leaving_the_start_origin_stops_the_run(run, page: AsyncBrowserPage, agent: AsyncAgent, site: StaticServer) -> None:
    # The page's only target is a link to http://localhost:PORT, another origin than http://127.0.0.1:PORT.
    start = site.base_url + "link.html"
    stopped = run(agent.run({"username": "bob"}, page, url=start))
    assert stopped.stop == "left_origin" and len(stopped.steps) == 1 and "localhost" in stopped.end_url
    allowed = run(agent.run({"username": "bob"}, page, url=start, allowed_origins=(f"http://localhost:{site.port}",),
                             max_steps=2))
    assert allowed.stop != "left_origin" and len(allowed.steps) >= 2


def test_typed_text_must_come_from_the_goal() -> None:
    goal = Goal(utterance="Log in as bob", fields={"username": "bob"})
    check_typed_text(Type(ref=3, text="bob"), goal)
    check_typed_text(Type(ref=3, text="Log in"), goal)  # a span of the utterance
    with pytest.raises(UnsafeActionError, match="not part of the goal"):
        check_typed_text(Type(ref=3, text="rm -rf /"), goal)


@pytest.mark.browser
def test_runs_end_on_miniwob_and_site_task_outcomes(run, browser, agent: AsyncAgent) -> None:
    async def episodes() -> list[RunResult]:
        results = []
        for spec in ("miniwob:click-button", "site:" + str(REPO / "examples/webmail/task.json")):
            async with await AsyncWebEnv.create(spec, browser=browser) as env:
                obs, _ = await env.reset(seed=3)
                results.append(await agent.run(obs.goal, env.page, task=env.task, max_steps=12, max_repeats=3))
        return results

    for result in run(episodes()):
        # a random network rarely succeeds; what matters is that the task's own outcome ends the run
        assert result.stop in {"success", "failure", "no_progress", "step_limit", "policy_ended"}, result.reason
        if result.stop in {"success", "failure"}:
            assert result.success is (result.stop == "success") and result.reason


@pytest.mark.browser
def test_the_runtime_never_imports_torch(policy_dir: Path, site: StaticServer, tmp_path: Path) -> None:
    script = textwrap.dedent(f"""
        import sys
        from playwright.sync_api import sync_playwright
        import webagent
        from webagent.browser import LAUNCH_ARGS, find_browser
        agent = webagent.Agent.load({str(policy_dir / "policies" / "structured.json")!r})
        url = {site.base_url + "form.html"!r}
        dry = agent.run({{"username": "bob"}}, url=url, dry_run=True)  # its own browser
        assert dry.stop == "dry_run" and len(dry.steps) == 1, dry
        with sync_playwright() as p:  # a user's Playwright sync Page
            browser = p.chromium.launch(executable_path=find_browser().executable_path, args=list(LAUNCH_ARGS))
            page = browser.new_page()
            real = agent.run({{"username": "bob"}}, page, url=url, max_steps=3)
            assert real.steps and all(s.acted for s in real.steps), real
            assert page.evaluate("() => window.__events") > 0
            browser.close()
        assert "torch" not in sys.modules, "the runtime imported torch"
        print("OK", real.stop, len(real.steps))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("OK")


def test_import_webagent_stays_light() -> None:
    code = "import sys, webagent; assert 'torch' not in sys.modules and 'onnxruntime' not in sys.modules; " \
           "assert webagent.RunResult.__name__ == 'RunResult'; assert 'torch' not in sys.modules; print('OK')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert done.returncode == 0 and done.stdout.strip() == "OK", done.stderr[-2000:]


@pytest.mark.browser
def test_run_cli_prints_actions_and_the_outcome(policy_dir: Path) -> None:
    from io import StringIO

    from rich.console import Console

    from webagent.runtime.cli import run_cli

    out = StringIO()
    result = run_cli("Forward the email from Bob to Alice", policy_dir / "policies" / "structured.json",
                     task="site:" + str(REPO / "examples/webmail/task.json"), max_steps=3,
                     console=Console(file=out, width=200))
    text = out.getvalue()
    assert result.goal.fields, "the site's parse_goal should have turned the utterance into fields"
    assert "goal:" in text and f"({result.stop})" in text
    assert text.count(" did ") == len(result.steps) >= 1
