"""Gymnasium spaces for webagent's structured observations and actions (imported only where gymnasium is).

A page has as many elements as it has, each with text, boxes and colours, and an action names one of them by its
ref: no Box or Dict of fixed shape describes that without losing what the agent sees. The two spaces here are
custom ``gymnasium.Space`` subclasses whose members are the project's own pydantic objects: ``contains`` validates
an object the way the env's types do, and ``sample`` draws a valid one from the space's ``np_random``. Gymnasium
does not flatten or batch custom spaces, so an RL library that needs tensors wraps the env with its own
featurisation (``webagent.policies`` has one).
"""

from __future__ import annotations

import string
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import Space
from pydantic import BaseModel, ValidationError

from webagent.core import (
    ELEMENT_ACTIONS,
    PRESS_KEYS,
    Click,
    DOMElement,
    DoubleClick,
    Goal,
    Hover,
    Observation,
    Press,
    Terminate,
    Type,
    action_adapter,
)
from webagent.core.actions import history_of
from webagent.core.dom import TYPEABLE_TAGS

ACTION_TYPES: tuple[type[BaseModel], ...] = (*ELEMENT_ACTIONS, Terminate)
_TEXT_CHARS = np.array(list(string.ascii_letters + string.digits + " "))
# Vocabulary of the observations ObservationSpace.sample() makes up: enough variety that a featuriser meets
# every kind of element (text pseudo-elements, inputs, checkboxes, containers) and goals of both kinds.
_WORDS = ("click", "the", "button", "submit", "forward", "to", "alice", "bob", "milk", "ok", "next", "todo")
_TAGS = ("div", "span", "p", "a", "button", "label", "t", "input_text", "textarea", "select", "input_checkbox")


def _words(rng: np.random.Generator, low: int, high: int) -> str:
    return " ".join(str(w) for w in rng.choice(_WORDS, size=int(rng.integers(low, high + 1))))


def _text(rng: np.random.Generator, max_length: int) -> str:
    return "".join(rng.choice(_TEXT_CHARS, size=int(rng.integers(1, max_length + 1))))


def _revalidates(value: BaseModel, model: type[BaseModel]) -> bool:
    """Whether ``value`` survives validation again (a frozen model is validated when built, but
    ``model_construct`` or a hand-edited ``__dict__`` bypasses that)."""
    try:
        return model.model_validate(value.model_dump()) == value
    except ValidationError:
        return False


class ObservationSpace(Space[Observation]):
    """Every ``Observation`` an episode of at most ``max_steps`` actions can show: valid as a pydantic model,
    ``0 <= step <= max_steps``, and no two elements sharing a ref (a ref names one element of the page).

    ``sample()`` makes up a small page (a tree of up to ``max_sample_elements`` elements under one root), a goal
    and a history consistent with its step, for exercising code that consumes observations.
    """

    def __init__(self, max_steps: int, max_sample_elements: int = 8, seed: int | np.random.Generator | None = None
                 ) -> None:
        if max_steps < 0 or max_sample_elements < 1:
            raise ValueError("max_steps must be >= 0 and max_sample_elements >= 1")
        self.max_steps = max_steps
        self.max_sample_elements = max_sample_elements
        super().__init__(shape=None, dtype=None, seed=seed)

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def contains(self, x: Any) -> bool:
        if not isinstance(x, Observation) or not _revalidates(x, Observation):
            return False
        refs = [e.ref for e in x.elements]
        return 0 <= x.step <= self.max_steps and len(set(refs)) == len(refs)

    def sample(self, mask: Any | None = None, probability: Any | None = None) -> Observation:
        if mask is not None or probability is not None:
            raise ValueError("ObservationSpace.sample() takes no mask or probability")
        rng = self.np_random
        elements = self._sample_elements(rng)
        step = int(rng.integers(0, self.max_steps + 1))
        refs = [e.ref for e in elements]
        past = [Click(ref=int(rng.choice(refs))) for _ in range(step)]
        goal = Goal(utterance=_words(rng, 2, 6))
        if rng.random() < 0.5:
            goal = Goal(utterance=goal.utterance, fields={"target": _words(rng, 1, 2)})
        return Observation(goal=goal, elements=tuple(elements), url=f"http://127.0.0.1/{_words(rng, 1, 1)}.html",
                           step=step, history=history_of(past))

    def _sample_elements(self, rng: np.random.Generator) -> list[DOMElement]:
        """A tree in document order: ref i + 1 hangs under an earlier element, so depths follow from parents."""
        n = int(rng.integers(1, self.max_sample_elements + 1))
        parents: list[int | None] = [None] + [int(rng.integers(1, ref)) for ref in range(2, n + 1)]
        depths: list[int] = []
        for parent in parents:
            depths.append(1 if parent is None else depths[parent - 1] + 1)
        has_children = {p for p in parents if p is not None}
        elements = []
        for i, (parent, depth) in enumerate(zip(parents, depths, strict=True)):
            ref = i + 1
            tag = "body" if parent is None else str(rng.choice(_TAGS))
            left, top = (float(v) for v in rng.uniform(0, 800, size=2))
            width, height = (float(v) for v in rng.uniform(1, 200, size=2))
            elements.append(DOMElement(
                ref=ref, parent=parent, tag=tag, text=_words(rng, 0, 3) if tag != "body" else "",
                value=_words(rng, 0, 2) if tag in TYPEABLE_TAGS else None,
                checked=bool(rng.random() < 0.5) if tag == "input_checkbox" else None,
                left=left, top=top, width=width, height=height,
                fg_color=tuple(float(c) for c in rng.uniform(0, 1, size=4)),  # type: ignore[arg-type]
                is_leaf=ref not in has_children, depth=depth))
        return elements

    def to_jsonable(self, sample_n: Any) -> list[dict[str, Any]]:
        return [obs.model_dump(mode="json") for obs in sample_n]

    def from_jsonable(self, sample_n: list[Any]) -> list[Observation]:
        return [Observation.model_validate(obs) for obs in sample_n]

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ObservationSpace) and other.max_steps == self.max_steps
                and other.max_sample_elements == self.max_sample_elements)

    def __repr__(self) -> str:
        return f"ObservationSpace(max_steps={self.max_steps})"


class ActionSpace(Space[Any]):
    """Every action of ``webagent.core.Action``: Click, Type, DoubleClick, Hover and Press (one of ``PRESS_KEYS``)
    on a ref, and Terminate. ``contains`` accepts exactly the objects the pydantic union validates; whether the ref
    is on the page is for the env to judge, as a click on nothing is for a person.

    ``sample(mask=obs)`` draws an action that applies to ``obs`` (validate_action passes): the kind uniformly among
    those the page allows (Type only where an element accepts text), then the element uniformly, a key uniformly,
    and a text of 1 to ``max_sample_text`` letters, digits and spaces. Without a mask it draws for the current
    observation of the env the space is bound to (``WebEnv.action_space`` is), so ``env.step(env.action_space
    .sample())`` is a random policy; unbound, or before the first reset, refs come from 1 to ``max_sample_ref``.
    A copy (deepcopy, pickle) is unbound: the env it drew from does not travel with it.
    """

    def __init__(self, max_sample_text: int = 12, max_sample_ref: int = 64,
                 current: Callable[[], Observation | None] | None = None,
                 seed: int | np.random.Generator | None = None) -> None:
        if max_sample_text < 1 or max_sample_ref < 1:
            raise ValueError("max_sample_text and max_sample_ref must be >= 1")
        self.max_sample_text = max_sample_text
        self.max_sample_ref = max_sample_ref
        self._current = current
        super().__init__(shape=None, dtype=None, seed=seed)

    @classmethod
    def bound_to(cls, owner: object, attribute: str = "obs", **kwargs: Any) -> ActionSpace:
        """A space that samples for ``owner.<attribute>``, holding ``owner`` weakly (the env owns the space)."""
        ref = weakref.ref(owner)
        return cls(current=lambda: getattr(ref(), attribute, None), **kwargs)

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def contains(self, x: Any) -> bool:
        if not isinstance(x, ACTION_TYPES):
            return False
        try:
            return action_adapter.validate_python(x.model_dump()) == x
        except ValidationError:
            return False

    def sample(self, mask: Any | None = None, probability: Any | None = None) -> Any:
        if probability is not None:
            raise ValueError("ActionSpace.sample() takes no probability")
        if mask is not None and not isinstance(mask, Observation):
            raise TypeError(f"ActionSpace.sample(mask=...) takes an Observation, not {type(mask).__name__}")
        obs = mask if mask is not None else (self._current() if self._current is not None else None)
        rng = self.np_random
        if obs is None:
            targets = typeable = list(range(1, self.max_sample_ref + 1))
        else:
            targets = [e.ref for e in obs.elements if not e.is_text]
            typeable = [e.ref for e in obs.elements if e.is_typeable]
        kinds: list[type[BaseModel]] = [Terminate]
        if targets:
            kinds += [Click, DoubleClick, Hover, Press]
        if typeable:
            kinds.append(Type)
        kind = kinds[int(rng.integers(len(kinds)))]
        if kind is Terminate:
            return Terminate()
        if kind is Type:
            return Type(ref=int(rng.choice(typeable)), text=_text(rng, self.max_sample_text))
        ref = int(rng.choice(targets))
        if kind is Press:
            return Press(ref=ref, key=str(rng.choice(PRESS_KEYS)))
        return kind(ref=ref)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_current"] = None
        return state

    def to_jsonable(self, sample_n: Any) -> list[dict[str, Any]]:
        return [action.model_dump(mode="json") for action in sample_n]

    def from_jsonable(self, sample_n: list[Any]) -> list[Any]:
        return [action_adapter.validate_python(action) for action in sample_n]

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ActionSpace) and other.max_sample_text == self.max_sample_text
                and other.max_sample_ref == self.max_sample_ref)

    def __repr__(self) -> str:
        return "ActionSpace(Click | Type | DoubleClick | Hover | Press | Terminate)"
