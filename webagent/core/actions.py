"""The action space of the paper: Click(element), Type(element, text), and Terminate to end an episode."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from webagent.core.errors import InvalidActionError
from webagent.core.observation import Observation


class Click(BaseModel):
    model_config = ConfigDict(frozen=True)
    kind: Literal["click"] = "click"
    ref: int

    def __str__(self) -> str:
        return f"Click({self.ref})"


class Type(BaseModel):
    model_config = ConfigDict(frozen=True)
    kind: Literal["type"] = "type"
    ref: int
    text: str

    def __str__(self) -> str:
        return f"Type({self.ref}, {self.text!r})"


class Terminate(BaseModel):
    """End the episode without acting (the policy gives up or believes it is done)."""

    model_config = ConfigDict(frozen=True)
    kind: Literal["terminate"] = "terminate"

    def __str__(self) -> str:
        return "Terminate()"


Action = Annotated[Union[Click, Type, Terminate], Field(discriminator="kind")]
action_adapter: TypeAdapter[Action] = TypeAdapter(Action)


def validate_action(action: Click | Type | Terminate, obs: Observation) -> None:
    """Raise InvalidActionError if ``action`` cannot apply to ``obs``."""
    if isinstance(action, Terminate):
        return
    element = obs.element(action.ref)
    if element is None:
        raise InvalidActionError(f"{action}: no element with ref {action.ref} on {obs.url or 'the page'}")
    if element.is_text:
        raise InvalidActionError(f"{action}: ref {action.ref} is a text pseudo-element, not a target")
    if isinstance(action, Type) and not element.is_typeable:
        raise InvalidActionError(f"{action}: <{element.tag}> (ref {action.ref}) does not accept typed text")
