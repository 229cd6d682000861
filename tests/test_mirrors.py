"""One naming rule for the blocking and asyncio halves of the API (as httpx's Client / AsyncClient): a blocking
name is plain, its asyncio twin is ``Async`` + the name, and the twins have the same methods with the same
arguments, so code moves between them by adding or removing ``await``."""

from __future__ import annotations

import inspect

import pytest

from webagent.browser import AsyncBrowser, AsyncBrowserPage, Browser, BrowserPage
from webagent.runtime import Agent, AsyncAgent

# Where a twin's argument differs, it is the page it drives: a blocking or an asyncio one.
PAGE_ARGUMENTS = {"page"}
# The async page's runner of page steps: the blocking side runs them its own way (browser/steps.py).
ASYNC_ONLY = {"run_steps"}


def _public_methods(cls: type) -> dict[str, inspect.Signature]:
    return {name: inspect.signature(member) for name, member in inspect.getmembers(cls, inspect.isfunction)
            if not name.startswith("_") or name in ("__enter__",)}


@pytest.mark.parametrize("blocking, asyncio_twin", [(Browser, AsyncBrowser), (BrowserPage, AsyncBrowserPage),
                                                    (Agent, AsyncAgent)])
def test_blocking_and_async_twins_take_the_same_arguments(blocking: type, asyncio_twin: type) -> None:
    assert asyncio_twin.__name__ == "Async" + blocking.__name__
    mirrored = _public_methods(blocking)
    for name, signature in _public_methods(asyncio_twin).items():
        if name in ASYNC_ONLY or not inspect.iscoroutinefunction(getattr(asyncio_twin, name)):
            continue  # plain methods are shared as they are
        assert name in mirrored, f"{blocking.__name__} has no {name}()"
        want, got = signature.parameters, mirrored[name].parameters
        assert list(want) == list(got), (name, list(want), list(got))
        for arg in want:
            if arg not in PAGE_ARGUMENTS:
                assert want[arg].default == got[arg].default and want[arg].kind == got[arg].kind, (name, arg)
        assert not inspect.iscoroutinefunction(getattr(blocking, name)), f"{blocking.__name__}.{name} is async"


def test_run_options_are_explicit_arguments() -> None:
    """Every RunOptions field is a named argument of run (no **options), with RunOptions' own default."""
    from dataclasses import MISSING, fields

    from webagent.runtime import RunOptions

    for agent in (Agent, AsyncAgent):
        parameters = inspect.signature(agent.run).parameters
        assert all(p.kind is not inspect.Parameter.VAR_KEYWORD for p in parameters.values())
        for field in fields(RunOptions):
            assert field.name in parameters, (agent.__name__, field.name)
            if field.default is not MISSING:
                assert parameters[field.name].default == field.default, (agent.__name__, field.name)
