"""What one observation returns, read from our helper's answer with every type checked: the page's scripts can
change what the helper says, so nothing in it is trusted as a URL, and nothing malformed reaches the featurizer."""

from __future__ import annotations

import json
import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from webagent.browser.errors import (
    DetachedElementError,
    ElementCoveredError,
    NavigationError,
    ObservationError,
    StaleRefError,
)
from webagent.core import DOMElement, InvalidActionError


class MiniWoBStatus(BaseModel):
    """MiniWoB's episode globals, read in the same page call as the DOM (no extra round trip)."""

    model_config = ConfigDict(frozen=True)
    done: bool
    raw_reward: float
    reason: str
    episode: int
    ready: bool


class PageSnapshot(BaseModel):
    """Everything one observation call returns. ``url`` is the browser's; ``refused`` lists what a locked page
    was stopped from doing so far (navigations and new windows to other origins)."""

    model_config = ConfigDict(frozen=True)
    elements: tuple[DOMElement, ...]
    url: str
    doc_id: str
    miniwob: MiniWoBStatus | None = None
    refused: tuple[str, ...] = ()
    leaving: str | None = Field(default=None, description="the URL of a navigation the page says it had started "
                                "and not finished when observed (its own word: only ever a reason to wait)")


_NUMBER = (int, float)


def _is_number(value: Any) -> bool:
    return isinstance(value, _NUMBER) and not isinstance(value, bool) and math.isfinite(value)


def _is_color(value: Any) -> bool:
    return isinstance(value, list) and len(value) == 4 and all(_is_number(c) for c in value)


def row_to_element(row: Any) -> DOMElement:
    # Skip pydantic validation (it would cost ~1 ms per observation on a few hundred elements), but check the
    # types the featurizer relies on: the page's scripts can change what our helper returns.
    if not isinstance(row, list) or len(row) != 18:
        raise ObservationError(f"an element row is not a list of 18 values: {str(row)[:200]}")
    (ref, parent, tag, text, value, checked, id_, classes, left, top, width, height, fg, bg, focused, tampered,
     is_leaf, depth) = row
    if not (isinstance(ref, int) and not isinstance(ref, bool) and (parent is None or type(parent) is int)
            and isinstance(tag, str) and isinstance(text, str) and (value is None or isinstance(value, str))
            and (checked is None or isinstance(checked, bool)) and isinstance(id_, str) and isinstance(classes, str)
            and _is_number(left) and _is_number(top) and _is_number(width) and _is_number(height)
            and _is_color(fg) and _is_color(bg) and isinstance(focused, bool) and isinstance(tampered, bool)
            and isinstance(is_leaf, bool) and type(depth) is int):
        raise ObservationError(f"an element row has values of the wrong types: {str(row)[:200]}")
    return DOMElement.model_construct(
        ref=ref, parent=parent, tag=tag, text=text, value=value, checked=checked, id=id_,
        classes=tuple(classes.split()), left=left, top=top, width=width, height=height,
        fg_color=tuple(fg), bg_color=tuple(bg), focused=focused, tampered=tampered, is_leaf=is_leaf, depth=depth,
    )


def snapshot_from_json(text: Any, url: str, refused: tuple[str, ...] = ()) -> PageSnapshot:
    """The PageSnapshot of one ``observeJSON()`` result of extract_dom.js, at the browser's ``url``."""
    if not isinstance(text, str):
        raise ObservationError(f"observe {url}: the page answered {type(text).__name__}, not an observation")
    try:
        data = json.loads(text)
    except ValueError as error:
        raise ObservationError(f"observe {url}: the page's answer is not JSON ({error})") from None
    return snapshot_from_data(data, url, refused)


def snapshot_from_data(data: Any, url: str, refused: tuple[str, ...] = ()) -> PageSnapshot:
    """The PageSnapshot of one ``observe()`` result of extract_dom.js (shared by every page driver). The URL is
    the caller's, from the browser: the one in ``data`` is whatever the page's scripts made it."""
    try:
        status, rows, doc = data["miniwob"], data["rows"], data["doc"]
        if not isinstance(rows, list) or not isinstance(doc, str):
            raise TypeError("rows must be a list and doc a string")
        miniwob = None if status is None else MiniWoBStatus.model_validate(status)
        elements = tuple(row_to_element(r) for r in rows)
        leaving = data.get("leaving")
        if leaving is not None and not isinstance(leaving, str):
            raise TypeError("leaving must be a URL or null")
    except ObservationError as error:
        raise ObservationError(f"observe {url}: {error}") from None
    except (KeyError, TypeError, ValueError) as error:
        raise ObservationError(f"observe {url}: the page's answer is not an observation ({error})") from None
    return PageSnapshot(elements=elements, url=url, doc_id=doc, miniwob=miniwob, refused=refused, leaving=leaving)


def check_located(what: str, ref: int, target: Any, url: str) -> dict[str, Any]:
    """Raise the typed error for a failed ``locate()`` of extract_dom.js; return the target when it is ok."""
    if not isinstance(target, dict) or not isinstance(target.get("status"), str):
        raise ObservationError(f"{what}: the page answered {str(target)[:100]} where the element's place was due")
    status = target["status"]
    if status == "navigated":
        raise NavigationError(f"{what}: the page navigated away (now {url}) since it was observed")
    if status == "detached":
        raise DetachedElementError(f"{what}: element ref {ref} was removed from the page")
    if status == "stale":
        raise StaleRefError(f"{what}: ref {ref} is stale ({target.get('why')})")
    if status == "not_typeable":
        raise InvalidActionError(f"{what}: <{target.get('tag')}> (ref {ref}) does not accept typed text")
    if status == "covered" and target.get("by") is None:
        raise ElementCoveredError(f"{what}: element ref {ref} has no point in view to click, even scrolled to")
    if status == "covered":
        raise ElementCoveredError(f"{what}: element ref {ref} is covered at every point of it that is in view "
                                  f"(by {target.get('by')}); a click would land on that instead")
    if status != "ok" or not (_is_number(target.get("x")) and _is_number(target.get("y"))):
        raise ObservationError(f"{what}: the page answered {str(target)[:100]} where the element's place was due")
    return target
