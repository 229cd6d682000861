"""Turning a task spec string into a task: ``miniwob:<name>`` or a URL."""

from __future__ import annotations

from typing import Any

from webagent.browser import AsyncBrowserPage
from webagent.core.errors import WebAgentError
from webagent.tasks.base import Task
from webagent.tasks.miniwob import MiniWoBTask
from webagent.tasks.page_task import PageTask
from webagent.tasks.site import SITE_PREFIX, SiteSpec, SiteTask, split_site_ref

MINIWOB_PREFIX = "miniwob:"


class TaskSpecError(WebAgentError, ValueError):
    """A task spec that is neither ``miniwob:<name>`` nor an http(s)/file URL."""


def pages_end_episodes(spec: str) -> bool:
    """Whether the task's own pages say when an episode is over. MiniWoB++ pages do (their reward ends it); an app
    a user brings does not, so a policy run there must judge by itself when the task is done."""
    return spec.startswith(MINIWOB_PREFIX)


def make_task(spec: str, page: AsyncBrowserPage, **kwargs: Any) -> Task:
    """``make_task("miniwob:click-button", page)``, ``make_task("site:examples/webmail/task.json", page)``,
    ``make_task("site:examples/todomvc/todomvc.json#react,vue", page)`` (pages of a family) or
    ``make_task(url, page, goal=..., success="js expr")``."""
    if spec.startswith(MINIWOB_PREFIX):
        return MiniWoBTask(spec.removeprefix(MINIWOB_PREFIX), page, **kwargs)
    if spec.startswith(SITE_PREFIX):
        path, pages = split_site_ref(spec)
        return SiteTask(SiteSpec.load(path), page, pages=pages, **kwargs)
    if spec.startswith(("http://", "https://", "file://")):
        return PageTask(spec, page, **kwargs)
    raise TaskSpecError(f"task spec {spec!r}: expected 'miniwob:<task-name>', 'site:<spec.json>' or an http(s):// / file:// URL")
