"""TrainConfig holds every setting of a run, nested as the layers take them, and the CLI derives its options,
its defaults and ``--set`` from it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from webagent.policies.domnet_config import DOMnetConfig
from webagent.policies.featurizer_config import FeaturizerConfig
from webagent.training.config import SeedConfig, TrainConfig, TrainError, with_settings
from webagent.workflows.induction_config import InductionConfig, WorkflowPolicyConfig

REPO = Path(__file__).resolve().parents[1]


def test_the_nested_configs_are_the_layers_own() -> None:
    config = TrainConfig(task="miniwob:click-button")
    assert config.induction == InductionConfig() and config.workflow == WorkflowPolicyConfig()
    assert config.featurizer == FeaturizerConfig(goal_view="auto") and config.network == DOMnetConfig()
    assert config.seeds == SeedConfig()
    assert TrainConfig.model_validate(json.loads(config.model_dump_json())) == config  # a checkpoint's round trip


def test_settings_reach_nested_fields_and_name_what_is_wrong() -> None:
    config = with_settings(TrainConfig(task="miniwob:click-button"),
                           ["induction.size_prior=0", "workflow.learning_rate=0.5", "seeds.test0=7",
                            "featurizer.goal_view=language", "max_steps=null", "replay_batch=9"])
    assert (config.induction.size_prior, config.workflow.learning_rate, config.seeds.test0) == (0.0, 0.5, 7)
    assert (config.featurizer.goal_view, config.max_steps, config.replay_batch) == ("language", None, 9)
    for bad, says in [("induction.nope=1", "induction.nope: no such setting"),
                      ("replay_batch.x=1", "replay_batch is not a nested config"),
                      ("workflow.learning_rate=-1", "setting workflow.learning_rate"),
                      ("featurizer.goal_view=braille", "setting featurizer.goal_view"),
                      ("size_prior", "write KEY=VALUE")]:
        with pytest.raises(TrainError, match=says):
            with_settings(config, [bad])


def test_the_cli_prints_the_config_it_would_train_with() -> None:
    out = subprocess.run([sys.executable, "-m", "webagent.cli.main", "train", "--demos",
                          str(REPO / "examples" / "webmail" / "demos"), "--neural-goal", "language",
                          "--read-instruction", "--set", "induction.max_candidates=20", "--print-config"],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    config = TrainConfig.model_validate_json(out.stdout)
    assert config.task == "site:examples/webmail/task.json"  # the demos name their task
    assert config.featurizer.goal_view == "language" and config.network.read_instruction
    assert config.induction.max_candidates == 20
    bad = subprocess.run([sys.executable, "-m", "webagent.cli.main", "train", "--demos",
                          str(REPO / "examples" / "webmail" / "demos"), "--set", "induction.bogus=1"],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert bad.returncode == 1 and "induction.bogus: no such setting" in bad.stdout + bad.stderr


@pytest.mark.browser
def test_a_task_whose_test_goals_carry_no_fields_trains_on_words(run) -> None:
    from webagent.training.task_probe import resolve_goal_view

    def view(task: str, mode: str = "wge", given: str = "auto") -> str:
        config = TrainConfig(task=task, mode=mode, featurizer=FeaturizerConfig(goal_view=given))  # type: ignore[arg-type]
        return run(resolve_goal_view(config)).featurizer.goal_view

    assert TrainConfig(task="miniwob:login-user").featurizer.goal_view == "auto"  # a run's default
    assert view("miniwob:email-inbox-nl-turk") == "language"  # "important email in primary inbox are from ..."
    assert view("miniwob:login-user") == "as_given"  # {username, password} in test mode too
    assert view("miniwob:email-inbox-nl-turk", given="as_given") == "as_given"  # a user's choice stands
    with pytest.raises(Exception, match="goal_view 'auto'"):
        from webagent.policies.featurize import Featurizer

        Featurizer(FeaturizerConfig(goal_view="auto"))


SHARED = Path(__file__).resolve().parents[2] / "shared" / "demos" / "miniwob" / "2017-10-16_second-turk"


@pytest.mark.browser
@pytest.mark.skipif(not SHARED.is_dir(), reason="needs the human demos in ../shared")
def test_goal_kinds_no_demo_shows_are_named(run) -> None:
    from webagent.training.demo_source import select_demos
    from webagent.training.task_probe import uncovered_goal_kinds

    one = select_demos(SHARED / "email-inbox", limit=1, min_reward=1.0).demos
    kinds, uncovered = run(uncovered_goal_kinds("miniwob:email-inbox", one))
    assert sorted(kinds) == ["task=delete", "task=forward", "task=reply", "task=star"]  # names and messages are slots
    assert len(uncovered) == 3 and f"task={one[0].goal.fields['task']}" not in uncovered
    login = select_demos(REPO / "tests" / "fixtures" / "demos" / "login-user").demos
    assert run(uncovered_goal_kinds("miniwob:login-user", login)) == (["password,username"], [])


def test_validation_counts_a_success_only_where_the_stop_came_on_time_for_apps_without_a_done_signal() -> None:
    from webagent.training.evaluate import EvalResult, TerminationReport
    from webagent.training.wge import selection_score

    stops = TerminationReport(done_episodes=8, exact=5, early=2, late=1, undone_episodes=2)
    result = EvalResult.from_outcomes([True] * 8 + [False] * 2, [1.0] * 8 + [-1.0] * 2, "t", "test", 0, 1.0, stops)
    site, miniwob = TrainConfig(task="site:examples/todomvc/todomvc.json"), TrainConfig(task="miniwob:click-button")
    assert selection_score(site, result) == 0.5  # 5 of 10 episodes done and stopped there
    assert selection_score(miniwob, result) == 0.8  # its pages end their own episodes: task success
    assert selection_score(site.model_copy(update={"select_by": "success"}), result) == 0.8
    assert selection_score(miniwob.model_copy(update={"select_by": "stopped"}), result) == 0.5
    no_stop_head = result.model_copy(update={"termination": None})
    assert selection_score(site, no_stop_head) == 0.8


def test_validation_counts_partial_rewards_as_partial_credit() -> None:
    """flight.Alaska pays the fraction of the form filled in right: 50 validation episodes that all earned
    something are 1.0 as a success rate, and training stopped there at a mean reward of 0.77. Validation scores
    each win at its reward up to 1, so that is 0.885 and training goes on; a win worth 1 scores as before."""
    from webagent.training.evaluate import EvalResult
    from webagent.training.wge import selection_score

    alaska = TrainConfig(task="miniwob:flight.Alaska-auto")
    partial = EvalResult.from_outcomes([True] * 4, [1.0, 1.0, 6 / 7, 5 / 7], "t", "test", 0, 1.0)
    assert partial.success_rate == 1.0 and abs(selection_score(alaska, partial) - (2 + 11 / 7) / 4) < 1e-9
    assert selection_score(alaska, partial) < alaska.early_stop_success
    binary = EvalResult.from_outcomes([True, True, False], [1.0, 1.0, -1.0], "t", "test", 0, 1.0)
    assert selection_score(alaska, binary) == binary.success_rate == 2 / 3
