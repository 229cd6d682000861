"""Gymnasium ids for webagent's env, registered without importing gymnasium, Playwright or the tasks layer.

Ids (all in the ``webagent`` namespace, entry point ``webagent.tasks.gym:WebEnv``):

* ``webagent/WebEnv``: any task spec, ``gymnasium.make("webagent/WebEnv", spec="site:examples/webmail/task.json")``
  (``miniwob:NAME``, ``site:SPEC.json[#page,page]``, or a URL with ``goal=`` and ``success=``);
* ``webagent/miniwob-NAME`` for every MiniWoB++ task the installed ``miniwob`` package ships,
  ``gymnasium.make("webagent/miniwob-click-button")``;
* ids of your own for a spec: ``register_spec("site:examples/todomvc/todomvc.json#vanillajs", "todomvc-vanillajs")``
  then ``gymnasium.make("webagent/todomvc-vanillajs")``.

Keyword arguments of ``gymnasium.make`` go to ``WebEnv`` (``max_steps``, ``viewport``, the task's own). Gymnasium
1.x no longer loads plugins from entry points, so a package registers its ids when it is imported. gymnasium is
optional and not cheap to import, and ``import webagent`` must stay light, so ``install()`` (run by ``import
webagent``) registers at once when gymnasium is already imported and otherwise right after gymnasium's own import
runs, whichever order the two are imported in; without gymnasium installed it does nothing.
"""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

NAMESPACE = "webagent"
GENERIC_ID = f"{NAMESPACE}/WebEnv"
ENTRY_POINT = "webagent.tasks.gym:WebEnv"
MINIWOB_PREFIX = "miniwob-"


def miniwob_id(task: str) -> str:
    """``click-button`` -> ``webagent/miniwob-click-button``."""
    return f"{NAMESPACE}/{MINIWOB_PREFIX}{task}"


def miniwob_tasks() -> list[str]:
    """The MiniWoB++ task names ``webagent.tasks.list_miniwob_tasks`` lists, read the same way (the task pages in
    the miniwob package, found without importing it) but without importing the tasks layer, which loads
    Playwright; [] when miniwob is not installed."""
    spec = importlib.util.find_spec("miniwob")
    if spec is None or not spec.submodule_search_locations:
        return []
    html = Path(list(spec.submodule_search_locations)[0]) / "html"
    tasks = [p.stem for p in (html / "miniwob").glob("*.html")]
    tasks += [f"flight.{p.parent.name}" for p in (html / "flight").glob("*/wrapper.html")]
    return sorted(tasks)


def register_envs() -> list[str]:
    """Register ``webagent/WebEnv`` and one id per MiniWoB++ task (ids already registered are left alone, so
    calling this again is harmless); return the ids. Imports gymnasium."""
    from gymnasium.envs.registration import register, registry

    ids = {GENERIC_ID: {}} | {miniwob_id(task): {"spec": f"miniwob:{task}"} for task in miniwob_tasks()}
    for env_id, kwargs in ids.items():
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs=kwargs)
    return list(ids)


def register_spec(spec: str, name: str, **kwargs: Any) -> str:
    """Register ``webagent/<name>`` for one task spec (``kwargs`` are WebEnv's defaults for it); return the id.
    A relative site path is resolved when the env is made, against the working directory then, as everywhere.

    A site spec's env is registered as nondeterministic: the same seed sets up the same goal and list, but an app
    we did not write may render it differently from one reset to the next (when its scripts and fonts finish), so
    two observations of one seed need not be equal. MiniWoB++ pages, which we serve and seed, are deterministic."""
    from gymnasium.envs.registration import register

    env_id = f"{NAMESPACE}/{name}"
    register(id=env_id, entry_point=ENTRY_POINT, kwargs={"spec": spec, **kwargs},
             nondeterministic=not spec.startswith("miniwob:"))
    return env_id


def _register_quietly() -> None:
    """register_envs() from inside gymnasium's import: a failure here must not make gymnasium unimportable."""
    try:
        register_envs()
    except Exception as error:  # noqa: BLE001 - reported, never raised into someone else's import
        warnings.warn(f"webagent could not register its gymnasium ids: {error}", RuntimeWarning, stacklevel=2)


class _ThenRegister:
    """gymnasium's own loader, with the ids registered once its module has run."""

    def __init__(self, loader: Any) -> None:
        self._loader = loader

    def create_module(self, spec: Any) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        _register_quietly()

    def __getattr__(self, name: str) -> Any:  # resource readers, get_source...: the real loader's
        return getattr(self._loader, name)


class _OnGymnasiumImport:
    """A meta path finder that finds nothing of its own: at the first import of gymnasium it removes itself, lets
    the other finders find gymnasium, and hands back their spec with the loader wrapped."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _ThenRegister(spec.loader)
        return spec


def install() -> None:
    """Register the ids now if gymnasium is imported, once it is if it is installed, and never otherwise."""
    if "gymnasium" in sys.modules:
        if sys.modules["gymnasium"] is not None:  # None: someone blocked its import on purpose
            _register_quietly()
        return
    if any(isinstance(finder, _OnGymnasiumImport) for finder in sys.meta_path):
        return
    try:
        installed = importlib.util.find_spec("gymnasium") is not None
    except (ImportError, ValueError):
        installed = False
    if installed:
        sys.meta_path.insert(0, _OnGymnasiumImport())
