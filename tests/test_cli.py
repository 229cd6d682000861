"""The ``webagent`` command line, run as a user runs it (a subprocess), on real files and a real browser."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
WEBMAIL_DEMOS = ROOT / "examples" / "webmail" / "demos"


def webagent(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "webagent.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def test_help_lists_every_command() -> None:
    out = webagent("--help").stdout
    for command in ("tasks", "doctor", "demos", "record", "workflows", "train", "eval", "export", "run"):
        assert command in out


def test_tasks_lists_the_miniwob_pages() -> None:
    names = json.loads(webagent("tasks", "--json").stdout)
    assert {"login-user", "click-checkboxes", "email-inbox-forward-nl", "flight.AA"} <= set(names)
    assert len(names) > 100


def test_doctor_finds_the_browser_and_opens_a_page() -> None:
    result = webagent("doctor")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "can_open_page" in result.stdout and "True" in result.stdout


def test_demos_validate_names_bad_files_and_keeps_the_good(tmp_path: Path) -> None:
    good = sorted(WEBMAIL_DEMOS.glob("*.json.gz"))[:2]
    for path in good:
        (tmp_path / path.name).write_bytes(path.read_bytes())
    (tmp_path / "truncated.json.gz").write_bytes(gzip.compress(b'{"schema_name": "webagent.demo"')[:20])
    (tmp_path / "broken.json").write_text("{not json")
    result = webagent("demos", "validate", str(tmp_path))
    assert result.returncode == 1
    assert "2 demos (2 successful)" in result.stdout and "2 bad files" in result.stdout
    assert "truncated.json.gz" in result.stdout and "broken.json" in result.stdout


def test_train_refuses_an_unknown_network_preset() -> None:
    result = webagent("train", "--demos", str(WEBMAIL_DEMOS), "--network", "huge")
    assert result.returncode == 2 and "--network must be one of narrow, wide, not 'huge'" in result.stderr


def test_train_refuses_an_unknown_utterance_key_setting() -> None:
    result = webagent("train", "--demos", str(WEBMAIL_DEMOS), "--utterance-keys", "glove")
    assert result.returncode == 2 and "--utterance-keys must be one of none, shape, not 'glove'" in result.stderr


def test_demos_show_summarises_goal_actions_and_outcome() -> None:
    out = webagent("demos", "show", str(WEBMAIL_DEMOS)).stdout
    assert "Forward" in out and "Click <button> 'Send'" in out and "reward 1 (success)" in out


@pytest.mark.skipif(not (Path(__file__).parents[2] / "shared" / "demos").is_dir(), reason="no shared demos")
def test_workflows_prints_the_papers_login_workflow() -> None:
    demos = Path(__file__).parents[2] / "shared" / "demos" / "miniwob" / "2017-10-16_second-turk" / "login-user"
    out = webagent("workflows", str(demos), "--limit", "1").stdout
    assert 'Type(Tag("input_text"),Field("username"))' in out
    assert 'Type(Tag("input_password"),Field("password"))' in out


def test_the_readme_main_job_forwards_bobs_message_without_torch() -> None:
    """``webagent run "Forward Bob's message to Alice"`` on the embedded default, with the shipped policy."""
    code = (
        "import sys\n"
        "from webagent.cli.main import app\n"
        "try:\n"
        "    app(['run', \"Forward Bob's message to Alice\"])\n"
        "except SystemExit as done:\n"
        "    code = done.code\n"
        "assert 'torch' not in sys.modules, 'webagent run imported torch'\n"
        "sys.exit(code)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "forwarded Bob's message to Alice" in result.stdout
    assert "Click" in result.stdout and "Type" in result.stdout


def test_run_with_a_policy_file_that_is_not_there_says_so(tmp_path: Path) -> None:
    result = webagent("run", "Forward Bob's message to Alice", "--policy", str(tmp_path / "nope.json"))
    assert result.returncode == 2
    assert "nope.json: no such policy manifest" in result.stderr and "Traceback" not in result.stderr


def test_eval_runs_an_exported_policy_through_onnx() -> None:
    forward = ROOT / "examples" / "webmail" / "forward.json"
    result = webagent("eval", "policies/webmail.json", "--task", f"site:{forward}", "--episodes", "6", "--workers",
                      "2", "--json", timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["episodes"] == 6 and report["success_rate"] >= 0.8


def test_run_on_a_miniwob_task_uses_its_own_instruction_and_shipped_policy() -> None:
    result = webagent("run", "--task", "miniwob:email-inbox-forward-nl", "--seed", "7")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "policy miniwob-email-inbox-forward-nl (language goals)" in result.stdout
    assert "Give Othilie the message you received from Sarette" in result.stdout
    assert "MiniWoB reward +1" in result.stdout


def test_train_resume_without_a_checkpoint_is_an_error_and_deletes_nothing(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "metrics.jsonl").write_text('{"kind": "step", "step": 1}\n')
    result = webagent("train", "--demos", str(ROOT / "tests" / "fixtures" / "demos" / "login-user"), "--resume",
                      "--out", str(run_dir), "--minutes", "0.1", "--workers", "1", "--test-episodes", "0")
    assert result.returncode == 1, result.stdout + result.stderr
    assert "no checkpoint to resume from" in result.stdout and "Traceback" not in result.stderr
    assert (run_dir / "metrics.jsonl").read_text() == '{"kind": "step", "step": 1}\n'
    assert sorted(p.name for p in run_dir.iterdir()) == ["metrics.jsonl"]


def test_a_failed_export_after_training_keeps_the_run_and_says_how_to_export_again(tmp_path: Path) -> None:
    """Training finished but its network does not survive the ONNX check (here: NaN weights, a diverged run):
    the run folder is left as it was, the message says what differed and how to export again, exit status 1."""
    import torch
    import typer

    from webagent.cli.train import console, export_run
    from webagent.policies.neural_policy import NeuralPolicy
    from webagent.training.demo_source import select_demos
    from webagent.training.wge import Counters, TrainConfig, TrainResult
    from webagent.workflows.induction import induce_lattice
    from webagent.workflows.policy import WorkflowPolicy

    torch.manual_seed(0)
    network = NeuralPolicy(greedy=True)
    with torch.no_grad():
        network.model.head.weight.fill_(float("nan"))
    network.save(tmp_path / "policy.pt")
    (tmp_path / "summary.json").write_text("{}")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    demos = select_demos(ROOT / "tests" / "fixtures" / "demos" / "login-user").demos
    result = TrainResult(TrainConfig(task="miniwob:login-user"), network,
                         WorkflowPolicy([induce_lattice(d) for d in demos]), Counters(), None, tmp_path, 6)
    with console.capture() as shown, pytest.raises(typer.Exit) as exited:
        export_run(result, "login-user", {}, [s.observation for d in demos for s in d.steps])
    message = " ".join(shown.get().split())
    assert exited.value.exit_code == 1
    assert "the trained policy was not exported: output type_logp on the synthetic page" in message
    assert "is NaN" in message and "nothing of it is lost" in message
    assert f"webagent export {tmp_path} --name login-user --models-dir {tmp_path / 'models'}" in message
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing written, nothing removed
