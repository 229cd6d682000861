"""Structured goal fields for MiniWoB tasks, from the miniwob package's own per-task extractors."""

from __future__ import annotations

import functools
import importlib.util
import sys
from collections.abc import Callable, Sequence
from types import ModuleType

from webagent.tasks.server import MiniWoBNotFoundError

FieldExtractor = Callable[[str], Sequence[tuple[str, str]]]


@functools.cache
def _miniwob_fields() -> ModuleType:
    # Load miniwob/fields.py on its own: importing it as ``miniwob.fields`` would run miniwob/__init__.py, which
    # imports gymnasium and registers ~130 envs (100+ ms, and gymnasium must stay optional for us).
    spec = importlib.util.find_spec("miniwob")
    if spec is None or not spec.submodule_search_locations:
        raise MiniWoBNotFoundError("the `miniwob` package is not installed: pip install miniwob")
    path = f"{list(spec.submodule_search_locations)[0]}/fields.py"
    file_spec = importlib.util.spec_from_file_location("_webagent_miniwob_fields", path)
    assert file_spec is not None and file_spec.loader is not None
    module = importlib.util.module_from_spec(file_spec)
    sys.modules[file_spec.name] = module
    file_spec.loader.exec_module(module)
    return module


def field_extractor(task_name: str) -> FieldExtractor | None:
    """The extractor turning an utterance into ordered (key, value) pairs, or None for tasks without one."""
    return _miniwob_fields().FIELD_EXTRACTORS.get(task_name)


def extract_fields(task_name: str, utterance: str) -> dict[str, str]:
    """Fields of ``utterance``; empty when the task has no extractor or the utterance does not match it."""
    extractor = field_extractor(task_name)
    if extractor is None:
        return {}
    try:
        return {str(k): str(v) for k, v in extractor(utterance)}
    except ValueError:  # e.g. an unexpected utterance: the goal keeps its utterance
        return {}
