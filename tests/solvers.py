"""Scripted MiniWoB solvers (test and benchmark helpers, not product): they read our observations and act
through our Click/Type actions, so a +1 reward shows extraction, refs and real input all work together.

Each solver is a Policy: ``start(goal, rng)`` returns an actor whose ``act(obs)`` decides from the current page
alone (no hidden script position), so it also copes with pages that re-render between steps.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from webagent.core import Action, Click, DOMElement, Goal, Observation, Terminate, Type


def _first(obs: Observation, pred: Callable[[DOMElement], bool]) -> DOMElement | None:
    return next((e for e in obs.elements if pred(e)), None)


def _button(obs: Observation, text: str) -> DOMElement | None:
    return _first(obs, lambda e: e.tag == "button" and e.text.strip().lower() == text.lower())


class _Actor:
    def __init__(self, goal: Goal, decide: Callable[[Goal, Observation], Action]) -> None:
        self.goal, self._decide = goal, decide

    def act(self, obs: Observation) -> Action:
        return self._decide(self.goal, obs)


class Solver:
    """A Policy from a decision function ``(goal, obs) -> action``."""

    def __init__(self, decide: Callable[[Goal, Observation], Action]) -> None:
        self._decide = decide

    def start(self, goal: Goal, rng: np.random.Generator) -> _Actor:
        return _Actor(goal, self._decide)


def click_button(goal: Goal, obs: Observation) -> Action:
    button = _button(obs, goal.fields["target"])
    return Click(ref=button.ref) if button else Terminate()


def _fill_then_submit(fills: list[tuple[str, str]], submit: str) -> Callable[[Goal, Observation], Action]:
    """Type each (tag, text) into the first empty-or-wrong input of that tag, then click the submit button."""

    def decide(goal: Goal, obs: Observation) -> Action:
        for tag, key in fills:
            field = _first(obs, lambda e, tag=tag: e.tag == tag)
            if field is None:
                return Terminate()
            if field.value != goal.fields[key]:
                return Type(ref=field.ref, text=goal.fields[key])
        button = _button(obs, submit)
        return Click(ref=button.ref) if button else Terminate()

    return decide


login_user = _fill_then_submit([("input_text", "username"), ("input_password", "password")], "login")
enter_text = _fill_then_submit([("input_text", "target")], "submit")


def click_checkboxes(goal: Goal, obs: Observation) -> Action:
    wanted = {v for k, v in goal.fields.items() if k.startswith("target")}
    # A checkbox's label text is the text pseudo-element next to it under the same <label>.
    for box in (e for e in obs.elements if e.tag == "input_checkbox"):
        label = _first(obs, lambda e, p=box.parent: e.tag == "t" and e.parent == p)
        if label is not None and (label.text in wanted) != bool(box.checked):
            return Click(ref=box.ref)
    button = _button(obs, "submit")
    return Click(ref=button.ref) if button else Terminate()


def click_dialog(goal: Goal, obs: Observation) -> Action:
    close = _first(obs, lambda e: "ui-dialog-titlebar-close" in e.classes)
    return Click(ref=close.ref) if close else Terminate()


def email_inbox_forward(goal: Goal, obs: Observation) -> Action:
    to, sender = goal.fields["to"], goal.fields["by"]
    recipient = _first(obs, lambda e: "forward-sender" in e.classes)
    if recipient is not None:
        if recipient.value != to:
            return Type(ref=recipient.ref, text=to)
        send = _first(obs, lambda e: e.id == "send-forward")
        return Click(ref=send.ref) if send else Terminate()
    forward = _first(obs, lambda e: "email-forward" in e.classes)
    if forward is not None:
        return Click(ref=forward.ref)
    email = _first(obs, lambda e: "email-sender" in e.classes and e.text == sender)
    return Click(ref=email.ref) if email else Terminate()


def webmail(goal: Goal, obs: Observation) -> Action:
    """Our example webmail app (examples/webmail): forward, reply, delete or star the email from ``by``."""
    fields = goal.fields
    to = _first(obs, lambda e: e.id == "to")
    if to is not None:  # composing
        if fields["task"] == "forward" and to.value != fields["to"]:
            return Type(ref=to.ref, text=fields["to"])
        message = _first(obs, lambda e: e.id == "message")
        if fields["task"] == "reply" and message is not None and message.value != fields["message"]:
            return Type(ref=message.ref, text=fields["message"])
        send = _first(obs, lambda e: e.id == "send")
        return Click(ref=send.ref) if send else Terminate()
    action_button = _first(obs, lambda e: e.id == fields["task"])
    if action_button is not None:  # an email is open
        return Click(ref=action_button.ref)
    sender = _first(obs, lambda e: "sender" in e.classes and e.text == fields["by"])
    return Click(ref=sender.ref) if sender else Terminate()


SOLVERS: dict[str, Solver] = {
    "click-button": Solver(click_button),
    "login-user": Solver(login_user),
    "click-checkboxes": Solver(click_checkboxes),
    "enter-text": Solver(enter_text),
    "click-dialog": Solver(click_dialog),
    "email-inbox-forward-nl": Solver(email_inbox_forward),
    "site:webmail": Solver(webmail),
}
