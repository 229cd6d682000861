"""Demonstrations: the format, importers, the recorder and replay."""

from webagent.demos.format import SCHEMA_VERSION, Demo, DemoStep, Provenance, Unresolved

__all__ = ["SCHEMA_VERSION", "Demo", "DemoStep", "Provenance", "Unresolved"]
