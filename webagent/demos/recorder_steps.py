"""The recorder's reports become demo steps: the event-to-action translation of ``webagent.demos.recorder``,
pure (no browser needed: the tests feed it reports built by hand).

Events become steps the way the paper's demo parser turned raw events into actions (see ``miniwob_events``):
consecutive typing into one field is one ``Type`` whose text is the field's final value (our Type replaces the
field's content); a click (or double click) that only focused the field typed into next is dropped, as is a Tab
that only moved the focus there, the Type taking its observation; a click whose target is not a leaf becomes a
click on the leaf under the pointer when there is one. Besides:

* a key of ``PRESS_KEYS`` that does not edit the field it goes to is ``Press(focused element, key)``: Enter after
  typing gives Type then Press. Keys that edit (characters, Backspace, arrows in a multi-line field, the keys that
  step a number or a date/time segment) are part of typing; other keys stay Unresolved.
* a double click is one ``DoubleClick``: the ``dblclick`` event retracts the Clicks its two presses left (each
  press reports its click count) and the DoubleClick takes the first press's observation and target.
* a click on an element that was not visible before the pointer moved there (a row's delete button shown while
  the row is hovered) gets a ``Hover`` before it: on the nearest ancestor of the clicked element that was visible
  then and whose box held the pointer, in the observation from then (the first pointer movement after the
  previous action, see recorder.js). The page's root is never the Hover: hovering it reveals nothing. Limits: an
  element that appeared by itself after that movement (an animation ending) gets a Hover it did not need (harmless
  on replay), and a pointer that jumps onto the revealed element in one move (a script) gives no Hover.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

# webagent.browser.snapshot's row_to_element is imported where it is used: importing anything of the browser
# layer runs its package __init__, which loads Playwright, and nothing here drives a browser.
from webagent.core import PRESS_KEYS, Click, DOMElement, DoubleClick, Goal, Hover, Observation, Press, Type
from webagent.demos.format import DemoAction, DemoStep, Unresolved


class RecordedEvent(BaseModel):
    """One report from recorder.js. ``rows`` is the observation taken inside the event (not on ``value``)."""

    model_config = ConfigDict(frozen=True)
    kind: Literal["click", "dblclick", "type", "value", "key", "select"]
    seq: int
    doc: str | None = None
    url: str = ""
    episode: int | None = None  # MiniWoB's WOB_EPISODE_ID when the event happened
    ref: int | None = None
    rows: list[list[Any]] | None = None
    target_tag: str = ""
    x: float | None = None
    y: float | None = None
    value: str | None = None
    key: str | None = None
    detail: int = 0  # a mousedown's click count: 1, then 2 for the second press of a double click
    before_rows: list[list[Any]] | None = None  # a click's page before the pointer came (see Hover in the docstring)

    def elements(self) -> tuple[DOMElement, ...]:
        from webagent.browser.snapshot import row_to_element  # see the imports at the top

        return tuple(row_to_element(row) for row in self.rows or ())

    def before_elements(self) -> tuple[DOMElement, ...] | None:
        from webagent.browser.snapshot import row_to_element  # see the imports at the top

        return None if self.before_rows is None else tuple(row_to_element(row) for row in self.before_rows)


def click_action(obs: Observation, ref: int | None, x: float | None, y: float | None) -> DemoAction:
    """The Click a mousedown on ``ref`` at page point (x, y) means.

    A leaf target is clicked as is. A non-leaf target (a <label> around a checkbox, a tile whose text ignores
    the pointer) becomes a click on the non-text leaf under the pointer, the innermost when several; with no
    such leaf it stays a click on the non-leaf, which workflow induction expands to the leaves under it.
    """
    element = obs.element(ref) if ref is not None else None
    if element is None:
        return Unresolved(reason="click outside every extracted element", ref=ref)
    if element.is_leaf and not element.is_text:
        return Click(ref=element.ref)
    if x is not None and y is not None:
        under = obs.target_under(element.ref, x, y)
        if under is not None:
            return Click(ref=under.ref)
    return Click(ref=element.ref)


def type_action(obs: Observation, ref: int | None, text: str) -> DemoAction:
    element = obs.element(ref) if ref is not None else None
    if element is None:
        return Unresolved(reason=f"typing {text!r} into an element outside the observation", ref=ref)
    if not element.is_typeable:
        return Unresolved(reason=f"typing {text!r} into <{element.tag}>", ref=element.ref)
    return Type(ref=element.ref, text=text)


def key_action(obs: Observation, ref: int | None, key: str) -> DemoAction:
    """A key of PRESS_KEYS on an element of the observation is a Press; any other key stays Unresolved."""
    element = obs.element(ref) if ref is not None else None
    if key in PRESS_KEYS and element is not None and not element.is_text:
        return Press(ref=element.ref, key=key)
    return Unresolved(reason=f"hotkey {key}", ref=ref)


def hover_action(before: Observation, now: Observation, clicked: DemoAction, x: float | None,
                 y: float | None) -> Hover | None:
    """The Hover that revealed ``clicked`` (an element of ``now`` absent from ``before``): on its nearest ancestor
    that ``before`` shows under the pointer at (x, y); None when ``clicked`` was there or no such ancestor is."""
    if not isinstance(clicked, Click) or before.element(clicked.ref) is not None or x is None or y is None:
        return None
    element = now.element(clicked.ref)
    while element is not None and element.parent is not None:
        element = now.element(element.parent)
        was = before.element(element.ref) if element is not None else None
        if was is not None and not was.is_text and was.contains(x, y):
            return Hover(ref=was.ref) if was.parent is not None else None  # the page's root reveals nothing
    return None


@dataclass
class _Step:
    observation: Observation
    action: DemoAction
    presses: int = 0  # for a click: the mousedown's click count (1, 2 in a double click); 0 otherwise


@dataclass
class _TypingRun:
    """Typing into one field, assembled from its first edit to the next other action."""

    ref: int | None
    observation: Observation
    initial: str
    value: str
    absorbed: _Step | None  # the focusing click (or Tab) it replaced, put back if nothing was typed


def _focuses(step: _Step, ref: int | None) -> bool:
    """A step whose only part in typing into ``ref`` next was to focus it: our Type focuses the field itself."""
    action = step.action
    if isinstance(action, (Click, DoubleClick)):
        return action.ref == ref
    return isinstance(action, Press) and action.key == "Tab"


class _StepBuilder:
    """The steps of a list of reports, one report at a time (``events_to_steps``)."""

    def __init__(self, goal: Goal) -> None:
        self.goal = goal
        self.steps: list[_Step] = []
        self.run: _TypingRun | None = None

    def _observation(self, elements: tuple[DOMElement, ...], url: str) -> Observation:
        return Observation(goal=self.goal, elements=elements, url=url)

    def flush(self) -> None:
        run, self.run = self.run, None
        if run is None:
            return
        if run.value != run.initial:
            self.steps.append(_Step(run.observation, type_action(run.observation, run.ref, run.value)))
        elif run.absorbed is not None:  # nothing changed after all: the click was a click
            self.steps.append(run.absorbed)

    def add(self, event: RecordedEvent) -> None:
        if event.kind == "value":
            if self.run is not None and event.ref == self.run.ref and event.value is not None:
                self.run.value = event.value
            return
        self.flush()
        obs = self._observation(event.elements(), event.url)
        getattr(self, f"_{event.kind}")(event, obs)

    def _click(self, event: RecordedEvent, obs: Observation) -> None:
        action = click_action(obs, event.ref, event.x, event.y)
        before = event.before_elements()
        if before is not None:
            before_obs = self._observation(before, event.url)
            hover = hover_action(before_obs, obs, action, event.x, event.y)
            if hover is not None:
                self.steps.append(_Step(before_obs, hover))
        self.steps.append(_Step(obs, action, presses=event.detail))

    def _dblclick(self, event: RecordedEvent, obs: Observation) -> None:
        """Retract the Clicks of the double click's two presses; the DoubleClick takes the first's place."""
        presses: list[_Step] = []
        for count in (2, 1):
            if self.steps and self.steps[-1].presses == count:
                presses.insert(0, self.steps.pop())
        first = presses[0] if presses else _Step(obs, click_action(obs, event.ref, event.x, event.y))
        if isinstance(first.action, Click):
            action: DemoAction = DoubleClick(ref=first.action.ref)
        else:
            action = Unresolved(reason="double-click outside every extracted element", ref=first.action.ref)
        self.steps.append(_Step(first.observation, action))

    def _type(self, event: RecordedEvent, obs: Observation) -> None:
        absorbed = None
        if self.steps and _focuses(self.steps[-1], event.ref):
            # The Type takes the absorbed step's observation: the page before the person reached for the field.
            absorbed = self.steps.pop()
            obs = absorbed.observation
        initial = event.value or ""
        self.run = _TypingRun(event.ref, obs, initial, initial, absorbed)

    def _key(self, event: RecordedEvent, obs: Observation) -> None:
        self.steps.append(_Step(obs, key_action(obs, event.ref, event.key or "")))

    def _select(self, event: RecordedEvent, obs: Observation) -> None:
        """The native popup's choice, reported by the change event with the option's label."""
        last = self.steps[-1].action if self.steps else None
        if isinstance(last, Click) and last.ref == event.ref:
            obs = self.steps.pop().observation  # the click only opened the list: the Type stands for both
        if event.value:
            self.steps.append(_Step(obs, Type(ref=event.ref, text=event.value)))  # typing the label picks the option
        else:
            reason = f"select an unlabelled option in <{event.target_tag}>"
            self.steps.append(_Step(obs, Unresolved(reason=reason, ref=event.ref)))


def events_to_steps(events: list[RecordedEvent], goal: Goal) -> list[DemoStep]:
    """Turn the recorder's reports (in order) into demo steps; observation i is the page before action i."""
    builder = _StepBuilder(goal)
    for event in events:
        builder.add(event)
    builder.flush()
    return [DemoStep(observation=s.observation.model_copy(update={"step": i}), action=s.action)
            for i, s in enumerate(builder.steps)]
