"""Demonstrations: the format, file IO, the MiniWoB++ importer, summaries; the recorder and replay live in
``webagent.demos.recorder`` / ``webagent.demos.replay`` (imported on demand: they start browsers)."""

from webagent.demos.errors import (
    DemoError,
    DemoFileError,
    DemoLoadError,
    DemoSchemaError,
    EmptyDemoError,
    RecorderError,
    ReplayError,
    UnknownTaskError,
)
from webagent.demos.format import SCHEMA_VERSION, Demo, DemoStep, Provenance, Unresolved
from webagent.demos.io import load_demo, load_demo_dir, save_demo
from webagent.demos.miniwob_import import ImportReport, import_miniwob_dir, import_miniwob_file
from webagent.demos.summary import import_miniwob, show, summarise, validate_dir

__all__ = [
    "SCHEMA_VERSION", "Demo", "DemoError", "DemoFileError", "DemoLoadError", "DemoSchemaError", "DemoStep",
    "EmptyDemoError", "ImportReport", "Provenance", "RecorderError", "ReplayError", "UnknownTaskError", "Unresolved",
    "import_miniwob", "import_miniwob_dir", "import_miniwob_file", "load_demo", "load_demo_dir", "save_demo", "show",
    "summarise", "validate_dir",
]
