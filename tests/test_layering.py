"""Imports flow one way through the layers (tests/test_layering.py keeps the architecture honest)."""

import re
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "webagent"
# Bottom to top. A module may import its own layer and the layers below it, never one above.
LAYERS = ["core", "browser", "tasks", "demos", "workflows", "policies", "export", "training", "runtime", "cli"]
IMPORT = re.compile(r"^\s*(?:from|import)\s+webagent\.(\w+)", re.MULTILINE)


def test_no_module_imports_a_layer_above_its_own() -> None:
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    upward = []
    for path in PACKAGE.rglob("*.py"):
        layer = path.relative_to(PACKAGE).parts[0]
        if layer not in rank:
            continue
        for imported in IMPORT.findall(path.read_text(encoding="utf-8")):
            if imported in rank and rank[imported] > rank[layer]:
                upward.append(f"{path.relative_to(PACKAGE)} imports webagent.{imported}")
    assert not upward, upward


def test_every_layer_is_a_folder_of_the_package() -> None:
    assert sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith("__")) == sorted(LAYERS)
