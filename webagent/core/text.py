"""Characters in text from pages and goals that do something other than read as text: C0 and C1 controls (escape
sequences, bells, backspaces, newlines that start a second instruction) and invisible formatting characters that
make text read differently from what it is (zero-width characters, bidirectional overrides, the byte-order mark).
The runtime refuses goals that hold them and shows them escaped when it prints page text."""

from __future__ import annotations

import re

from rich.markup import escape

CONTROL_CHARS = re.compile("[\x00-\x1f\x7f-\x9f\u200b-\u200f\u202a-\u202e\u2060-\u2064\u2066-\u2069\ufeff]")


def show_controls(text: object) -> str:
    """``text`` with each of CONTROL_CHARS shown as its escape (``\\x1b``), everything else as it is."""
    return CONTROL_CHARS.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), str(text))


def markup_safe(text: object) -> str:
    """``text`` (from a page, a goal, a file name, or an error about one) ready to go into rich markup: printed
    as it reads, never as styling, links or terminal commands."""
    return escape(show_controls(text))
