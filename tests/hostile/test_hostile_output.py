"""What webagent prints cannot be styled or steered by a page or a goal: rich markup in their text is printed as
text, and control characters (terminal escape sequences, bells, bidirectional overrides) are shown as escapes.
The JSON step log keeps the text exactly as it was (JSON escapes it)."""

from __future__ import annotations

import json
from io import StringIO
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from webagent.core import Click, Goal, Type
from webagent.runtime import RunResult, StepRecord, StepTimings
from webagent.runtime.log import StepLog

REPO = Path(__file__).parents[2]
HOSTILE = "[/dim] [bold red]x[/bold red] [link=file:///etc/passwd]y[/link] \x1b[2J\x1b[31mRED\x1b[0m \x07\x08\u202e!"
TERMINAL_CONTROLS = "\x1b\x07\x08\u202e"


def _record(index: int, action, text: str) -> StepRecord:
    return StepRecord(index=index, action=action, target_tag="button", target_text=text, url="http://127.0.0.1/",
                      acted=True, timings=StepTimings(observe_ms=1, featurize_ms=1, infer_ms=1, act_ms=1))


def test_the_step_log_prints_page_and_goal_text_as_text(tmp_path: Path) -> None:
    out = StringIO()
    log = StepLog(Console(file=out, width=400), tmp_path / "run.jsonl")
    log.step(_record(0, Click(ref=3), HOSTILE))  # a page's text
    log.step(_record(1, Type(ref=4, text="[/bold] hi \x1b]0;owned\x07"), "to"))  # a goal's text, typed
    result = RunResult(policy="[/bold]p", goal=Goal(utterance="x"), success=False, stop="action_failed",
                       reason=f"Click(3) on http://127.0.0.1/: {HOSTILE}", steps=())
    log.end(result)
    text = out.getvalue()
    assert "[/dim] [bold red]x[/bold red] [link=file:///etc/passwd]y[/link]" in text  # the markup, as text
    assert "[/bold] hi" in text and text.count("\\x1b[2J") == 2
    assert not any(ch in text for ch in TERMINAL_CONTROLS), repr(text)
    lines = [json.loads(line) for line in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert lines[0]["target_text"] == HOSTILE and lines[-1]["reason"].endswith(HOSTILE)


@pytest.mark.browser
def test_run_cli_prints_a_goal_with_markup_as_text(tmp_path: Path) -> None:
    from webagent.runtime.cli import run_cli

    out = StringIO()
    goal = "Forward Bob's message to [/bold]Alice[/dim]"
    result = run_cli(goal, REPO / "policies" / "webmail.json", task="site:" + str(REPO / "examples/webmail/task.json"),
                     dry_run=True, console=Console(file=out, width=400))
    text = out.getvalue()
    assert f"goal: {goal}" in text, text
    assert result.stop == "dry_run"


def test_the_cli_error_message_shows_control_characters_as_escapes(tmp_path: Path) -> None:
    from webagent.cli.main import app

    missing = tmp_path / "no\x1b[2Jsuch\u202epolicy.json"
    result = CliRunner().invoke(app, ["run", "Forward Bob's message to Alice", "--url", "http://127.0.0.1:9/",
                                      "--policy", str(missing)])
    output = result.output + (result.stderr if result.stderr_bytes is not None else "")
    assert result.exit_code == 2, output
    assert "no\\x1b[2Jsuch\\u202epolicy.json" in output and not any(ch in output for ch in TERMINAL_CONTROLS)
