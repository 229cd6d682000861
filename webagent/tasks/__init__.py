"""Tasks (MiniWoB++ pages or any URL) and the environments that run episodes on them."""

from webagent.tasks.base import SnapshotOutcome, Split, Task, TaskOutcome
from webagent.tasks.env import AsyncWebEnv, EnvStateError, rollout
from webagent.tasks.factory import TaskSpecError, make_task
from webagent.tasks.fields import extract_fields
from webagent.tasks.miniwob import MiniWoBTask, MiniWoBTaskError
from webagent.tasks.page_task import PageTask
from webagent.tasks.pool import EnvPool
from webagent.tasks.server import MiniWoBNotFoundError, MiniWoBServer, list_miniwob_tasks, miniwob_html_dir



def __getattr__(name: str) -> object:
    # WebEnv imports gymnasium (~100 ms): only load it when someone asks for it.
    if name == "WebEnv":
        from webagent.tasks.gym import WebEnv

        return WebEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AsyncWebEnv",
    "EnvPool",
    "EnvStateError",
    "MiniWoBNotFoundError",
    "MiniWoBServer",
    "MiniWoBTask",
    "MiniWoBTaskError",
    "PageTask",
    "SnapshotOutcome",
    "Split",
    "Task",
    "TaskOutcome",
    "TaskSpecError",
    "WebEnv",
    "extract_fields",
    "list_miniwob_tasks",
    "make_task",
    "miniwob_html_dir",
    "rollout",
]
