"""Reading and writing demo files: JSON, or gzipped JSON when the name ends in ``.gz``.

``load_demo_dir`` loads what it can and reports every bad file with its reason, so one broken
recording never hides the others.
"""

from __future__ import annotations

import gzip
import json
import zlib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from webagent.core.files import atomic_write_text
from webagent.demos.errors import DemoFileError, DemoLoadError, DemoSchemaError, EmptyDemoError, UnknownTaskError
from webagent.demos.format import SCHEMA_NAME, SCHEMA_VERSION, Demo
from webagent.tasks.server import list_miniwob_tasks

DEMO_SUFFIXES = (".json", ".json.gz")
MINIWOB_PREFIX = "miniwob:"
_MAX_VALIDATION_ERRORS_SHOWN = 3


def is_demo_file(path: Path) -> bool:
    return path.is_file() and not path.name.startswith(".") and path.name.endswith(DEMO_SUFFIXES)


def read_json(path: str | Path) -> Any:
    """Parse a .json or .json.gz file; any failure becomes a DemoFileError naming the file and the reason."""
    path = Path(path)
    try:
        if path.name.endswith(".gz"):
            with gzip.open(path, "rt", encoding="utf-8") as f:
                return json.load(f)
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise DemoFileError(path, "no such file") from None
    except (EOFError, gzip.BadGzipFile, zlib.error) as e:
        raise DemoFileError(path, f"truncated or corrupt gzip data ({e or type(e).__name__})") from None
    except json.JSONDecodeError as e:
        raise DemoFileError(path, f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except UnicodeDecodeError as e:
        raise DemoFileError(path, f"not UTF-8 text ({e.reason} at byte {e.start})") from None


def summarise_validation_error(error: ValidationError) -> str:
    """A one-line summary: the first few failing locations and messages, and how many more."""
    items = error.errors()
    shown = "; ".join(
        f"{'.'.join(str(p) for p in item['loc']) or '<root>'}: {item['msg']}"
        for item in items[:_MAX_VALIDATION_ERRORS_SHOWN]
    )
    more = len(items) - _MAX_VALIDATION_ERRORS_SHOWN
    return f"{len(items)} validation error(s): {shown}" + (f" (and {more} more)" if more > 0 else "")


def demo_from_json(data: Any, path: str | Path) -> Demo:
    """Validate parsed JSON as a Demo; ``path`` is only used to name the file in errors."""
    if not isinstance(data, dict):
        raise DemoSchemaError(path, f"expected a JSON object, found {type(data).__name__}")
    schema = data.get("schema_name")
    if schema != SCHEMA_NAME:
        hint = " (a raw MiniWoB++ recording: import it with import_miniwob)" if "states" in data else ""
        raise DemoSchemaError(path, f"not a {SCHEMA_NAME} file (schema_name={schema!r}){hint}")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DemoSchemaError(path, f"schema_version {version!r} is not supported (this webagent reads {SCHEMA_VERSION})")
    try:
        demo = Demo.model_validate(data)
    except ValidationError as e:
        raise DemoSchemaError(path, summarise_validation_error(e)) from None
    if not demo.steps:
        raise EmptyDemoError(path, "the demo has no actions")
    if demo.task and demo.task.startswith(MINIWOB_PREFIX):
        name = demo.task.removeprefix(MINIWOB_PREFIX)
        if name not in list_miniwob_tasks():
            raise UnknownTaskError(path, f"unknown MiniWoB++ task {name!r} in 'task'")
    return demo


def load_demo(path: str | Path) -> Demo:
    return demo_from_json(read_json(path), path)


def save_demo(demo: Demo, path: str | Path) -> Path:
    """Write ``demo`` as JSON (gzipped when ``path`` ends in .gz) atomically: readers never see half a file."""
    return atomic_write_text(path, demo.model_dump_json(exclude_none=False))


def demo_files(directory: str | Path) -> list[Path]:
    """Demo files directly in ``directory`` or below it, sorted (hidden files skipped)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise DemoFileError(directory, "not a directory")
    return sorted(p for p in directory.rglob("*") if is_demo_file(p))


def load_demo_dir(directory: str | Path) -> tuple[list[Demo], list[DemoLoadError]]:
    """Load every demo under ``directory``; bad files are returned as errors and do not stop the others."""
    demos: list[Demo] = []
    errors: list[DemoLoadError] = []
    for path in demo_files(directory):
        try:
            demos.append(load_demo(path))
        except DemoLoadError as e:
            errors.append(e)
    return demos, errors
