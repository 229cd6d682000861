"""One run of an exported policy on a page, written once as a generator of page requests ("sans-IO").

The loop yields what it needs from the page (``Observe``, ``Act``, ``Evaluate``, ``Screenshot``, ``TaskOutcome``)
and receives the answer; ``drivers.py`` answers them synchronously (a user's Playwright sync Page) or
asynchronously (our BrowserPage, a Playwright async Page). So the safety rules below hold on every path:

  observe -> stop if the task is over / the page left the allowed origins / the step limit is reached
          -> featurize -> ONNX -> greedy action -> stop on Terminate, on a repeat (same page, same action), on
             typed text that is not from the goal -> act (unless dry run) -> observe ...
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from webagent.browser import PageSnapshot
from webagent.core.actions import Action, Click, Terminate, Type
from webagent.core.errors import WebAgentError
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.policies.featurizer_config import FeaturizationError
from webagent.policies.goal_units import goal_units
from webagent.runtime.errors import GoalNotSupportedError, UnsafeActionError
from webagent.runtime.inference import OnnxPolicy
from webagent.runtime.result import RunResult, StepRecord, StepTimings, StopReason

FieldParser = str | Callable[[str], dict[str, str]]


@dataclass(frozen=True)
class RunOptions:
    """Everything a run can be told, in one place. ``None`` limits come from the policy manifest."""

    max_steps: int | None = None
    allowed_origins: tuple[str, ...] | None = None  # besides the start page's origin
    dry_run: bool = False  # choose the first action and report it, act on nothing
    success: str | None = None  # JS boolean expression; `goal` is bound to {utterance, fields}
    fields: FieldParser | None = None  # utterance -> fields for a structured-goal policy (JS expression or callable)
    max_repeats: int = 2  # the same action chosen on the same page this many times = no progress
    screenshots: Path | None = None  # folder for one PNG per step, taken before the step's action
    on_step: Callable[[StepRecord], None] | None = None


# --- page requests ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Observe:
    pass


@dataclass(frozen=True)
class Act:
    action: Click | Type


@dataclass(frozen=True)
class Evaluate:
    js: str
    arg: Any = None


@dataclass(frozen=True)
class Screenshot:
    path: Path


@dataclass(frozen=True)
class TaskOutcome:
    """Ask the driver's task (site or MiniWoB task) for its outcome; answered (reward, reason) or None."""

    snapshot: PageSnapshot


Request = Observe | Act | Evaluate | Screenshot | TaskOutcome


@dataclass
class ActFailed:
    """What a driver answers to ``Act`` when the page refused the action (instead of raising into the loop)."""

    error: WebAgentError


# --- goals ----------------------------------------------------------------------------------------------------


def as_goal(goal: str | dict[str, str] | Goal) -> Goal:
    if isinstance(goal, Goal):
        return goal
    try:
        return Goal(fields=dict(goal)) if isinstance(goal, dict) else Goal(utterance=goal.strip())
    except ValueError as error:
        raise GoalNotSupportedError(f"empty goal {goal!r}: give an instruction or at least one field") from error


def check_goal(goal: Goal, policy: OnnxPolicy, can_parse: bool) -> Goal:
    """The goal in the form the policy takes; GoalNotSupportedError when it cannot take it (nothing acted yet)."""
    kind = policy.manifest.goal_kind
    if kind == "language" and goal.kind == "structured":
        if not goal.utterance:
            raise GoalNotSupportedError(f"policy {policy.manifest.name!r} takes a language goal; {goal} has no utterance")
        goal = Goal(utterance=goal.utterance)
    if kind == "structured" and goal.kind == "language" and not can_parse:
        raise GoalNotSupportedError(
            f"policy {policy.manifest.name!r} was trained on structured goals (fields); {str(goal)!r} is only an "
            "utterance and no field parser was given (pass fields= a JS expression or a callable, or a dict goal)"
        )
    try:
        goal_units(goal, policy.featurizer.config)
    except FeaturizationError as error:
        raise GoalNotSupportedError(f"policy {policy.manifest.name!r}: {error}") from error
    return goal


def check_typed_text(action: Action, goal: Goal) -> None:
    """Typed text must come from the goal (a field value or a piece of the utterance); decoding guarantees it,
    and this check keeps a future decoder from typing anything else into a real page."""
    if isinstance(action, Type) and action.text not in goal.fields.values() and action.text not in (goal.utterance or ""):
        raise UnsafeActionError(f"{action}: the text is not part of the goal {str(goal)!r}; refusing to type it")


# --- safety helpers -------------------------------------------------------------------------------------------


def origin_of(url: str) -> str:
    parts = urlsplit(url)
    return f"{parts.scheme}://{parts.netloc}".lower()


def fingerprint(snapshot: PageSnapshot) -> int:
    """What the policy can see of a page: the same fingerprint means the same observation (and action)."""
    return hash((origin_of(snapshot.url), urlsplit(snapshot.url).path, tuple(
        (e.ref, e.tag, e.text, e.value, e.checked, e.focused, e.tampered, e.left, e.top) for e in snapshot.elements)))


def target_of(action: Action, obs: Observation) -> tuple[str, str]:
    element = obs.element(action.ref) if isinstance(action, (Click, Type)) else None
    if element is None:
        return "", ""
    return element.tag, (element.text or element.value or element.id)[:80]


# --- the loop -------------------------------------------------------------------------------------------------


def episode(
    policy: OnnxPolicy, goal: Goal, options: RunOptions, start_url: str
) -> Generator[Request, Any, RunResult]:
    started = time.perf_counter()
    limits = policy.manifest.limits
    max_steps = options.max_steps if options.max_steps is not None else limits.max_steps
    extra = options.allowed_origins if options.allowed_origins is not None else limits.allowed_origins
    allowed = {origin_of(start_url), *(origin_of(o) if "://" in o else o.lower() for o in extra)}
    if goal.kind == "language" and policy.manifest.goal_kind == "structured":
        goal = yield from _parse_fields(goal, policy, options.fields)
    steps: list[StepRecord] = []
    seen: Counter[tuple[int, str]] = Counter()
    url = start_url

    def finish(stop: StopReason, reason: str, success: bool | None = None) -> RunResult:
        return RunResult(policy=policy.manifest.name, goal=goal, success=success, stop=stop, reason=reason,
                         steps=tuple(steps), start_url=start_url, end_url=url, dry_run=options.dry_run,
                         seconds=time.perf_counter() - started)

    while True:
        t0 = time.perf_counter()
        snapshot: PageSnapshot = yield Observe()
        observe_s = time.perf_counter() - t0
        url = snapshot.url
        outcome = yield from _outcome(snapshot, goal, options.success)
        if outcome is not None:
            success, reason = outcome
            return finish("success" if success else "failure", reason, success)
        if origin_of(url) not in allowed:
            return finish("left_origin", f"the page went to {url}, outside {sorted(allowed)}", False)
        if len(steps) >= max_steps:
            return finish("step_limit", f"{max_steps} steps without success", None if options.success is None else False)
        obs = Observation(goal=goal, elements=snapshot.elements, url=url, step=len(steps))
        decision = policy.decide(obs)
        action = decision.action
        if isinstance(action, Terminate):
            return finish("policy_ended", "the policy ended the episode (no target on the page)")
        check_typed_text(action, goal)
        key = (fingerprint(snapshot), str(action))
        seen[key] += 1
        if seen[key] >= options.max_repeats:
            return finish("no_progress", f"{action} chosen again on an unchanged page")
        tag, text = target_of(action, obs)
        shot = None
        if options.screenshots is not None and not options.dry_run:
            shot = options.screenshots / f"step-{len(steps):03d}.png"
            yield Screenshot(shot)
        t1 = time.perf_counter()
        failed = None if options.dry_run else (yield Act(action))
        timings = StepTimings(observe_ms=observe_s * 1e3, featurize_ms=decision.featurize_s * 1e3,
                              infer_ms=decision.infer_s * 1e3, act_ms=(time.perf_counter() - t1) * 1e3)
        record = StepRecord(index=len(steps), action=action, target_tag=tag, target_text=text, url=url,
                            acted=not options.dry_run and failed is None, timings=timings,
                            screenshot=None if shot is None else str(shot))
        steps.append(record)
        if options.on_step is not None:
            options.on_step(record)
        if options.dry_run:
            return finish("dry_run", "dry run: the action above was chosen, nothing was done")
        if isinstance(failed, ActFailed):
            return finish("action_failed", str(failed.error), None if options.success is None else False)


def _parse_fields(goal: Goal, policy: OnnxPolicy, parser: FieldParser | None) -> Generator[Request, Any, Goal]:
    assert goal.utterance is not None
    fields = (yield Evaluate(f"(utterance) => ({parser})", goal.utterance)) if isinstance(parser, str) else (
        parser(goal.utterance) if parser is not None else None)
    if not fields:
        raise GoalNotSupportedError(
            f"policy {policy.manifest.name!r} needs goal fields; the field parser found none in {goal.utterance!r}")
    return check_goal(Goal(utterance=goal.utterance, fields={str(k): str(v) for k, v in fields.items()}), policy, True)


def _outcome(snapshot: PageSnapshot, goal: Goal, success_js: str | None
             ) -> Generator[Request, Any, tuple[bool, str] | None]:
    """(success, reason) once the episode is over: a MiniWoB page's own reward, the success expression, or the
    driver's task; None while it runs."""
    if snapshot.miniwob is not None and snapshot.miniwob.done:
        return snapshot.miniwob.raw_reward > 0, f"MiniWoB reward {snapshot.miniwob.raw_reward:+g} ({snapshot.miniwob.reason})"
    if success_js is not None:
        arg = {"utterance": goal.utterance, "fields": goal.fields}
        if (yield Evaluate(f"(goal) => Boolean({success_js})", arg)):
            return True, f"success check passed: {success_js}"
    return (yield TaskOutcome(snapshot))
