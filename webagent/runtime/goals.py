"""Which goals a run takes: a caller's goal as a Goal, in the form the policy takes it, refused where it is unlike
the policy's training goals; and the rule that typed text comes from the goal. All of it before any page call
(``check_typed_text``: before each Type)."""

from __future__ import annotations

from dataclasses import dataclass

from webagent.core.actions import Action, Type
from webagent.core.goal import Goal
from webagent.policies.featurizer_config import FeaturizationError
from webagent.policies.goal_profile import GoalRefused, Grounding, check_text, check_words
from webagent.policies.goal_units import goal_units
from webagent.runtime.errors import GoalNotSupportedError, GoalRefusedError, UnsafeActionError
from webagent.runtime.inference import OnnxPolicy


def as_goal(goal: str | dict[str, str] | Goal) -> Goal:
    """A Goal from what a caller gave; GoalNotSupportedError for an empty goal or one with control characters."""
    try:
        if isinstance(goal, Goal):
            utterance, fields = goal.utterance, goal.fields
        elif isinstance(goal, dict):
            utterance, fields = None, {str(k): str(v) for k, v in goal.items()}
        elif isinstance(goal, str):
            utterance, fields = goal, {}
        else:
            raise GoalNotSupportedError(f"a goal is a string, a dict of fields or a Goal, not {type(goal).__name__}")
        if utterance is not None and (utterance.strip() or not fields):
            utterance = check_text(utterance)
        for key, value in fields.items():
            check_text(key, "goal's field name")
            check_text(value, f"goal's field {key!r}")
        return goal if isinstance(goal, Goal) else Goal(utterance=utterance, fields=fields)
    except GoalRefused as error:
        raise GoalNotSupportedError(f"unusable goal {goal!r}: {error}; give an instruction or at least one field"
                                    ) from error
    except ValueError as error:
        raise GoalNotSupportedError(f"empty goal {goal!r}: give an instruction or at least one field") from error


@dataclass(frozen=True)
class ParsedGoal:
    """A goal's fields as its task drew them or its site spec parsed them from the words, and which fields must
    hold a value the training goals had (None: every field the training goals had few values of). A spec's value
    lists say which values a slot takes (its test titles are not the training titles), so a spec with a goal
    sampler names only its kind field."""

    fields: dict[str, str]
    closed: tuple[str, ...] | None = None


def ground_goal(goal: Goal, policy: OnnxPolicy, parsed: ParsedGoal | None = None) -> Grounding | None:
    """How ``goal`` fits the policy's training goals (None when the manifest has no goal profile);
    GoalRefusedError when it does not. ``parsed``: the fields the task or site spec read the words as. The spec is
    its author's word on what a phrasing means, so the goal is then judged by those fields (the field names of a
    training goal, and a kind it was trained on) rather than by how much its wording resembles the training
    phrasings."""
    profile = policy.manifest.goal_profile
    if profile is None:
        return None
    if parsed is not None and parsed.fields:
        view = Goal(fields=parsed.fields)
        if parsed.closed is not None:
            profile = profile.model_copy(update={"closed_fields": {
                k: v for k, v in profile.closed_fields.items() if k in parsed.closed}})
    else:
        view = Goal(utterance=goal.utterance) if policy.manifest.goal_kind == "language" and goal.utterance else goal
    try:
        return check_words(view, profile)
    except GoalRefused as error:
        raise refused_by(policy, error) from error


def refused_by(policy: OnnxPolicy, error: GoalRefused) -> GoalRefusedError:
    return GoalRefusedError(f"policy {policy.manifest.name!r} refuses the goal: {error}")


def check_goal(goal: Goal, policy: OnnxPolicy, can_parse: bool, ground: bool = True,
               parsed: ParsedGoal | None = None) -> Goal:
    """The goal in the form the policy takes; GoalNotSupportedError when it cannot take it, GoalRefusedError when
    it is unlike the goals the policy was trained on (nothing acted yet). ``parsed``: see ``ground_goal``."""
    kind = policy.manifest.goal_kind
    if kind == "language" and goal.kind == "structured":
        if not goal.utterance:
            raise GoalNotSupportedError(f"policy {policy.manifest.name!r} takes a language goal; {goal} has no utterance")
        goal = Goal(utterance=goal.utterance)
    if kind == "structured" and goal.kind == "language" and not can_parse:
        raise GoalNotSupportedError(
            f"policy {policy.manifest.name!r} was trained on structured goals (fields); {str(goal)!r} is only an "
            "utterance and no field parser was given (pass fields= a JS expression or a callable, or a dict goal)"
        )
    try:
        goal_units(goal, policy.featurizer.config)
    except FeaturizationError as error:
        raise GoalNotSupportedError(f"policy {policy.manifest.name!r}: {error}") from error
    if ground and (kind == "language" or goal.kind == "structured" or parsed):  # a structured goal waits for
        ground_goal(goal, policy, parsed)                                         # its fields
    return goal


def check_typed_text(action: Action, goal: Goal) -> None:
    """Typed text must come from the goal (a field value or a piece of the utterance); decoding guarantees it,
    and this check keeps a future decoder from typing anything else into a real page."""
    if isinstance(action, Type) and action.text not in goal.fields.values() and action.text not in (goal.utterance or ""):
        raise UnsafeActionError(f"{action}: the text is not part of the goal {str(goal)!r}; refusing to type it")
