"""Turn a raw MiniWoB++ event log into click / double-click / type / key chunks, the way the paper's parser did.

The log's records, checked and paired before and after each event's handlers ran, come from
``webagent.demos.miniwob_log``; this module reads those events in order as a small state machine:

* mousedown (+ mouseup) + click -> one click on the mousedown's target, in the mousedown's snapshot.
  A click with no mouseup (forwarded by a <label>) is ignored; drags count as clicks, and so does a final
  mousedown that ended the episode before its mouseup.
* dblclick -> the two clicks it follows become one double click, in the first one's snapshot.
* keypress -> one typed character on the preceding keydown's target.
* a non-modifier key released without a keypress is a hotkey: Ctrl/Cmd+V types the target's value as
  seen after the paste; Shift+Tab, Ctrl/Cmd+C, CapsLock are dropped; Backspace deletes the last typed character;
  any other key (Enter, Escape, Tab, arrows, Ctrl+A...) stays a hotkey chunk, which the importer makes a Press
  when it is one of ``PRESS_KEYS`` without modifiers.

Then runs are collapsed: consecutive typing on one target merges into one Type, and a click or double click
immediately before typing into the same target is dropped (typing focuses the element anyway), as is a Tab
right before typing (it only moved the focus to the field typed into). Our Type sets the field's content (the
browser layer selects all, then types), so a run that continues a field which already holds text starts from
that text. On an input whose value the browser formats (date, time...), the keys that move between and step its
segments (Tab, arrows, Backspace...) are part of typing, as are ArrowUp/ArrowDown on a number input: such a run's
Type takes the value the field then held.

One deliberate difference from the paper's code: Cmd (keyCode 91/93/224) counts as Ctrl, because many
recordings were made on Macs and their Cmd+V pastes would otherwise be lost as unknown hotkeys.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

from webagent.core.dom import DOMElement
from webagent.demos.miniwob_log import Snapshot, check_states, final_snapshot, pair_events, raw_value, read_snapshot

# What other modules take from here, the log's check and last snapshot among them: the MiniWoB importer reads a
# whole log through this one module.
__all__ = [
    "FORMATTED_INPUTS", "Chunk", "Snapshot", "check_states", "chunk_events", "collapse_chunks", "final_snapshot",
    "key_label", "pair_events", "parse_events",
]

SHIFT, CTRL, ALT = "Shift", "Ctrl", "Alt"
MODIFIER_KEYS: dict[int, str] = {16: SHIFT, 17: CTRL, 18: ALT, 91: CTRL, 93: CTRL, 224: CTRL}
KEY_NAMES: dict[int, str] = {
    8: "Backspace", 9: "Tab", 13: "Enter", 20: "CapsLock", 27: "Escape", 32: "Space", 33: "PageUp",
    34: "PageDown", 35: "End", 36: "Home", 37: "ArrowLeft", 38: "ArrowUp", 39: "ArrowRight", 40: "ArrowDown",
    46: "Delete",
}
BACKSPACE, TAB, ENTER, CAPSLOCK, KEY_C, KEY_V = 8, 9, 13, 20, 67, 86

# Inputs whose value the browser formats: keystrokes ("1038pm") do not spell the value ("22:38"), so a Type into one
# holds the value the field took, which is also what the browser layer can set again.
FORMATTED_INPUTS = frozenset({"input_date", "input_time", "input_datetime-local", "input_month", "input_week"})
# Keys that move between and step the segments of a formatted input, and those that step a number: there they
# edit the value.
SEGMENT_KEYS = frozenset({"Tab", "ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight", "Backspace", "Delete", "PageUp",
                          "PageDown", "Home", "End"})
STEP_KEYS = frozenset({"ArrowUp", "ArrowDown"})


@dataclass(frozen=True)
class Chunk:
    """One user action read from the events. ``snapshot`` is the page just before it."""

    kind: Literal["click", "dblclick", "type", "hotkey"]
    snapshot: Snapshot
    target: int | None
    text: str = ""
    keys: tuple[str, ...] = ()
    # a paste's text is the field's whole value after it, not characters to append
    pasted: bool = False
    # for a typed character: the target's value once the browser applied it (read from the next record)
    value_after: str | None = None
    # typing that includes segment keys on a formatted input: its text is the value the field ends up with
    stepped: bool = False

    @property
    def target_element(self) -> DOMElement | None:
        return self.snapshot.element(self.target)


def _code(action: dict[str, Any], key: str) -> int:
    return int(action.get(key) or 0)  # check_states let only null or a character code through


def key_label(keys: tuple[str, ...]) -> str:
    return "+".join(keys)


def _key_name(code: int) -> str:
    if code in KEY_NAMES:
        return KEY_NAMES[code]
    if 48 <= code <= 90:
        return chr(code)
    return f"key{code}"


@dataclass
class _KeyDown:
    """A non-modifier key being held: where it went down, with which modifiers, and whether it typed text."""

    position: int
    snapshot: Snapshot
    keys: tuple[str, ...]
    typed: bool = False


class _ChunkReader:
    """The state machine of ``chunk_events``: ``handlers[kind](position, before, after)`` for each of the log's
    pairs in order; ``chunks`` holds (position of the event that placed it, chunk). Snapshots are converted only
    for the events that start an action: converting is the costly part."""

    def __init__(self, raw_states: Sequence[dict[str, Any]]) -> None:
        self.pairs = pair_events(raw_states)
        self._index_of = {id(state): i for i, state in enumerate(raw_states)}
        self.chunks: list[tuple[int, Chunk]] = []
        self.mousedown: tuple[int, Chunk] | None = None
        self.mouseup_seen = False
        self.held: dict[int, _KeyDown] = {}
        self.last_down: _KeyDown | None = None
        self.modifiers: set[str] = set()
        # An explicit table, not getattr: the event type is the recording's (untrusted) text. Other kinds are ignored.
        self.handlers = {"mousedown": self._mousedown, "mouseup": self._mouseup, "click": self._click,
                         "keydown": self._keydown, "keypress": self._keypress, "keyup": self._keyup,
                         "dblclick": self._dblclick}

    def _snapshot_of(self, state: dict[str, Any]) -> Snapshot:
        return read_snapshot(state, self._index_of[id(state)])

    def _mousedown(self, position: int, before: dict[str, Any], _after: dict[str, Any]) -> None:
        if self.mousedown is not None and self.mouseup_seen:
            self.chunks.append(self.mousedown)  # the click event never came (e.g. a drag): count it as a click
        snap = self._snapshot_of(before)
        self.mousedown, self.mouseup_seen = (position, Chunk("click", snap, snap.target)), False

    def _mouseup(self, _position: int, _before: dict[str, Any], _after: dict[str, Any]) -> None:
        self.mouseup_seen = self.mousedown is not None

    def _click(self, _position: int, _before: dict[str, Any], _after: dict[str, Any]) -> None:
        if self.mousedown is not None and self.mouseup_seen:
            self.chunks.append(self.mousedown)
            self.mousedown, self.mouseup_seen = None, False
        # else: a synthetic click forwarded by a <label>; the real click was already counted

    def _dblclick(self, _position: int, _before: dict[str, Any], _after: dict[str, Any]) -> None:
        """A dblclick is logged after the two clicks it is made of: they become one double click at the first's
        place (one click when the log holds only one before it)."""
        chunks = self.chunks
        if not chunks or chunks[-1][1].kind != "click":
            return
        position, first = chunks.pop()
        if chunks and chunks[-1][1].kind == "click" and chunks[-1][1].target == first.target:
            position, first = chunks.pop()
        chunks.append((position, replace(first, kind="dblclick")))

    def _keydown(self, position: int, before: dict[str, Any], _after: dict[str, Any]) -> None:
        code = _code(before["action"], "keyCode")
        if code in MODIFIER_KEYS:
            self.modifiers.add(MODIFIER_KEYS[code])
        elif code not in self.held:  # auto-repeat sends more keydowns for a held key
            mods = tuple(m for m in (CTRL, ALT, SHIFT) if m in self.modifiers)
            self.last_down = self.held[code] = _KeyDown(position, self._snapshot_of(before), (*mods, _key_name(code)))

    def _keypress(self, position: int, before: dict[str, Any], _after: dict[str, Any]) -> None:
        action = before["action"]
        char_code = _code(action, "charCode") or _code(action, "keyCode")
        down = self.last_down or _KeyDown(position, self._snapshot_of(before), ())
        down.typed = True
        target = down.snapshot.target
        if char_code >= 32:
            # the browser inserts the character after the keypress handlers: the next record shows it
            value = raw_value(self.pairs[position + 1][0]["dom"], target) if position + 1 < len(self.pairs) else None
            self.chunks.append((position, Chunk("type", down.snapshot, target, text=chr(char_code), value_after=value)))
        else:  # Enter and other control characters are keys, not text
            self.chunks.append((down.position, Chunk("hotkey", down.snapshot, target, keys=(_key_name(char_code),))))

    def _keyup(self, _position: int, before: dict[str, Any], after: dict[str, Any]) -> None:
        code = _code(before["action"], "keyCode")
        if code in MODIFIER_KEYS:
            self.modifiers.discard(MODIFIER_KEYS[code])
            return
        down = self.held.pop(code, None)
        if down is self.last_down:
            self.last_down = None
        if down is None or down.typed:
            return  # typed text is already a chunk; a keyup without keydown carries no action
        hotkey = Chunk("hotkey", down.snapshot, down.snapshot.target, keys=down.keys)
        chunk = _resolve_hotkey(hotkey, self._snapshot_of(after))
        if chunk is not None:
            self.chunks.append((down.position, chunk))

    def finish(self) -> list[Chunk]:
        if self.mousedown is not None:
            # the log ends on a press: the task finished on mousedown (e.g. focus-text), so it was the action
            self.chunks.append(self.mousedown)
        self.chunks.sort(key=lambda pc: pc[0])  # stable: equal positions keep their order
        return [chunk for _, chunk in self.chunks]


def chunk_events(raw_states: Sequence[dict[str, Any]]) -> list[Chunk]:
    """Read the event log into click / dblclick / type / hotkey chunks (before collapsing), in the order they began.

    Keys are tracked per key code, not by counting: fast typists roll over (press the next key before
    releasing the last) and CapsLock/arrow keys interleave with typing, so a keyup is matched with its own
    keydown. A key that produced a keypress typed text; one released without any is a hotkey, placed at its
    keydown (a hotkey resolved at release but placed there would otherwise jump ahead of text typed meanwhile).
    """
    reader = _ChunkReader(raw_states)
    for position, (before, after) in enumerate(reader.pairs):
        handler = reader.handlers.get(before["action"]["type"])
        if handler is not None:
            handler(position, before, after)
    return reader.finish()


def _resolve_hotkey(chunk: Chunk, after: Snapshot) -> Chunk | None:
    """Ctrl+V -> type the pasted value; Shift+Tab, Ctrl+C, CapsLock -> nothing; others stay hotkeys."""
    if chunk.keys == (CTRL, "V"):
        pasted = after.element(chunk.target)
        if pasted is not None and pasted.value is not None:
            return replace(chunk, kind="type", text=pasted.value, keys=(), pasted=True)
        return chunk
    if chunk.keys in {(CTRL, "C"), ("CapsLock",), (SHIFT, "Tab")}:
        return None
    return chunk


def _edits_value(chunk: Chunk) -> bool:
    """A key that edits its field's value: a segment key on a formatted input, ArrowUp/ArrowDown on a number."""
    element = chunk.target_element
    if chunk.kind != "hotkey" or len(chunk.keys) != 1 or element is None:
        return False
    key = chunk.keys[0]
    if element.tag in FORMATTED_INPUTS:
        return key in SEGMENT_KEYS
    return element.tag == "input_number" and key in STEP_KEYS


def _segment_edit(chunk: Chunk) -> Chunk:
    """A key that edits its field's value as the typing it is; any other chunk as it is."""
    return replace(chunk, kind="type", text="", keys=(), stepped=True) if _edits_value(chunk) else chunk


def _is_focus_move(chunk: Chunk) -> bool:
    return chunk.kind == "hotkey" and chunk.keys == ("Tab",)


def collapse_chunks(chunks: Sequence[Chunk]) -> list[Chunk]:
    """Merge consecutive typing on one target (applying Backspace); drop a click or double click right before
    typing into the same target and a Tab right before typing; drop typing that nets to nothing."""
    chunks = [_segment_edit(c) for c in chunks]
    out: list[Chunk] = []
    typing: Chunk | None = None

    def flush() -> None:
        nonlocal typing
        if typing is not None and (typing.text or typing.stepped):
            out.append(typing)
        typing = None

    for i, chunk in enumerate(chunks):
        following = chunks[i + 1] if i + 1 < len(chunks) else None
        if chunk.kind in ("click", "dblclick") and following is not None and following.kind == "type" \
                and following.target == chunk.target:
            continue
        if chunk.kind == "type":
            if typing is not None and typing.target == chunk.target:
                # a paste reports the field's whole value, which already contains what was typed before
                text = chunk.text if chunk.pasted else typing.text + chunk.text
                typing = replace(typing, text=text, stepped=typing.stepped or chunk.stepped)
            else:
                flush()
                # Our Type replaces the field's content, so typing into a field that already holds text
                # (the user came back to it) means its old content plus the keys.
                # If the old content was selected, the key replaced it instead: the value after the first key tells.
                existing = chunk.target_element.value if chunk.target_element is not None else None
                appended = bool(existing) and not chunk.pasted and chunk.value_after == f"{existing}{chunk.text}"
                typing = replace(chunk, text=f"{existing}{chunk.text}") if appended else chunk
        elif chunk.kind == "hotkey" and chunk.keys == ("Backspace",) and typing is not None and typing.target == chunk.target:
            typing = replace(typing, text=typing.text[:-1])
        else:
            flush()
            out.append(chunk)
    flush()
    # A Tab right before typing only moved the focus to the field: the Type focuses it itself.
    return [c for i, c in enumerate(out) if not (_is_focus_move(c) and i + 1 < len(out) and out[i + 1].kind == "type")]


def parse_events(raw_states: Sequence[dict[str, Any]]) -> list[Chunk]:
    return collapse_chunks(chunk_events(raw_states))
