"""A task on a site of your own, described by a small JSON spec next to the site's files.

The site is served from its folder on 127.0.0.1; JavaScript expressions in the spec draw a seeded goal, say when
the episode is over and whether it succeeded. ``examples/webmail/task.json`` is the worked example::

    {"name": "webmail", "url": "index.html", "seeded_url": "index.html?seed={seed}&split={split}",
     "goal": "webmail.randomGoal()", "success": "webmail.check(goal)",
     "done": "webmail.sent.length > 0", "max_steps": 8}
"""

from __future__ import annotations

import time
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from webagent.browser import BrowserPage
from webagent.core import Goal
from webagent.core.errors import WebAgentError
from webagent.tasks.base import Split, TaskOutcome
from webagent.tasks.server import StaticServer

SITE_PREFIX = "site:"


class SiteSpecError(WebAgentError, ValueError):
    """A site task spec that cannot be read or is invalid."""


class SiteSpec(BaseModel):
    """Expressions are evaluated in the page; ``goal`` is bound to ``{utterance, fields}`` in ``success``/``done``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    root: Path = Field(description="folder served over http (relative paths: to the spec file)")
    url: str = Field(default="index.html", description="page for an unseeded episode (a user's own goal)")
    seeded_url: str | None = Field(default=None, description="page for seed N, with {seed} and {split} placeholders")
    goal: str | None = Field(default=None, description="JS expression giving a random {utterance, fields}")
    parse_goal: str | None = Field(default=None, description="JS expression turning `utterance` into fields")
    success: str = Field(description="JS boolean expression: the goal was achieved")
    done: str | None = Field(default=None, description="JS boolean expression: the episode is over either way")
    describe: str | None = Field(default=None, description="JS expression saying what was done, for the outcome")
    max_steps: int = Field(default=10, ge=1)
    max_time_s: float = Field(default=30.0, gt=0)

    @classmethod
    def load(cls, path: str | Path) -> SiteSpec:
        path = Path(path)
        try:
            spec = cls.model_validate_json(path.read_text(encoding="utf-8"), context=None)
        except FileNotFoundError as exc:
            raise SiteSpecError(f"{path}: no such site spec") from exc
        except ValidationError as exc:
            raise SiteSpecError(f"{path}: invalid site spec: {exc}") from exc
        root = spec.root if spec.root.is_absolute() else (path.parent / spec.root).resolve()
        if not root.is_dir():
            raise SiteSpecError(f"{path}: root {root} is not a folder")
        return spec.model_copy(update={"root": root})


_servers: dict[Path, StaticServer] = {}


def _server_for(root: Path) -> StaticServer:
    """One static server per site folder per process, like the MiniWoB server."""
    if root not in _servers:
        _servers[root] = StaticServer(root)
    return _servers[root]


class SiteTask:
    """A seeded task on a site of your own (see the module docstring). Success is +1, a finished episode that
    did not succeed is -1, and so is running past ``max_time_s``. ``goal`` fixes the goal (the runtime's case);
    a language-only goal gets its fields from the spec's ``parse_goal`` when the site offers one."""

    def __init__(self, spec: SiteSpec, page: BrowserPage, goal: Goal | None = None) -> None:
        self.spec = spec
        self.name = f"{SITE_PREFIX}{spec.name}"
        self.page = page
        self.max_time_s = spec.max_time_s
        self.fixed_goal = goal
        self.server = _server_for(spec.root)
        self.goal: Goal | None = None
        self._started = 0.0

    def url(self, seed: int | None, split: Split) -> str:
        if seed is None or self.spec.seeded_url is None:
            return self.server.base_url + self.spec.url
        return self.server.base_url + self.spec.seeded_url.format(seed=seed, split=split)

    async def reset(self, seed: int | None = None, split: Split = "train") -> Goal:
        await self.page.goto(self.url(seed, split))
        self._started = time.monotonic()
        if self.fixed_goal is not None:
            self.goal = await self._with_fields(self.fixed_goal)
        elif self.spec.goal is not None:
            drawn = await self.page.evaluate(f"() => ({self.spec.goal})")
            self.goal = Goal(utterance=drawn.get("utterance"), fields={str(k): str(v) for k, v in drawn["fields"].items()})
        else:
            raise SiteSpecError(f"site {self.spec.name!r} has no goal expression: pass a goal")
        return self.goal

    async def _with_fields(self, goal: Goal) -> Goal:
        if goal.fields or not self.spec.parse_goal:
            return goal
        fields = await self.page.evaluate(f"(utterance) => ({self.spec.parse_goal})", goal.utterance)
        if not fields:
            return goal
        return Goal(utterance=goal.utterance, fields={str(k): str(v) for k, v in fields.items()})

    def _outcome_js(self) -> str:
        """One page call per step: success, done and (once over) what happened."""
        spec = self.spec
        done = f"Boolean({spec.done})" if spec.done else "false"
        describe = spec.describe or "null"
        return (f"(goal) => {{ const success = goal.fields && Object.keys(goal.fields).length > 0 && Boolean({spec.success});"
                f" const over = success || {done};"
                f" return {{success, over, describe: over ? ({describe}) : null}}; }}")

    async def outcome(self) -> TaskOutcome | None:
        if self.goal is None:
            return None
        state = await self.page.evaluate(self._outcome_js(), {"utterance": self.goal.utterance, "fields": self.goal.fields})
        if state["success"]:
            return TaskOutcome(reward=1.0, done=True, reason=state["describe"] or "success check passed")
        if state["over"]:
            return TaskOutcome(reward=-1.0, done=True,
                               reason=f"{state['describe'] or 'episode over'} (not the goal)")
        if time.monotonic() - self._started > self.max_time_s:
            return TaskOutcome(reward=-1.0, done=True, reason="timed out")
        return None

    async def close(self) -> None:
        await self.page.close()
