"""The action space: the paper's Click(element) and Type(element, text), the input real apps also need
(DoubleClick to open an editor, Hover to reveal a control, Press of a named key such as Enter to submit), and
Terminate to end an episode.

Every action but Terminate names one observed element by its ref. A Press sends one key from ``PRESS_KEYS`` and
nothing else: a policy can submit, cancel or move focus, but any text it enters goes through Type, whose text the
runtime checks against the goal.
"""

from __future__ import annotations

from typing import Annotated, Literal, Sequence, Union, get_args

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from webagent.core.errors import InvalidActionError
from webagent.core.observation import Observation, PastAction

PressKey = Literal["Enter", "Escape", "Tab", "ArrowDown", "ArrowUp"]
PRESS_KEYS: tuple[str, ...] = get_args(PressKey)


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


class DoubleClick(BaseModel):
    model_config = ConfigDict(frozen=True)
    kind: Literal["double_click"] = "double_click"
    ref: int

    def __str__(self) -> str:
        return f"DoubleClick({self.ref})"


class Hover(BaseModel):
    """Move the mouse over the element and leave it there (controls shown on :hover appear)."""

    model_config = ConfigDict(frozen=True)
    kind: Literal["hover"] = "hover"
    ref: int

    def __str__(self) -> str:
        return f"Hover({self.ref})"


class Press(BaseModel):
    """Focus the element (without clicking it) and press one named key."""

    model_config = ConfigDict(frozen=True)
    kind: Literal["press"] = "press"
    ref: int
    key: PressKey

    def __str__(self) -> str:
        return f"Press({self.ref}, {self.key})"


class Terminate(BaseModel):
    """End the episode without acting (the policy gives up or believes it is done)."""

    model_config = ConfigDict(frozen=True)
    kind: Literal["terminate"] = "terminate"

    def __str__(self) -> str:
        return "Terminate()"


ElementAction = Union[Click, Type, DoubleClick, Hover, Press]
"""The actions that act on one element (everything but Terminate)."""
ELEMENT_ACTIONS: tuple[type[BaseModel], ...] = get_args(ElementAction)

Action = Annotated[Union[Click, Type, DoubleClick, Hover, Press, Terminate], Field(discriminator="kind")]
action_adapter: TypeAdapter[Action] = TypeAdapter(Action)


def history_of(actions: Sequence[object]) -> tuple[PastAction, ...]:
    """The ``Observation.history`` after ``actions``: every element action, in order (Terminate, or a recorded
    step that is no action, acted on nothing a policy could take)."""
    return tuple(PastAction(kind=a.kind, ref=a.ref) for a in actions if isinstance(a, ELEMENT_ACTIONS))


def validate_action(action: Action, obs: Observation) -> None:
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
