"""The pure layers import without Playwright, torch or onnxruntime (tests/test_pure_imports.py).

Each import runs in a fresh interpreter whose ``sys.meta_path`` starts with a finder that refuses those packages,
as if they were not installed: in this process they are already loaded by other tests, and a module found in
``sys.modules`` never reaches a finder.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

BLOCKED = ("playwright", "torch", "onnxruntime")
MARKER = "blocked by tests/test_pure_imports.py"

# Installs the finder, imports sys.argv[1:] in order, and exits 1 with the traceback when one fails.
_SCRIPT = textwrap.dedent(f"""
    import importlib, importlib.abc, sys

    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {BLOCKED!r}:
                # ModuleNotFoundError, as a missing package raises: code that falls back on it does so here too
                raise ModuleNotFoundError(f"{{name}}: {MARKER}", name=name)
            return None

    sys.meta_path.insert(0, Refuse())
    for module in sys.argv[1:]:
        importlib.import_module(module)
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in {BLOCKED!r})
    assert not loaded, loaded
""")

PURE = [
    "webagent.core",
    "webagent.demos.format",
    "webagent.demos.io",
    "webagent.demos.recorder_steps",
    "webagent.workflows.induction",
    "webagent.workflows.constraints",
    "webagent.workflows.policy",
    "webagent.policies.featurize",
]

def _import_without_blocked(*modules: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", _SCRIPT, *modules], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("module", PURE)
def test_module_imports_without_playwright_torch_or_onnxruntime(module: str) -> None:
    result = _import_without_blocked(module)
    assert result.returncode == 0, result.stderr


def test_the_finder_refuses_every_blocked_package_and_its_submodules() -> None:
    # Without this the test above could pass with a finder that refuses nothing.
    for module in (*BLOCKED, "playwright.async_api"):
        result = _import_without_blocked(module)
        assert result.returncode != 0 and MARKER in result.stderr, (module, result.stderr)
