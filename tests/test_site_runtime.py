"""``webagent run`` / ``AsyncAgent.run`` with a site spec: the spec's set-up for the goal runs first (the todos it
needs are entered), its fields come from the words, and its success predicate is the run's check. An untrained
exported policy stands in for a trained one: what is checked is everything around its choices."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from webagent.browser import AsyncBrowserPage
from webagent.export import export_policy
from webagent.policies.neural_policy import NeuralPolicy
from webagent.runtime import AsyncAgent
from webagent.tasks.provision import load_or_skip
from webagent.tasks.site import _server_for

SPEC = Path(__file__).parents[1] / "examples" / "todomvc" / "todomvc.json"
# The titles on the page, on implementations with list rows and no shadow roots (the ones these tests use).
TITLES_JS = "() => Array.from(document.querySelectorAll('#todo-list li label, .todo-list li label'), (l) => l.textContent.trim())"
UNMET = ("step_limit", "time_limit", "action_failed")


@pytest.fixture(scope="module")
def policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("policies")
    export_policy(NeuralPolicy(), "todomvc-untrained", models_dir=root / "models", policies_dir=root / "policies",
                  goal_kind="structured")
    return root / "policies" / "todomvc-untrained.json"


@pytest.fixture(scope="module")
def spec():
    return load_or_skip(SPEC)


def test_a_run_on_a_site_sets_up_the_goal_and_parses_its_fields(run, page: AsyncBrowserPage, policy: Path, spec) -> None:
    agent = AsyncAgent.load(policy)
    result = run(agent.run("Delete 'buy milk'", page, site=f"{SPEC}#vanillajs", dry_run=True, check_goal=False))
    assert result.goal.fields == {"kind": "delete", "title": "buy milk"}
    assert result.stop == "dry_run" and result.start_url.endswith("/examples/vanillajs/index.html")
    titles = run(page.evaluate(TITLES_JS))
    assert "buy milk" in titles and 2 <= len(titles) <= 5  # the goal's todo and its distractors


def test_the_sites_predicate_is_the_runs_success_check(run, page: AsyncBrowserPage, policy: Path, spec) -> None:
    url = _server_for(spec.root).base_url + "examples/react/index.html"  # an implementation at a URL of its own
    agent = AsyncAgent.load(policy)
    result = run(agent.run("Complete 'feed the cat'", page, site=SPEC, url=url, max_steps=1, check_goal=False))
    assert result.goal.fields == {"kind": "complete", "title": "feed the cat"}
    assert result.start_url == url and "feed the cat" in run(page.evaluate(TITLES_JS))
    assert isinstance(result.success, bool) or result.stop not in UNMET, result  # a check existed: not "unknown"
    if result.stop == "success":
        assert run(page.evaluate("() => document.querySelector('.todo-list li.completed label, "
                                 "#todo-list li.completed label').textContent")) == "feed the cat"


def test_words_no_phrasing_matches_are_refused_before_any_step(run, page: AsyncBrowserPage, policy: Path, spec) -> None:
    from webagent.tasks.site_goals import SiteGoalError

    agent = AsyncAgent.load(policy)
    with pytest.raises(SiteGoalError, match="none of its goals"):
        run(agent.run("Order a pizza", page, site=f"{SPEC}#vanillajs", check_goal=False))


def test_webagent_run_with_a_site(policy: Path, spec) -> None:
    from typer.testing import CliRunner

    from webagent.cli.main import app

    url = _server_for(spec.root).base_url + "examples/vue/index.html"
    result = CliRunner().invoke(app, ["run", "Mark 'pay the rent' as completed", "--site", str(SPEC), "--url", url,
                                      "--policy", str(policy), "--no-goal-check", "--max-steps", "2"])
    assert result.exit_code in (0, 1), result.output  # success or not, never an error
    assert "after" in result.output and "steps" in result.output, result.output
    refused = CliRunner().invoke(app, ["run", "x", "--site", str(SPEC), "--success", "true", "--policy", str(policy)])
    assert refused.exit_code == 2 and "own task and success check" in refused.output


def test_on_the_site_a_goal_is_grounded_by_the_fields_the_spec_parses(run, page: AsyncBrowserPage, spec) -> None:
    """A phrasing training never used is refused on a bare URL, where its words are all the runtime has, and
    taken on the site, whose spec parses it into a kind and title of the policy's training goals."""
    from webagent.core.goal import Goal
    from webagent.runtime.episode import check_goal
    from webagent.runtime.errors import GoalRefusedError
    from webagent.runtime.goals import ParsedGoal

    agent = AsyncAgent.load(Path(__file__).parents[1] / "policies" / "todomvc.json")  # the shipped policy
    words = "Reword 'buy fresh bread' as 'sort old photos'"  # a test phrasing, with test titles
    with pytest.raises(GoalRefusedError, match="unlike the goals"):
        check_goal(Goal(utterance=words), agent.policy, can_parse=False)
    result = run(agent.run(words, page, site=f"{SPEC}#vanillajs", dry_run=True))
    assert result.stop == "dry_run"
    assert result.goal.utterance == words and not result.goal.fields  # the network still reads the words
    with pytest.raises(GoalRefusedError, match="fields"):  # fields no training goal had are refused
        check_goal(Goal(utterance=words), agent.policy, can_parse=True,
                   parsed=ParsedGoal({"kind": "rename", "colour": "red"}, ("kind",)))
    with pytest.raises(GoalRefusedError, match="none of the trained"):  # a kind it was not trained on
        check_goal(Goal(utterance=words), agent.policy, can_parse=True,
                   parsed=ParsedGoal({"kind": "archive", "title": "buy fresh bread"}, ("kind",)))
