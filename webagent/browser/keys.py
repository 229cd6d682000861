"""Typing as Chrome DevTools Protocol input events, all sent at once.

Playwright's ``keyboard.type`` waits for the browser to acknowledge each key before it sends the next: two round
trips per character, about 6 ms each on a 2-core machine, so typing a 30-character message took 0.2 s. The
browser queues input events in the order they arrive, so the same events can be sent together and awaited once.
The events are the ones Playwright sends for its US keyboard layout (key, code, key code, text on key down);
characters that layout has no key for are inserted as text, as Playwright does.
"""

from __future__ import annotations

import string
from typing import Any

# character -> (key code, code) on a US keyboard; shifted characters share their key's code
_SHIFTED = dict(zip('!@#$%^&*()_+{}|:"<>?~', "1234567890-=[]\\;',./`", strict=True))
_PUNCTUATION: dict[str, tuple[int, str]] = {
    "-": (189, "Minus"), "=": (187, "Equal"), "[": (219, "BracketLeft"), "]": (221, "BracketRight"),
    "\\": (220, "Backslash"), ";": (186, "Semicolon"), "'": (222, "Quote"), ",": (188, "Comma"),
    ".": (190, "Period"), "/": (191, "Slash"), "`": (192, "Backquote"),
}


def _key_of(char: str) -> tuple[int, str] | None:
    if char in string.ascii_letters:
        return ord(char.upper()), f"Key{char.upper()}"
    if char in string.digits:
        return ord(char), f"Digit{char}"
    if char == " ":
        return 32, "Space"
    if char in _PUNCTUATION:
        return _PUNCTUATION[char]
    if char in _SHIFTED:
        return _key_of(_SHIFTED[char])
    return None


def key_events(text: str) -> list[tuple[str, dict[str, Any]]]:
    """The (CDP method, params) messages that type ``text``: key down (with its text) and key up per character,
    ``Enter`` for a newline, ``Input.insertText`` for characters without a key."""
    events: list[tuple[str, dict[str, Any]]] = []
    for char in text:
        if char == "\n":
            key, code, vk, typed = "Enter", "Enter", 13, "\r"
        elif (found := _key_of(char)) is not None:
            (vk, code), key, typed = found, char, char
        else:
            events.append(("Input.insertText", {"text": char}))
            continue
        down = {"type": "keyDown", "key": key, "code": code, "windowsVirtualKeyCode": vk, "text": typed,
                "unmodifiedText": typed}
        events.append(("Input.dispatchKeyEvent", down))
        events.append(("Input.dispatchKeyEvent", {"type": "keyUp", "key": key, "code": code,
                                                  "windowsVirtualKeyCode": vk}))
    return events
