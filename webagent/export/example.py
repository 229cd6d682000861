"""Synthetic MiniWoB-shaped pages of any size: the example input an ONNX export is traced with, and the pages the
inference benchmark times at 50 / 200 / 500 elements."""

from __future__ import annotations

from webagent.core import DOMElement, Goal, Observation

# Rows of (label, text input, button) under body > div#wrap > div#area > div.row > span.cell: deep enough
# (depth 5-6) that every tree-neighbour depth has groups, with text, typeable and clickable leaves.
_LEAVES_PER_ROW = 4  # label, input, button, one text pseudo-element


def synthetic_page(n_leaves: int, goal: Goal | None = None, row_height: float = 22.0) -> Observation:
    """An observation with about ``n_leaves`` leaf elements (rounded up to whole rows of 4)."""
    goal = goal or Goal(utterance="Enter bob and 42 then submit", fields={"username": "bob", "code": "42", "button": "submit"})
    elements = [
        DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=160, height=210),
        DOMElement(ref=2, parent=1, tag="div", id="wrap", is_leaf=False, depth=2, width=160, height=210),
        DOMElement(ref=3, parent=2, tag="div", id="area", is_leaf=False, depth=3, top=50, width=160, height=160),
    ]
    next_ref, text_ref = 4, -1
    for row in range(max(1, -(-n_leaves // _LEAVES_PER_ROW))):
        top = 50 + row * row_height
        row_ref, cell_ref = next_ref, next_ref + 1
        words = ("bob", "42", "submit", "alice", "cancel")
        word = words[row % len(words)]
        elements += [
            DOMElement(ref=row_ref, parent=3, tag="div", classes=("row",), is_leaf=False, depth=4, top=top,
                       width=160, height=row_height),
            DOMElement(ref=cell_ref, parent=row_ref, tag="span", classes=("cell",), is_leaf=False, depth=5, top=top,
                       width=160, height=row_height),
            DOMElement(ref=next_ref + 2, parent=cell_ref, tag="label", text=f"field {row} {word}", depth=6, top=top,
                       width=50, height=16),
            DOMElement(ref=next_ref + 3, parent=cell_ref, tag="input_text", value="" if row % 3 else word, depth=6,
                       left=55, top=top, width=60, height=16, focused=row == 1),
            DOMElement(ref=next_ref + 4, parent=cell_ref, tag="button", text=word.title(), classes=("btn", "small"),
                       depth=6, left=120, top=top, width=38, height=16, tampered=row == 2,
                       bg_color=(0.2, 0.4, 0.8, 1.0)),
            DOMElement(ref=text_ref, parent=row_ref, tag="t", text=f"line {row}", depth=5, top=top + 16, width=40,
                       height=6),
        ]
        next_ref += 5
        text_ref -= 1
    return Observation(goal=goal, elements=tuple(elements), url="http://localhost/synthetic.html")


def example_pages() -> list[Observation]:
    """Two pages of different sizes and goal kinds: every dynamic axis is > 1 and differs between them, so the
    tracer cannot bake a size into the graph."""
    language = Goal(utterance="Type alice in the second box and press Submit please")
    return [synthetic_page(12), synthetic_page(20, goal=language)]
