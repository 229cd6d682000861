"""One run of an exported policy on a page, written once as a generator of page requests ("sans-IO").

The loop yields what it needs from the page (``Observe``, ``Act``, ``Evaluate``, ``Screenshot``, ``TaskOutcome``)
and receives the answer; ``drivers.py`` answers them synchronously (a user's Playwright sync Page) or
asynchronously (our BrowserPage, a Playwright async Page). So the safety rules below hold on every path:

  check the goal's words against the policy's training goals (refuse before any page call)
  observe -> stop if the task is over / the page left the allowed origins / the step or time limit is reached
          -> on the first page: refuse a goal whose page slots are not on it
          -> featurize -> ONNX -> greedy action -> stop when the policy's stop head judges the goal done
             (p(stop) > 0.5, before acting), on Terminate, on a repeat (same page, same action), on an action
             that would finish a block of actions a second time, on typed text that is not from the goal
          -> act (unless dry run) -> observe ...
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from webagent.browser import InvalidOriginError, PageSnapshot, origin_of, parse_origin
from webagent.core.actions import Action, ElementAction, Press, Terminate, Type, history_of
from webagent.core.errors import WebAgentError
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.policies.featurizer_config import FeaturizationError
from webagent.policies.goal_profile import GoalRefused, Grounding, check_page, check_text, check_words
from webagent.policies.goal_units import goal_units
from webagent.runtime.errors import GoalNotSupportedError, GoalRefusedError, UnsafeActionError
from webagent.runtime.inference import OnnxPolicy
from webagent.core.limits import MAX_SECONDS_LIMIT, MAX_STEPS_LIMIT
from webagent.runtime.result import RunResult, StepRecord, StepTimings, StopReason

FieldParser = str | Callable[[str], dict[str, str]]




@dataclass(frozen=True)
class RunOptions:
    """Everything a run can be told, in one place. ``None`` limits come from the policy manifest."""

    max_steps: int | None = None
    max_seconds: float | None = None  # wall-clock limit of the whole run
    allowed_origins: tuple[str, ...] | None = None  # besides the start page's origin
    dry_run: bool = False  # choose the first action and report it, act on nothing
    success: str | None = None  # JS boolean expression; `goal` is bound to {utterance, fields}
    fields: FieldParser | None = None  # utterance -> fields for a structured-goal policy (JS expression or callable)
    max_repeats: int = 2  # the same action chosen on the same page this many times = no progress
    screenshots: Path | None = None  # folder for one PNG per step, taken before the step's action
    on_step: Callable[[StepRecord], None] | None = None
    check_goal: bool = True  # refuse goals unlike the policy's training goals (see policies/goal_profile.py)
    # end the run when the policy's stop head judges the goal done (a policy without one never stops this way);
    # False: only a success check, the task's outcome or a limit ends it; None (Agent.run's default): on only when
    # the run has no success check of its own, for which the stop head stands in
    learned_stop: bool | None = None

    def __post_init__(self) -> None:
        if self.max_steps is not None and (isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int)
                                           or not 1 <= self.max_steps <= MAX_STEPS_LIMIT):
            raise ValueError(f"max_steps must be an integer from 1 to {MAX_STEPS_LIMIT}, got {self.max_steps!r}")
        if self.max_seconds is not None and (isinstance(self.max_seconds, bool)
                                             or not isinstance(self.max_seconds, int | float)
                                             or not 0 < self.max_seconds <= MAX_SECONDS_LIMIT):
            raise ValueError(f"max_seconds must be a number in (0, {MAX_SECONDS_LIMIT:g}], got {self.max_seconds!r}")
        if isinstance(self.max_repeats, bool) or not isinstance(self.max_repeats, int) or self.max_repeats < 1:
            raise ValueError(f"max_repeats must be a positive integer, got {self.max_repeats!r}")
        if self.learned_stop is not None and not isinstance(self.learned_stop, bool):
            raise ValueError(f"learned_stop must be True, False or None, got {self.learned_stop!r}")
        if self.allowed_origins is not None:  # InvalidOriginError unless each is scheme://host[:port]
            if isinstance(self.allowed_origins, str | bytes):
                raise InvalidOriginError(f"allowed_origins is a list of origins, not str {self.allowed_origins!r}")
            object.__setattr__(self, "allowed_origins", tuple(parse_origin(o) for o in self.allowed_origins))


# --- page requests ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Observe:
    pass


@dataclass(frozen=True)
class Act:
    action: ElementAction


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


@dataclass(frozen=True)
class LockOrigins:
    """Ask the driver to keep the page on these origins for the rest of the run: navigations elsewhere are
    blocked before they leave the browser and show in the snapshots' ``refused``."""

    allowed: frozenset[str]


Request = Observe | Act | Evaluate | Screenshot | TaskOutcome | LockOrigins


@dataclass
class ActFailed:
    """What a driver answers to ``Act`` when the page refused the action (instead of raising into the loop)."""

    error: WebAgentError


# --- goals ----------------------------------------------------------------------------------------------------


def as_goal(goal: str | dict[str, str] | Goal) -> Goal:
    """A Goal from what a caller gave; GoalNotSupportedError for an empty goal or one with control characters."""
    try:
        if isinstance(goal, Goal):
            utterance, fields = goal.utterance, goal.fields
        elif isinstance(goal, dict):
            utterance, fields = None, {str(k): str(v) for k, v in goal.items()}
        elif isinstance(goal, str):
            utterance, fields = goal, {}
        else:
            raise GoalNotSupportedError(f"a goal is a string, a dict of fields or a Goal, not {type(goal).__name__}")
        if utterance is not None and (utterance.strip() or not fields):
            utterance = check_text(utterance)
        for key, value in fields.items():
            check_text(key, "goal's field name")
            check_text(value, f"goal's field {key!r}")
        return goal if isinstance(goal, Goal) else Goal(utterance=utterance, fields=fields)
    except GoalRefused as error:
        raise GoalNotSupportedError(f"unusable goal {goal!r}: {error}; give an instruction or at least one field"
                                    ) from error
    except ValueError as error:
        raise GoalNotSupportedError(f"empty goal {goal!r}: give an instruction or at least one field") from error


def ground_goal(goal: Goal, policy: OnnxPolicy) -> Grounding | None:
    """How ``goal`` fits the policy's training goals (None when the manifest has no goal profile);
    GoalRefusedError when it does not."""
    profile = policy.manifest.goal_profile
    if profile is None:
        return None
    view = Goal(utterance=goal.utterance) if policy.manifest.goal_kind == "language" and goal.utterance else goal
    try:
        return check_words(view, profile)
    except GoalRefused as error:
        raise refused_by(policy, error) from error


def refused_by(policy: OnnxPolicy, error: GoalRefused) -> GoalRefusedError:
    return GoalRefusedError(f"policy {policy.manifest.name!r} refuses the goal: {error}")


def check_goal(goal: Goal, policy: OnnxPolicy, can_parse: bool, ground: bool = True) -> Goal:
    """The goal in the form the policy takes; GoalNotSupportedError when it cannot take it, GoalRefusedError when
    it is unlike the goals the policy was trained on (nothing acted yet)."""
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
    if ground and (kind == "language" or goal.kind == "structured"):  # a structured goal waits for its fields
        ground_goal(goal, policy)
    return goal


def check_typed_text(action: Action, goal: Goal) -> None:
    """Typed text must come from the goal (a field value or a piece of the utterance); decoding guarantees it,
    and this check keeps a future decoder from typing anything else into a real page."""
    if isinstance(action, Type) and action.text not in goal.fields.values() and action.text not in (goal.utterance or ""):
        raise UnsafeActionError(f"{action}: the text is not part of the goal {str(goal)!r}; refusing to type it")


# --- safety helpers -------------------------------------------------------------------------------------------


def fingerprint(snapshot: PageSnapshot) -> int:
    """What the policy can see of a page: the same fingerprint means the same observation (and action)."""
    return hash((origin_of(snapshot.url), urlsplit(snapshot.url).path, tuple(
        (e.ref, e.tag, e.text, e.value, e.checked, e.focused, e.tampered, e.left, e.top) for e in snapshot.elements)))


def repeated_block(done: list[tuple[str, ...]], candidate: tuple[str, ...]) -> int:
    """The length k >= 2 of a block of actions that ``candidate`` would finish doing a second time: the last k-1
    actions and it equal k earlier consecutive actions (not all alike: one action again is ``max_repeats``'s
    business). 0 when there is none. A forward that was sent is not sent again.

    Only the shortest such k needs looking for: a longer repeated block ends in a repeated shorter one. That is
    one more than the run of ``candidate`` at the end (so the block is not all alike), and at least 2."""
    sequence = [*done, candidate]
    n = len(sequence)
    run = 1
    while run < n and sequence[n - 1 - run] == candidate:
        run += 1
    k = max(2, run + 1)
    block = sequence[n - k:]
    # an earlier block ends at `end` and must not overlap this one: end <= n - 1 - k
    return k if any(sequence[end - k + 1:end + 1] == block for end in range(k - 1, n - k)
                    if sequence[end] == candidate) else 0


def target_of(action: Action, obs: Observation) -> tuple[str, str]:
    element = None if isinstance(action, Terminate) else obs.element(action.ref)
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
    max_seconds = options.max_seconds if options.max_seconds is not None else limits.max_seconds
    extra = options.allowed_origins if options.allowed_origins is not None else limits.allowed_origins
    allowed = {origin_of(start_url), *(parse_origin(o) for o in extra)}
    yield LockOrigins(frozenset(allowed))
    if goal.kind == "language" and policy.manifest.goal_kind == "structured":
        goal = yield from _parse_fields(goal, policy, options.fields, options.check_goal)
    grounding = ground_goal(goal, policy) if options.check_goal else None
    steps: list[StepRecord] = []
    signatures: list[tuple[str, ...]] = []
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
        url = snapshot.url  # the browser's, whatever the page's scripts say
        # Before anything trusts the page (its outcome included): is it still where the run may be?
        if snapshot.refused:
            return finish("left_origin", f"{snapshot.refused[0]}, outside {sorted(allowed)}{_allow_hint(url)}", False)
        if origin_of(url) not in allowed:
            return finish("left_origin", f"the page went to {url}, outside {sorted(allowed)}{_allow_hint(url)}",
                          False)
        outcome = yield from _outcome(snapshot, goal, options.success)
        if outcome is not None:
            success, reason = outcome
            return finish("success" if success else "failure", reason, success)
        if len(steps) >= max_steps:
            return finish("step_limit", f"{max_steps} steps without success", None if options.success is None else False)
        if time.perf_counter() - started >= max_seconds:
            return finish("time_limit", f"{max_seconds:g} s without success", None if options.success is None else False)
        obs = Observation(goal=goal, elements=snapshot.elements, url=url, step=len(steps),
                          history=history_of([s.action for s in steps if s.acted]))
        if grounding is not None and not steps:
            try:
                check_page(grounding, obs)
            except GoalRefused as error:
                raise refused_by(policy, error) from error
        decision = policy.decide(obs, learned_stop=options.learned_stop is not False)
        action = decision.action
        if decision.stop:  # the goal looks done: acting again could undo it (or send a form twice)
            return finish("policy_done", f"the policy judged the goal done (p(stop) = {decision.stop_p:.2f}), "
                                         f"instead of {action}", None if options.success is None else False)
        if isinstance(action, Terminate):
            return finish("policy_ended", "the policy ended the episode (no target on the page)")
        check_typed_text(action, goal)
        key = (fingerprint(snapshot), str(action))
        seen[key] += 1
        if seen[key] >= options.max_repeats:
            return finish("no_progress", f"{action} chosen again on an unchanged page")
        tag, text = target_of(action, obs)
        # the action as a person would describe it (refs change from page to page): kind, target, typed text / key
        signature = (type(action).__name__, tag, text,
                     action.text if isinstance(action, Type) else action.key if isinstance(action, Press) else "")
        repeated = repeated_block(signatures, signature)
        if repeated:
            return finish("repeated_sequence", f"{action} would repeat the last {repeated} actions, which were "
                                               "already done once")
        signatures.append(signature)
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


def _allow_hint(url: str) -> str:
    """How to let a run go where its page went (a start page that moves to https or www lands here too)."""
    origin = origin_of(url)
    return f" (to allow it: --allow-origin {origin}, or allowed_origins)" if "://" in url and origin != "about://" else ""


def _parse_fields(goal: Goal, policy: OnnxPolicy, parser: FieldParser | None, ground: bool
                  ) -> Generator[Request, Any, Goal]:
    assert goal.utterance is not None
    fields = (yield Evaluate(f"(utterance) => ({parser})", goal.utterance)) if isinstance(parser, str) else (
        parser(goal.utterance) if parser is not None else None)
    if not fields:
        raise GoalNotSupportedError(
            f"policy {policy.manifest.name!r} needs goal fields; the field parser found none in {goal.utterance!r}")
    parsed = Goal(utterance=goal.utterance, fields={str(k): str(v) for k, v in fields.items()})
    return check_goal(as_goal(parsed), policy, True, ground)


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
