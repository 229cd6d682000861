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


class _Action(BaseModel):
    """What every action shares: it is immutable, and prints as ``Name(ref, ...)`` (``Type(3, 'text')``,
    ``Press(3, Enter)``, ``Terminate()``)."""

    model_config = ConfigDict(frozen=True)

    def __str__(self) -> str:
        # typed text is quoted (it may hold commas and parentheses); refs and key names print as they are
        args = [repr(value) if name == "text" else str(value) for name, value in self if name != "kind"]
        return f"{type(self).__name__}({', '.join(args)})"


class Click(_Action):
    kind: Literal["click"] = "click"
    ref: int


class Type(_Action):
    kind: Literal["type"] = "type"
    ref: int
    text: str


class DoubleClick(_Action):
    kind: Literal["double_click"] = "double_click"
    ref: int


class Hover(_Action):
    """Move the mouse over the element and leave it there (controls shown on :hover appear)."""

    kind: Literal["hover"] = "hover"
    ref: int


class Press(_Action):
    """Focus the element (without clicking it) and press one named key."""

    kind: Literal["press"] = "press"
    ref: int
    key: PressKey


class Terminate(_Action):
    """End the episode without acting (the policy gives up or believes it is done)."""

    kind: Literal["terminate"] = "terminate"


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
