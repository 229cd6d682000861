"""Core types: JSON round-trip, JSON Schema, and clear errors for invalid goals and actions."""

import json

import pytest
from pydantic import ValidationError

from webagent.core import (
    Click,
    DOMElement,
    Episode,
    EpisodeStep,
    Goal,
    InvalidActionError,
    Observation,
    Terminate,
    Type,
    action_adapter,
    validate_action,
)
from webagent.core.goal import tokenize


def _obs() -> Observation:
    goal = Goal(utterance="Forward Bob's message to Alice", fields={"task": "forward", "by": "Bob", "to": "Alice"})
    return Observation(
        goal=goal,
        url="http://127.0.0.1/inbox",
        step=2,
        elements=(
            DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=160, height=210),
            DOMElement(ref=2, parent=1, tag="input_text", value="hi", depth=2, left=5, top=5, width=100, height=20),
            DOMElement(ref=3, parent=1, tag="button", text="Send", classes=("btn", "primary"), depth=2),
            DOMElement(ref=-1, parent=1, tag="t", text="Bob", depth=2),
        ),
    )


def test_goal_keeps_field_order_and_kind() -> None:
    goal = Goal(fields={"task": "forward", "by": "Bob", "to": "Alice"})
    assert list(goal.fields) == ["task", "by", "to"]
    assert goal.kind == "structured"
    assert Goal(utterance="Forward Bob's message").kind == "language"
    assert Goal.model_validate_json(goal.model_dump_json()) == goal


def test_empty_goal_is_rejected() -> None:
    with pytest.raises(ValidationError, match="utterance or at least one field"):
        Goal(utterance="  ")


def test_tokenizer_splits_words_and_punctuation() -> None:
    assert tokenize("Forward Bob's message!") == ["forward", "bob", "'", "s", "message", "!"]


def test_observation_and_episode_round_trip_through_json() -> None:
    obs = _obs()
    again = Observation.model_validate_json(obs.model_dump_json())
    assert again == obs
    assert again.element(3).classes == ("btn", "primary")
    assert [e.ref for e in obs.leaves()] == [2, 3]  # the body is not a leaf, the text pseudo-element is no target
    episode = Episode(
        task="miniwob:email-inbox",
        goal=obs.goal,
        steps=(EpisodeStep(observation=obs, action=Type(ref=2, text="Alice")),),
        reward=1.0,
        seed=7,
    )
    assert Episode.model_validate_json(episode.model_dump_json()) == episode
    assert episode.success and episode.actions == [Type(ref=2, text="Alice")]


def test_actions_are_a_discriminated_union() -> None:
    assert action_adapter.validate_python({"kind": "click", "ref": 4}) == Click(ref=4)
    assert action_adapter.validate_json('{"kind": "terminate"}') == Terminate()
    with pytest.raises(ValidationError):
        action_adapter.validate_python({"kind": "scroll", "ref": 4})


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (Click(ref=99), "no element with ref 99"),
        (Type(ref=3, text="x"), "does not accept typed text"),
        (Click(ref=-1), "text pseudo-element"),
    ],
)
def test_invalid_actions_fail_clearly(action, message: str) -> None:
    with pytest.raises(InvalidActionError, match=message):
        validate_action(action, _obs())


def test_valid_actions_pass() -> None:
    obs = _obs()
    for action in (Click(ref=3), Type(ref=2, text="Alice"), Terminate()):
        validate_action(action, obs)


@pytest.mark.parametrize("model", [Goal, DOMElement, Observation, Episode, Click, Type, Terminate])
def test_every_type_has_a_json_schema(model) -> None:
    schema = model.model_json_schema()
    assert schema["type"] == "object"
    assert "properties" in schema
    json.dumps(schema)


def test_action_union_schema_names_every_kind() -> None:
    schema = json.dumps(action_adapter.json_schema())
    for kind in ("click", "type", "terminate"):
        assert f'"{kind}"' in schema


def test_descendants_are_the_whole_subtree_in_document_order() -> None:
    # Listed out of document order on purpose (a hand-built observation need not be pre-order): 1 > (2 > 4, 3).
    goal = Goal(utterance="x")
    obs = Observation(goal=goal, elements=(
        DOMElement(ref=4, parent=2, tag="span"),
        DOMElement(ref=1, tag="div", is_leaf=False),
        DOMElement(ref=2, parent=1, tag="div", is_leaf=False),
        DOMElement(ref=3, parent=1, tag="span"),
        DOMElement(ref=5, parent=6, tag="span"),  # 5 and 6: a parent cycle, under no root
        DOMElement(ref=6, parent=5, tag="span"),
    ))
    assert [e.ref for e in obs.descendants(1)] == [2, 4, 3]
    assert [e.ref for e in obs.descendants(2)] == [4]
    assert obs.descendants(3) == []
    assert obs.descendants(99) == [] and obs.descendants(5) == []
