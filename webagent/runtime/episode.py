"""One run of an exported policy on a page, written once as a generator of page requests ("sans-IO").

The loop yields what it needs from the page (``Observe``, ``Act``, ``Evaluate``, ``Screenshot``, ``AskOutcome``)
and receives the answer; ``drivers.py`` answers them synchronously (a user's Playwright sync Page) or
asynchronously (our AsyncBrowserPage, a Playwright async Page). So the safety rules below hold on every path:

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

from webagent.browser import InvalidOriginError, PageSnapshot, StaleRefError, origin_of, parse_origin
from webagent.core.actions import ElementAction, Press, Terminate, Type, history_of
from webagent.core.errors import WebAgentError
from webagent.core.failures import target_of
from webagent.core.goal import Goal
from webagent.core.observation import Observation
from webagent.policies.goal_profile import GoalRefused, Grounding, check_page
from webagent.runtime.errors import GoalNotSupportedError
from webagent.runtime.goals import ParsedGoal, as_goal, check_goal, check_typed_text, ground_goal, refused_by
from webagent.runtime.inference import Decision, OnnxPolicy
from webagent.core.limits import MAX_SECONDS_LIMIT, MAX_STEPS_LIMIT
from webagent.runtime.result import RunResult, StepRecord, StepTimings, StopReason

FieldParser = str | Callable[[str], dict[str, str]]
# Tries in a row whose target went stale between observing and acting before the run ends with "action_failed".
# Frameworks that render an event's result on a later tick (an editor opening after a double-click) leave the
# observed ref behind once; a page that keeps doing it is not settling.
MAX_STALE_RETRIES = 2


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
class AskOutcome:
    """Ask the driver's task (site or MiniWoB task) for its outcome; answered (success, reason) or None. A request,
    not the outcome itself (that is webagent.tasks.TaskOutcome, which the driver reads to answer it)."""

    snapshot: PageSnapshot


@dataclass(frozen=True)
class LockOrigins:
    """Ask the driver to keep the page on these origins for the rest of the run: navigations elsewhere are
    blocked before they leave the browser and show in the snapshots' ``refused``."""

    allowed: frozenset[str]


Request = Observe | Act | Evaluate | Screenshot | AskOutcome | LockOrigins


@dataclass
class ActFailed:
    """What a driver answers to ``Act`` when the page refused the action (instead of raising into the loop)."""

    error: WebAgentError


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


# --- the loop -------------------------------------------------------------------------------------------------


def episode(
    policy: OnnxPolicy, goal: Goal, options: RunOptions, start_url: str, parsed: ParsedGoal | None = None
) -> Generator[Request, Any, RunResult]:
    """One run of ``policy`` on ``goal`` from ``start_url``, as requests for a driver. ``parsed``: the fields its
    task or site spec read the goal as (``goals.ground_goal``)."""
    started = time.perf_counter()
    limits = policy.manifest.limits
    max_steps = options.max_steps if options.max_steps is not None else limits.max_steps
    max_seconds = options.max_seconds if options.max_seconds is not None else limits.max_seconds
    extra = options.allowed_origins if options.allowed_origins is not None else limits.allowed_origins
    allowed = {origin_of(start_url), *(parse_origin(o) for o in extra)}
    yield LockOrigins(frozenset(allowed))
    if goal.kind == "language" and policy.manifest.goal_kind == "structured":
        goal = yield from _parse_fields(goal, policy, options.fields, options.check_goal)
    grounding = ground_goal(goal, policy, parsed) if options.check_goal else None
    steps: list[StepRecord] = []
    signatures: list[tuple[str, ...]] = []
    seen: Counter[tuple[int, str]] = Counter()
    url = start_url
    stale = 0  # actions in a row whose target went stale before they landed

    def finish(stop: StopReason, reason: str, success: bool | None = None) -> RunResult:
        return RunResult(policy=policy.manifest.name, goal=goal, success=success, stop=stop, reason=reason,
                         steps=tuple(steps), start_url=start_url, end_url=url, dry_run=options.dry_run,
                         seconds=time.perf_counter() - started)

    while True:
        t0 = time.perf_counter()
        snapshot: PageSnapshot = yield Observe()
        observe_s = time.perf_counter() - t0
        url = snapshot.url  # the browser's, whatever the page's scripts say
        ending = yield from _page_ending(snapshot, allowed, goal, options.success)
        if ending is None:
            ending = _limit_ending(len(steps), max_steps, max_seconds, started, options)
        if ending is not None:
            return finish(*ending)
        obs = Observation(goal=goal, elements=snapshot.elements, url=url, step=len(steps),
                          history=history_of([s.action for s in steps if s.acted]))
        if grounding is not None and not steps:
            _check_first_page(grounding, obs, policy)
        decision = policy.decide(obs, learned_stop=options.learned_stop is not False)
        ending = _decision_ending(decision, goal, options)
        if ending is not None:
            return finish(*ending)
        target = target_of(decision.action, obs)
        ending = _repeat_ending(decision.action, snapshot, target, seen, signatures, options.max_repeats)
        if ending is not None:
            return finish(*ending)
        record, failed = yield from _step(decision, obs, target, observe_s, options)
        steps.append(record)
        if options.on_step is not None:
            options.on_step(record)
        if options.dry_run:
            return finish("dry_run", "dry run: the action above was chosen, nothing was done")
        if isinstance(failed, ActFailed):
            if not isinstance(failed.error, StaleRefError) or stale >= MAX_STALE_RETRIES:
                return finish("action_failed", str(failed.error), _unmet(options))
            stale += 1  # the page changed after it was observed (a framework rendering the last action late):
            continue  # look again and decide again; the failed try still counts as a step
        stale = 0


# --- the loop's steps -----------------------------------------------------------------------------------------

# How a run ends: its stop reason, why, and whether it succeeded (None: nothing said so either way).
Ending = tuple[StopReason, str, bool | None]


def _unmet(options: RunOptions) -> bool | None:
    """The success of a run that ended without its success check passing: False where it had one."""
    return None if options.success is None else False


def _page_ending(snapshot: PageSnapshot, allowed: set[str], goal: Goal, success_js: str | None
                 ) -> Generator[Request, Any, Ending | None]:
    """Whether the observed page ends the run: it left the allowed origins, or the task is over."""
    url = snapshot.url
    # Before anything trusts the page (its outcome included): is it still where the run may be?
    if snapshot.refused:
        return "left_origin", f"{snapshot.refused[0]}, outside {sorted(allowed)}{_allow_hint(url)}", False
    if origin_of(url) not in allowed:
        return "left_origin", f"the page went to {url}, outside {sorted(allowed)}{_allow_hint(url)}", False
    outcome = yield from _outcome(snapshot, goal, success_js)
    if outcome is not None:
        success, reason = outcome
        return "success" if success else "failure", reason, success
    return None


def _limit_ending(done: int, max_steps: int, max_seconds: float, started: float, options: RunOptions
                  ) -> Ending | None:
    if done >= max_steps:
        return "step_limit", f"{max_steps} steps without success", _unmet(options)
    if time.perf_counter() - started >= max_seconds:
        return "time_limit", f"{max_seconds:g} s without success", _unmet(options)
    return None


def _check_first_page(grounding: Grounding, obs: Observation, policy: OnnxPolicy) -> None:
    """Refuse a goal whose page slots are not on the first page (GoalRefusedError), before anything acts."""
    try:
        check_page(grounding, obs)
    except GoalRefused as error:
        raise refused_by(policy, error) from error


def _decision_ending(decision: Decision, goal: Goal, options: RunOptions) -> Ending | None:
    """Whether the policy's decision ends the run; UnsafeActionError for typed text that is not the goal's."""
    action = decision.action
    if decision.stop:  # the goal looks done: acting again could undo it (or send a form twice)
        return "policy_done", (f"the policy judged the goal done (p(stop) = {decision.stop_p:.2f}), "
                               f"instead of {action}"), _unmet(options)
    if isinstance(action, Terminate):
        return "policy_ended", "the policy ended the episode (no target on the page)", None
    check_typed_text(action, goal)
    return None


def _repeat_ending(action: ElementAction, snapshot: PageSnapshot, target: tuple[str, str],
                   seen: Counter[tuple[int, str]], signatures: list[tuple[str, ...]], max_repeats: int
                   ) -> Ending | None:
    """Whether ``action`` would make no progress: chosen again on an unchanged page, or finishing a block of
    actions a second time. Counts it in ``seen`` and, where it goes ahead, in ``signatures``."""
    key = (fingerprint(snapshot), str(action))
    seen[key] += 1
    if seen[key] >= max_repeats:
        return "no_progress", f"{action} chosen again on an unchanged page", None
    tag, text = target
    # the action as a person would describe it (refs change from page to page): kind, target, typed text / key
    signature = (type(action).__name__, tag, text,
                 action.text if isinstance(action, Type) else action.key if isinstance(action, Press) else "")
    repeated = repeated_block(signatures, signature)
    if repeated:
        return "repeated_sequence", (f"{action} would repeat the last {repeated} actions, which were "
                                     "already done once"), None
    signatures.append(signature)
    return None


def _step(decision: Decision, obs: Observation, target: tuple[str, str], observe_s: float, options: RunOptions
          ) -> Generator[Request, Any, tuple[StepRecord, ActFailed | None]]:
    """Take the decided action (a screenshot first, if asked for; nothing on a dry run): its record, and the
    driver's ActFailed where the page refused it."""
    action, (tag, text), index = decision.action, target, obs.step
    shot = None
    if options.screenshots is not None and not options.dry_run:
        shot = options.screenshots / f"step-{index:03d}.png"
        yield Screenshot(shot)
    t1 = time.perf_counter()
    failed = None if options.dry_run else (yield Act(action))
    timings = StepTimings(observe_ms=observe_s * 1e3, featurize_ms=decision.featurize_s * 1e3,
                          infer_ms=decision.infer_s * 1e3, act_ms=(time.perf_counter() - t1) * 1e3)
    record = StepRecord(index=index, action=action, target_tag=tag, target_text=text, url=obs.url,
                        acted=not options.dry_run and failed is None, timings=timings,
                        screenshot=None if shot is None else str(shot))
    return record, failed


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
    return (yield AskOutcome(snapshot))
