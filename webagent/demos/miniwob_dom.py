"""Convert a MiniWoB++ ``getDOMInfo()`` tree (as stored in raw recordings) into our flat DOMElement list.

The tree is walked in document order (pre-order), so an element's parent always comes before it.
Conventions follow the paper's code: tags lower-cased (``INPUT_text`` -> ``input_text``), an element is a
leaf when getDOMInfo gave it a ``text`` entry, and an element whose children are all text pseudo-elements
(``t``) becomes a leaf holding their joined text (getDOMInfo sometimes splits a leaf's text into ``t``
children, which would otherwise make a plain button look unclickable).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from typing import Any

from webagent.core.dom import RGBA, DOMElement
from webagent.demos.errors import MalformedRecordingError

_COLOR = re.compile(r"rgba?\(\s*([\d.]+)\s*,\s*([\d.]+)\s*,\s*([\d.]+)\s*(?:,\s*([\d.]+)\s*)?\)")
_DEFAULT = DOMElement(ref=0, tag="div")
# Real pages nest a few dozen levels; the bound keeps the recursive walk below far from Python's recursion limit.
MAX_DOM_DEPTH = 256
_BOX = ("left", "top", "width", "height")


def parse_color(css: str | None, default: RGBA) -> RGBA:
    """``rgb(r, g, b)`` / ``rgba(r, g, b, a)`` -> RGBA floats in 0..1; anything else -> ``default``."""
    if not css:
        return default
    match = _COLOR.fullmatch(css.strip())
    if match is None:
        return default
    try:
        r, g, b, a = (float(x) if x is not None else None for x in match.groups())
    except ValueError:  # "1.2.3" matches [\d.]+ but is no number
        return default
    return (r / 255, g / 255, b / 255, a if a is not None else 1.0)


def parse_classes(raw: Any) -> tuple[str, ...]:
    # SVG elements report className as an SVGAnimatedString, which JSON-serialises to an object.
    return tuple(raw.split()) if isinstance(raw, str) else ()


def _is_text_node(node: dict[str, Any]) -> bool:
    return node.get("tag") == "t"


def _type_name(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def _where(node: dict[str, Any]) -> str:
    ref = node.get("ref")
    return f"DOM node ref {ref}" if isinstance(ref, int) and not isinstance(ref, bool) else "DOM node"


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_node(node: Any, depth: int) -> dict[str, Any]:
    """``node`` itself (not its children) when it has the shape getDOMInfo writes, else MalformedRecordingError."""
    if not isinstance(node, dict):
        raise MalformedRecordingError(f"DOM node should be an object, found {_type_name(node)}")
    if depth > MAX_DOM_DEPTH:
        raise MalformedRecordingError(f"DOM nested deeper than {MAX_DOM_DEPTH} levels")
    if not isinstance(node.get("tag"), str):
        raise MalformedRecordingError(f"{_where(node)}: 'tag' should be a string, found {_type_name(node.get('tag'))}")
    ref = node.get("ref")
    if not isinstance(ref, int) or isinstance(ref, bool):
        raise MalformedRecordingError(f"{_where(node)} <{node['tag']}>: 'ref' should be an integer, found {_type_name(ref)}")
    for key in _BOX:
        value = node.get(key, 0.0)
        if not _is_number(value) or not math.isfinite(value):
            raise MalformedRecordingError(f"{_where(node)}: {key!r} should be a finite number, found {value!r:.40}")
    for key in ("text", "id"):
        if node.get(key) is not None and not isinstance(node[key], (str, int, float)):
            raise MalformedRecordingError(f"{_where(node)}: {key!r} should be a string, found {_type_name(node[key])}")
    if node.get("value") is not None and not isinstance(node["value"], (str, int, float)):  # bool is an int
        raise MalformedRecordingError(f"{_where(node)}: 'value' should be a string or boolean, "
                                      f"found {_type_name(node['value'])}")
    for key in ("fgColor", "bgColor"):
        if node.get(key) is not None and not isinstance(node[key], str):
            raise MalformedRecordingError(f"{_where(node)}: {key!r} should be a string, found {_type_name(node[key])}")
    children = node.get("children")
    if children is not None and not isinstance(children, list):
        raise MalformedRecordingError(f"{_where(node)}: 'children' should be a list, found {_type_name(children)}")
    for child in children or ():
        if not isinstance(child, dict):
            raise MalformedRecordingError(f"{_where(node)}: a child should be an object, found {_type_name(child)}")
    return node


def _element(node: dict[str, Any], parent: int | None, depth: int, text: str | None, is_leaf: bool) -> DOMElement:
    tag = node["tag"].lower()
    raw_value = node.get("value")
    checked: bool | None = None
    value: str | None = None
    if isinstance(raw_value, bool):  # getDOMInfo reports checkbox/radio state as a boolean value
        checked = raw_value
    elif raw_value is not None:
        value = str(raw_value)
    return DOMElement(
        ref=node["ref"],
        parent=parent,
        tag=tag,
        text=text or "",
        value=value,
        checked=checked,
        id=str(node.get("id") or ""),
        classes=parse_classes(node.get("classes")),
        left=float(node.get("left", 0.0)),
        top=float(node.get("top", 0.0)),
        width=float(node.get("width", 0.0)),
        height=float(node.get("height", 0.0)),
        fg_color=parse_color(node.get("fgColor"), _DEFAULT.fg_color),
        bg_color=parse_color(node.get("bgColor"), _DEFAULT.bg_color),
        focused=bool(node.get("focused", False)),
        tampered=bool(node.get("tampered", False)),
        is_leaf=is_leaf,
        depth=depth,
    )


def _walk(node: dict[str, Any], parent: int | None, depth: int) -> Iterator[tuple[DOMElement, bool]]:
    """Yield (element, is_recording_target) in document order."""
    check_node(node, depth)
    children = node.get("children") or []
    text = node.get("text")
    if children and all(_is_text_node(c) for c in children):
        text = " ".join(str(c.get("text", "")) for c in children)
        children = []
    # getDOMInfo gives leaves a text; a <select> has none (its options are not recorded), yet it is a leaf
    # target, as on a live page, where the options are not visible elements either
    is_leaf = not children and (text is not None or str(node.get("tag", "")).lower() == "select")
    yield _element(node, parent, depth, None if text is None else str(text), is_leaf), bool(node.get("recordingTarget"))
    for child in children:
        yield from _walk(child, node["ref"], depth + 1)


# Refs given to elements whose recorded ref collides with an earlier element's (see convert_dom_tree).
DUPLICATE_REF_BASE = 1_000_000


def convert_dom_tree(root: dict[str, Any]) -> tuple[tuple[DOMElement, ...], int | None]:
    """Flatten a getDOMInfo tree. Returns (elements, ref of the ``recordingTarget`` element or None).

    Some recordings hold two elements with one ref (widgets created mid-episode, e.g. an autocomplete
    menu, were numbered from a stale counter). The first in document order keeps the ref, because it is
    the one that existed before; each later one gets ``DUPLICATE_REF_BASE + 10 * ref + k``, so the same
    collision maps to the same ref in every snapshot. Children keep pointing at their renamed parent.
    """
    elements: list[DOMElement] = []
    target: int | None = None
    seen: dict[int, int] = {}
    parent_new: dict[int, int] = {}  # recorded ref -> new ref of the latest element with it (pre-order: the ancestor)
    for element, is_target in _walk(root, None, 1):
        parent = parent_new.get(element.parent, element.parent) if element.parent is not None else None
        ref = element.ref
        if ref in seen:
            seen[ref] += 1
            ref = DUPLICATE_REF_BASE + 10 * element.ref + seen[element.ref]
        else:
            seen[ref] = 0
        parent_new[element.ref] = ref
        if ref != element.ref or parent != element.parent:
            element = element.model_copy(update={"ref": ref, "parent": parent})
        elements.append(element)
        if is_target:
            target = element.ref
    return tuple(elements), target
