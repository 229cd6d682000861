"""A task on a site described by a JSON spec: a site of our own, or an app we cannot modify.

The site is served from a folder on 127.0.0.1. The spec says how an episode starts (which page, a goal, the
set-up the goal needs) and how it ends (a success predicate over the page, an optional ``done``, ``max_steps``).
``examples/webmail/task.json`` is a site of our own, whose page draws the goal itself::

    {"name": "webmail", "url": "index.html", "seeded_url": "index.html?seed={seed}&split={split}",
     "goal": "webmail.randomGoal()", "success": "webmail.check(goal)",
     "done": "webmail.sent.length > 0", "max_steps": 8}

``examples/todomvc/todomvc.json`` is a family of apps we cannot modify (52 TodoMVC implementations)::

    {"name": "todomvc", "source": {"npm": "todomvc@0.1.1"},       # fetched by `webagent sites fetch`
     "pages": {"vanillajs": "examples/vanillajs/index.html", ...},  # or {"glob": "examples/*/index.html"}
     "fresh_context": true,                                        # no state from the last episode
     "goals": {...},                                               # the seeded sampler, see site_goals.py
     "setup": {...},                                               # items entered through the UI, site_setup.py
     "prelude": [...], "success": "achieved(goal, setup)", "max_steps": 10}

Task names: ``site:SPEC.json`` (every page of the spec, one drawn per episode from the seed), ``site:SPEC.json#react``
(one page), ``site:SPEC.json#vanillajs,react`` (those pages). JS expressions (``success``, ``done``,
``describe``) run after ``prelude``'s statements, with ``goal`` bound to ``{utterance, fields}`` and ``setup`` to
the items the set-up entered (``[]`` when it entered none); the set-up's ``check`` sees ``setup`` only.
"""

from __future__ import annotations

import random
import time
import zlib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from webagent.browser import AsyncBrowserPage, NavigationError, origin_of
from webagent.core import Goal
from webagent.core.errors import WebAgentError
from webagent.core.limits import DEFAULT_MAX_STEPS
from webagent.tasks.base import Split, TaskOutcome
from webagent.tasks.provision import NpmSource, provisioned, site_cache_dir
from webagent.tasks.server import StaticServer
from webagent.tasks.site_goals import GoalSampler, Item, SiteGoal, SiteGoalError
from webagent.tasks.site_setup import Script, SiteSetup, clean_slate, run_setup, script

SITE_PREFIX = "site:"
PAGES_MARK = "#"  # site:SPEC.json#vanillajs,react
PAGES_SEPARATOR = ","
ALL_PAGES = "*"  # site:SPEC.json#* says "every page" as a bare site:SPEC.json does
# The reward of an episode whose page left the site (a link to another site, offline an error page).
LEFT_SITE_REWARD = -1.0
RESET_NAVIGATION_TRIES = 3


class SiteSpecError(WebAgentError, ValueError):
    """A site task spec that cannot be read or is invalid."""


class SiteNotProvisionedError(SiteSpecError):
    """A spec whose files come from elsewhere (``source``) and have not been fetched yet."""


class PageGlob(BaseModel):
    """Pages found by a glob under the root; each is named by the part of its path the ``*`` matched."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    glob: str = Field(description="e.g. examples/*/index.html: exactly one path segment is `*`")
    exclude: list[str] = Field(default_factory=list, description="names to leave out")

    @model_validator(mode="after")
    def _one_star(self) -> PageGlob:
        if [part for part in self.glob.split("/") if "*" in part] != ["*"]:
            raise ValueError(f"pages.glob {self.glob!r}: exactly one path segment must be `*`")
        return self

    def resolve(self, root: Path) -> dict[str, str]:
        at = self.glob.split("/").index("*")
        found = {path.relative_to(root).parts[at]: path.relative_to(root).as_posix() for path in root.glob(self.glob)}
        return {name: found[name] for name in sorted(found) if name not in self.exclude}


class Viewport(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    width: int = Field(ge=100, le=4096)
    height: int = Field(ge=100, le=4096)


class SiteSpec(BaseModel):
    """See the module docstring. The JSON Schema: ``SiteSpec.model_json_schema()`` (``webagent sites schema``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    source: NpmSource | None = Field(default=None, description="where the files come from, when not shipped")
    root: Path = Field(default=Path("."), description="folder served over http: relative to the spec file, or to "
                                                      "the fetched package when there is a source")
    url: str = Field(default="index.html", description="page for an unseeded episode (a user's own goal)")
    pages: PageGlob | dict[str, str] | None = Field(default=None, union_mode="left_to_right",
                                                    description="named pages of a family of apps, or a glob")
    excluded_pages: dict[str, str] = Field(default_factory=dict, description="pages of the family left out, and "
                                                                             "why (for people; never drawn)")
    seeded_url: str | None = Field(default=None, description="page for seed N, with {seed} and {split} placeholders")
    goal: str | None = Field(default=None, description="JS expression giving a random {utterance, fields}")
    goals: GoalSampler | None = Field(default=None, description="the spec's own seeded goal sampler")
    parse_goal: str | None = Field(default=None, description="JS expression turning `utterance` into fields")
    prelude: Script | None = Field(default=None, description="JS statements run before every expression")
    success: Script = Field(description="JS boolean expression: the goal was achieved")
    done: Script | None = Field(default=None, description="JS boolean expression: the episode is over either way")
    describe: Script | None = Field(default=None, description="JS expression saying what was done, for the outcome")
    setup: SiteSetup | None = Field(default=None, description="what is entered through the UI before an episode")
    fresh_context: bool = Field(default=False, description="clear the origin's cookies and storage before each "
                                                           "episode (apps that keep their state in localStorage)")
    viewport: Viewport | None = Field(default=None, description="page size the site is laid out for (default: "
                                                                  "the browser's); set on the page at each reset")
    max_steps: int = Field(default=DEFAULT_MAX_STEPS, ge=1)
    max_time_s: float = Field(default=30.0, gt=0)

    @field_validator("pages", mode="before")
    @classmethod
    def _glob_is_a_glob(cls, value: object) -> object:
        # {"glob": ...} is also a valid name -> path mapping: read it as the glob it is, with the glob's errors.
        return PageGlob.model_validate(value) if isinstance(value, dict) and "glob" in value else value

    @model_validator(mode="after")
    def _one_goal_source(self) -> SiteSpec:
        if self.goals is not None and (self.goal is not None or self.parse_goal is not None):
            raise ValueError("give either goals (the spec's sampler) or the page's goal/parse_goal expressions")
        if isinstance(self.pages, dict) and set(self.pages) & set(self.excluded_pages):
            raise ValueError(f"pages {sorted(set(self.pages) & set(self.excluded_pages))} are also excluded")
        return self

    @classmethod
    def read(cls, path: str | Path) -> SiteSpec:
        """The spec as written (its root not resolved: what ``webagent sites fetch`` needs)."""
        path = Path(path)
        try:
            return cls.model_validate_json(path.read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise SiteSpecError(f"{path}: no such site spec") from exc
        except ValidationError as exc:
            raise SiteSpecError(f"{path}: invalid site spec: {exc}") from exc

    @classmethod
    def load(cls, path: str | Path) -> SiteSpec:
        """The spec with its root resolved to a folder that exists and its pages listed."""
        path = Path(path)
        spec = cls.read(path)
        if spec.source is not None:
            base = provisioned(spec)
            if base is None:
                raise SiteNotProvisionedError(
                    f"{path}: the site's files ({spec.source.npm}) are not fetched yet: run "
                    f"`webagent sites fetch {path}` (they go to {site_cache_dir(spec)})")
        else:
            base = path.parent
        root = spec.root if spec.root.is_absolute() else (base / spec.root).resolve()
        if not root.is_dir():
            raise SiteSpecError(f"{path}: root {root} is not a folder")
        pages = spec.pages.resolve(root) if isinstance(spec.pages, PageGlob) else spec.pages
        if pages is not None:
            pages = {name: page for name, page in pages.items() if name not in spec.excluded_pages}
        if spec.pages is not None and not pages:
            raise SiteSpecError(f"{path}: pages {spec.pages} lists no page under {root}")
        return spec.model_copy(update={"root": root, "pages": pages})

    def page_names(self, wanted: list[str] | None = None) -> list[str]:
        """The pages an episode is drawn from: ``wanted`` (None: all of them), checked against the spec."""
        if not isinstance(self.pages, dict):
            if wanted:
                raise SiteSpecError(f"site {self.name!r} has no named pages (asked for {wanted})")
            return []
        if not wanted or wanted == [ALL_PAGES]:
            return list(self.pages)
        unknown = [name for name in wanted if name not in self.pages]
        if unknown:
            raise SiteSpecError(f"site {self.name!r} has no page {', '.join(map(repr, unknown))} "
                                f"(it has {', '.join(self.pages)})")
        return wanted


def split_site_ref(ref: str) -> tuple[str, list[str] | None]:
    """``examples/todomvc/todomvc.json#vanillajs,react`` -> (the spec's path, the page names); no ``#``: None."""
    ref = ref.removeprefix(SITE_PREFIX)
    path, mark, names = ref.partition(PAGES_MARK)
    if not mark:
        return path, None
    return path, [name.strip() for name in names.split(PAGES_SEPARATOR) if name.strip()]


_servers: dict[Path, StaticServer] = {}


def _server_for(root: Path) -> StaticServer:
    """One static server per site folder per process, like the MiniWoB server."""
    if root not in _servers:
        _servers[root] = StaticServer(root)
    return _servers[root]


class SiteTask:
    """A seeded task on a site (see the module docstring). Success is +1, a finished episode that did not
    succeed is -1, and so are running past ``max_time_s`` and leaving the site's origin.

    ``goal`` fixes the goal (the runtime's case): a language-only goal gets its fields from the spec's phrasings
    (or the page's ``parse_goal``). ``pages`` picks pages of a family; ``url`` runs on that page instead of the
    spec's own (an implementation served elsewhere); ``max_time_s`` overrides the spec's (a person recording)."""

    def __init__(self, spec: SiteSpec, page: AsyncBrowserPage, goal: Goal | None = None, *,
                 pages: list[str] | None = None, url: str | None = None, max_time_s: float | None = None) -> None:
        self.spec = spec
        self.name = f"{SITE_PREFIX}{spec.name}"
        self.page = page
        self.max_time_s = spec.max_time_s if max_time_s is None else max_time_s
        self.fixed_goal = goal
        self.pages = spec.page_names(pages)
        self.fixed_url = url
        self.goal: Goal | None = None
        self.items: list[Item] = []  # what the set-up entered this episode (`setup` in the spec's JS)
        self.page_name: str | None = None  # the family member of this episode
        self.origin: str | None = None  # the episode's site: leaving it ends the episode
        self._started = 0.0

    @property
    def server(self) -> StaticServer:
        return _server_for(self.spec.root)

    def url(self, seed: int | None, split: Split) -> str:
        if self.fixed_url is not None:
            return self.fixed_url
        if self.page_name is not None:
            assert isinstance(self.spec.pages, dict)
            return self.server.base_url + self.spec.pages[self.page_name]
        if seed is None or self.spec.seeded_url is None:
            return self.server.base_url + self.spec.url
        return self.server.base_url + self.spec.seeded_url.format(seed=seed, split=split)

    def _rng(self, seed: int | None) -> random.Random:
        if seed is not None:
            return random.Random(seed)
        if self.fixed_goal is not None:  # the same words get the same page and set-up, run after run
            return random.Random(zlib.crc32(str(self.fixed_goal).encode()))
        return random.Random()

    async def reset(self, seed: int | None = None, split: Split = "train") -> Goal:
        rng = self._rng(seed)
        self.page_name = rng.choice(self.pages) if self.pages and self.fixed_url is None else None
        drawn = self._sampled_goal(rng, split) if self.spec.goals is not None else None
        url = self.url(seed, split)
        self.origin = origin_of(url)
        size = None if self.spec.viewport is None else self.spec.viewport.model_dump()
        if size is not None and self.page.raw.viewport_size != size:  # past a narrower window no click reaches
            await self.page.raw.set_viewport_size(size)
        for attempt in range(RESET_NAVIGATION_TRIES):
            try:
                if self.spec.fresh_context:
                    await clean_slate(self.page, url)
                await self.page.goto(url)
                break
            except NavigationError:
                # A navigation the last episode's page had started (a submit, a redirect) can still land and
                # interrupt ours: the page is ours again after it, so go again.
                if attempt == RESET_NAVIGATION_TRIES - 1:
                    raise
        if drawn is not None:
            self.goal, self.items = drawn.goal, drawn.items
        elif self.fixed_goal is not None:
            self.goal, self.items = await self._with_fields(self.fixed_goal), []
        elif self.spec.goal is not None:
            value = await self.page.evaluate(f"() => ({self.spec.goal})")
            self.goal, self.items = Goal(utterance=value.get("utterance"), fields=_fields(value["fields"])), []
        else:
            raise SiteSpecError(f"site {self.spec.name!r} has no goal expression: pass a goal")
        if self.spec.setup is not None:
            await run_setup(self.page, self.spec.setup, self.items, self._prelude())
        self._started = time.monotonic()  # max_time_s is the agent's time, set-up not included
        return self.goal

    def _sampled_goal(self, rng: random.Random, split: Split) -> SiteGoal:
        sampler = self.spec.goals
        assert sampler is not None
        goal = self.fixed_goal
        if goal is None:
            return sampler.sample(rng, split)
        fields = {k: v for k, v in goal.fields.items() if k != sampler.kind_field}
        kind = goal.fields.get(sampler.kind_field)
        if kind is None:
            parsed = sampler.parse(goal.utterance or "")
            if parsed is None:
                raise SiteGoalError(f"site {self.spec.name!r}: {str(goal)!r} is none of its goals; say it like "
                                    + "; ".join(repr(p) for p in sampler.phrasings("train")[:6]))
            kind, fields = parsed[0], {**parsed[1], **fields}
        return sampler.for_fields(kind, fields, goal.utterance, rng, split)

    async def _with_fields(self, goal: Goal) -> Goal:
        if goal.fields or not self.spec.parse_goal:
            return goal
        fields = await self.page.evaluate(f"(utterance) => ({self.spec.parse_goal})", goal.utterance)
        if not fields or not _fields(fields):
            return goal
        return Goal(utterance=goal.utterance, fields=_fields(fields))

    def _prelude(self) -> str:
        return script(self.spec.prelude) or ""

    def _outcome_js(self) -> str:
        """One page call per step: success, done and (once over) what happened."""
        spec = self.spec
        done = f"Boolean({script(spec.done)})" if spec.done else "false"
        describe = script(spec.describe) or "null"
        return (f"({{goal, setup}}) => {{ {self._prelude()}\n"
                f" const success = goal.fields && Object.keys(goal.fields).length > 0 && Boolean({script(spec.success)});"
                f" const over = success || {done};"
                f" return {{success, over, describe: over ? ({describe}) : null}}; }}")

    def left_site(self, url: str | None = None, leaving: str | None = None) -> TaskOutcome | None:
        """The failure of an episode whose page is no longer on the site, or is on its way elsewhere (a link to
        another site; offline, the browser's error page), or None while it stays. ``url``: the page's (default:
        the browser's URL now); ``leaving``: where a navigation the page started is going."""
        if self.origin is None:
            return None
        url = self.page.url if url is None else url
        if origin_of(url) != self.origin:
            return TaskOutcome(reward=LEFT_SITE_REWARD, done=True, reason=f"left the site: the page went to {url}")
        if leaving is not None and origin_of(leaving) != self.origin:
            return TaskOutcome(reward=LEFT_SITE_REWARD, done=True, reason=f"left the site: the page was going to {leaving}")
        return None

    async def outcome(self) -> TaskOutcome | None:
        if self.goal is None:
            return None
        left = self.left_site()
        if left is not None:
            return left
        state = await self.page.evaluate(self._outcome_js(), {
            "goal": {"utterance": self.goal.utterance, "fields": self.goal.fields}, "setup": self.items})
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


def _fields(value: dict[str, object]) -> dict[str, str]:
    """Goal fields from the page: a null field is absent, not the string "None"."""
    return {str(k): str(v) for k, v in value.items() if v is not None}
