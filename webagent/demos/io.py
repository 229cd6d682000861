"""Reading and writing demo files: JSON, or gzipped JSON when the name ends in ``.gz``.

``load_demo_dir`` loads what it can and reports every bad file with its reason, so one broken
recording never hides the others. Listing a folder (``scan_demo_files``) follows symlinked folders, and
reports what it cannot or will not read (symlink loops, broken links, folders named like demo files)
instead of passing over it in silence.
"""

from __future__ import annotations

import errno
import gzip
import json
import os
import re
import stat
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from pydantic_core import PydanticSerializationError

from webagent.core.files import atomic_write_text, write_new_bytes
from webagent.demos.errors import (
    DemoFileError,
    DemoLoadError,
    DemoSchemaError,
    EmptyDemoError,
    UnknownTaskError,
    display_path,
)
from webagent.demos.format import SCHEMA_NAME, SCHEMA_VERSION, Demo

DEMO_SUFFIXES = (".json", ".json.gz")
MINIWOB_PREFIX = "miniwob:"
_MAX_VALIDATION_ERRORS_SHOWN = 3
# A \\uD800-\\uDFFF escape: JSON lets a file spell a lone UTF-16 surrogate, which is no character and which no
# UTF-8 output (a saved demo, a manifest, the terminal) can hold. Paired escapes (emoji) decode to characters.
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F][0-9a-fA-F]{2}")


def is_demo_name(name: str) -> bool:
    return not name.startswith(".") and name.endswith(DEMO_SUFFIXES)


def is_demo_file(path: Path) -> bool:
    return path.is_file() and is_demo_name(path.name)


def _has_lone_surrogate(data: Any) -> bool:
    try:
        json.dumps(data, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def read_json(path: str | Path) -> Any:
    """Parse a .json or .json.gz file; any failure becomes a DemoFileError naming the file and the reason."""
    path = Path(path)
    try:
        if path.name.endswith(".gz"):
            with gzip.open(path, "rt", encoding="utf-8") as f:
                text = f.read()
        else:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        data = json.loads(text)
    except FileNotFoundError:
        raise DemoFileError(path, "no such file") from None
    except (EOFError, gzip.BadGzipFile, zlib.error) as e:
        raise DemoFileError(path, f"truncated or corrupt gzip data ({e or type(e).__name__})") from None
    except json.JSONDecodeError as e:
        raise DemoFileError(path, f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except UnicodeDecodeError as e:
        raise DemoFileError(path, f"not UTF-8 text ({e.reason} at byte {e.start})") from None
    except RecursionError:
        raise DemoFileError(path, "JSON nested too deeply to read") from None
    except OSError as e:  # a folder, no permission, an I/O error
        raise DemoFileError(path, f"cannot read ({e.strerror or e})") from None
    if _SURROGATE_ESCAPE.search(text) and _has_lone_surrogate(data):
        raise DemoFileError(path, "a string holds a lone UTF-16 surrogate escape (\\ud800-\\udfff), which is not text")
    return data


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
        raise DemoSchemaError(path, f"not a {SCHEMA_NAME} file (schema_name={schema!r:.60}){hint}")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DemoSchemaError(path, f"schema_version {version!r:.60} is not supported (this webagent reads {SCHEMA_VERSION})")
    try:
        demo = Demo.model_validate(data)
    except ValidationError as e:
        raise DemoSchemaError(path, summarise_validation_error(e)) from None
    except RecursionError:
        raise DemoSchemaError(path, "nested too deeply") from None
    if not demo.steps:
        raise EmptyDemoError(path, "the demo has no actions")
    if demo.task and demo.task.startswith(MINIWOB_PREFIX):
        # Imported here, not at the top: webagent.tasks loads the browser layer (Playwright), and reading a
        # demo file that names no MiniWoB task must not need it.
        from webagent.tasks.server import list_miniwob_tasks

        name = demo.task.removeprefix(MINIWOB_PREFIX)
        if name not in list_miniwob_tasks():
            raise UnknownTaskError(path, f"unknown MiniWoB++ task {name!r} in 'task'")
    return demo


def load_demo(path: str | Path) -> Demo:
    return demo_from_json(read_json(path), path)


def _demo_json(demo: Demo, path: str | Path) -> str:
    try:
        return demo.model_dump_json(exclude_none=False)
    except PydanticSerializationError as e:  # text no UTF-8 file can hold; demos read by this module never have it
        raise DemoSchemaError(path, f"cannot be written as JSON ({e})") from None


def save_demo(demo: Demo, path: str | Path) -> Path:
    """Write ``demo`` as JSON (gzipped when ``path`` ends in .gz) atomically: readers never see half a file."""
    return atomic_write_text(path, _demo_json(demo, path))


def save_new_demo(demo: Demo, path: str | Path) -> Path:
    """Like ``save_demo``, but FileExistsError when ``path`` exists (see ``write_new_bytes``)."""
    target = Path(path)
    data = _demo_json(demo, target).encode("utf-8")
    if target.name.endswith(".gz"):
        data = gzip.compress(data, compresslevel=9, mtime=0)
    return write_new_bytes(target, data)


@dataclass(frozen=True)
class SkippedPath:
    """A path under a demo folder that was not read, and why (printed as ``path: reason``)."""

    path: Path
    reason: str

    def __str__(self) -> str:
        return f"{display_path(self.path)}: {self.reason}"


@dataclass
class DemoScan:
    files: list[Path] = field(default_factory=list)  # sorted
    skipped: list[SkippedPath] = field(default_factory=list)


def scan_demo_files(directory: str | Path) -> DemoScan:
    """Demo files directly in ``directory`` or below it, sorted (hidden files skipped), and what was skipped.

    Symlinked folders are followed; a folder reached a second time (a symlink loop, or two links to one
    folder) is skipped and reported, as are broken or looping symlinks, folders named like demo files (their
    contents are still searched) and demo-named entries that are not regular files (a FIFO would block a read).
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise DemoFileError(directory, "not a directory")
    scan = DemoScan()
    seen: dict[tuple[int, int], Path] = {}
    pending = [directory]
    while pending:
        folder = pending.pop()
        try:
            info = folder.stat()
            key = (info.st_dev, info.st_ino)
            if key in seen:
                scan.skipped.append(SkippedPath(folder, f"symlink loop or second link: the same folder as "
                                                        f"{display_path(seen[key])}, already searched"))
                continue
            seen[key] = folder
            with os.scandir(folder) as listing:
                entries = sorted(listing, key=lambda e: e.name)
        except OSError as e:
            scan.skipped.append(SkippedPath(folder, f"cannot list the folder ({e.strerror or e})"))
            continue
        subfolders: list[Path] = []
        for entry in entries:
            path = folder / entry.name
            try:
                mode = entry.stat().st_mode  # follows symlinks
            except OSError as e:
                if entry.is_symlink():
                    why = "symlink loop" if e.errno == errno.ELOOP else "broken symlink"
                    scan.skipped.append(SkippedPath(path, f"{why} ({e.strerror or e})"))
                elif is_demo_name(entry.name):
                    scan.skipped.append(SkippedPath(path, f"cannot read ({e.strerror or e})"))
                continue
            if stat.S_ISDIR(mode):
                if is_demo_name(entry.name):
                    scan.skipped.append(SkippedPath(path, "a folder named like a demo file, not a demo "
                                                          "(the files inside it are still read)"))
                subfolders.append(path)
            elif is_demo_name(entry.name):
                if stat.S_ISREG(mode):
                    scan.files.append(path)
                else:
                    scan.skipped.append(SkippedPath(path, "not a regular file"))
        pending.extend(reversed(subfolders))  # depth first, in name order
    scan.files.sort()
    return scan


def demo_files(directory: str | Path) -> list[Path]:
    """Demo files directly in ``directory`` or below it, sorted (hidden files skipped); see ``scan_demo_files``."""
    return scan_demo_files(directory).files


@dataclass
class LoadedDemos:
    demos: list[Demo] = field(default_factory=list)
    errors: list[DemoLoadError] = field(default_factory=list)
    skipped: list[SkippedPath] = field(default_factory=list)


def load_demo_folder(directory: str | Path, load: Callable[[Path], Demo] = load_demo) -> LoadedDemos:
    """Load every demo under ``directory`` with ``load`` (default ``load_demo``): bad files are errors that do not
    stop the others; paths not read at all are listed in ``skipped``."""
    scan = scan_demo_files(directory)
    loaded = LoadedDemos(skipped=scan.skipped)
    for path in scan.files:
        try:
            loaded.demos.append(load(path))
        except DemoLoadError as e:
            loaded.errors.append(e)
    return loaded


def load_demo_dir(directory: str | Path) -> tuple[list[Demo], list[DemoLoadError]]:
    """Load every demo under ``directory``; bad files are returned as errors and do not stop the others."""
    loaded = load_demo_folder(directory)
    return loaded.demos, loaded.errors
