"""A raw MiniWoB++ event log, record by record: its shape checked, its BEFORE and AFTER records paired, and the DOM
snapshots they hold read (``webagent.demos.miniwob_events`` reads the user's actions from them).

Each DOM event is logged twice, before (timing 1) and after (timing 3) its handlers ran, each with a DOM
snapshot whose event target is flagged ``recordingTarget``.

Recordings are untrusted input: ``check_states`` rejects a log of the wrong shape (a record that is not an
object, an action given as a string, a key code that is not an integer) with MalformedRecordingError naming
the record, before anything else reads it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from webagent.core.dom import DOMElement
from webagent.demos.errors import MalformedRecordingError
from webagent.demos.miniwob_dom import convert_dom_tree

BEFORE, AFTER = 1, 3
_CODES = ("keyCode", "charCode")


@dataclass(frozen=True)
class Snapshot:
    """One recorded DOM: the flattened elements and the ref of the event's target (None if unflagged)."""

    elements: tuple[DOMElement, ...]
    target: int | None

    def element(self, ref: int | None) -> DOMElement | None:
        return next((e for e in self.elements if e.ref == ref), None) if ref is not None else None


def _type_name(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def _is_code(value: Any) -> bool:
    """A key or character code: an integer (JSON may write one as 65.0) that names a Unicode character."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if isinstance(value, float) and not value.is_integer():
        return False
    return 0 <= value <= 0x10FFFF and not 0xD800 <= value <= 0xDFFF  # surrogates are not characters


def check_states(raw_states: Any) -> list[dict[str, Any]]:
    """``raw_states`` when every record has the recorder's shape, else MalformedRecordingError naming the first
    bad one. DOM trees are checked when they are converted (most are never read)."""
    if not isinstance(raw_states, list):
        raise MalformedRecordingError(f"'states' should be a list, found {_type_name(raw_states)}")
    for i, state in enumerate(raw_states):
        if not isinstance(state, dict):
            raise MalformedRecordingError(f"states[{i}] should be an object, found {_type_name(state)}")
        if state.get("dom") is not None and not isinstance(state["dom"], dict):
            raise MalformedRecordingError(f"states[{i}].dom should be an object, found {_type_name(state['dom'])}")
        action = state.get("action")
        if action is None:
            continue
        if not isinstance(action, dict):
            raise MalformedRecordingError(f"states[{i}].action should be an object or null, found {_type_name(action)}")
        if not isinstance(action.get("type"), str):
            raise MalformedRecordingError(f"states[{i}].action.type should be a string, "
                                          f"found {_type_name(action.get('type'))}")
        timing = action.get("timing")
        if timing is not None and (not isinstance(timing, int) or isinstance(timing, bool)):
            raise MalformedRecordingError(f"states[{i}].action.timing should be an integer, found {_type_name(timing)}")
        for key in _CODES:
            if action.get(key) is not None and not _is_code(action[key]):
                raise MalformedRecordingError(f"states[{i}].action.{key} should be a character code, "
                                              f"found {action[key]!r:.40}")
    return raw_states


def read_snapshot(raw_state: dict[str, Any], index: int) -> Snapshot:
    """The snapshot of ``raw_state``, which is ``states[index]`` (named in errors)."""
    try:
        elements, target = convert_dom_tree(raw_state["dom"])
    except MalformedRecordingError as e:
        raise MalformedRecordingError(f"states[{index}].dom: {e}") from None
    return Snapshot(elements, target)


def pair_events(raw_states: Sequence[dict[str, Any]]) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """Pair each BEFORE record with its AFTER. An AFTER can be missing when a handler stopped propagation;
    then the BEFORE stands for both. Scrolls are skipped, as is the initial record with no action."""
    pairs: list[tuple[dict[str, Any], dict[str, Any]]] = []
    pending: dict[str, Any] | None = None
    for state in check_states(raw_states):
        action = state.get("action")
        if not action or action.get("type") == "scroll" or state.get("dom") is None:
            continue
        if action.get("timing") == BEFORE:
            if pending is not None:
                pairs.append((pending, pending))
            pending = state
        elif action.get("timing") == AFTER:
            pairs.append((pending if pending is not None else state, state))
            pending = None
    if pending is not None:
        pairs.append((pending, pending))
    return pairs


def raw_value(node: dict[str, Any], ref: int | None) -> str | None:
    """The value of element ``ref`` in a raw getDOMInfo tree, without converting the whole tree.

    The tree is not checked (only converted trees are): a part of the wrong shape is passed over."""
    stack = [node]
    while stack:
        current = stack.pop()
        if not isinstance(current, dict):
            continue
        if current.get("ref") == ref:
            value = current.get("value")
            return value if isinstance(value, str) else None
        children = current.get("children")
        if isinstance(children, list):
            stack.extend(children)
    return None


def final_snapshot(raw_states: Sequence[dict[str, Any]]) -> Snapshot | None:
    """The last DOM recorded (after the last event), or None when nothing was recorded."""
    for index in reversed(range(len(check_states(raw_states)))):
        if raw_states[index].get("dom") is not None:
            return read_snapshot(raw_states[index], index)
    return None
