"""Fuzzing the MiniWoB++ importer with structurally mutated raw recordings.

Each example starts from a good recording, mutates it (wrong types, missing keys, NaN and infinities, huge
numbers, deep nesting, lone surrogates) and writes it under a file name that may not be UTF-8. The import
must then either succeed or report a named error for that file; never raise, and never fall back on the
importer's last-resort "unreadable recording" reason, which would mean a shape the checks do not cover.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.demo_raw_builder import Recording
from webagent.demos.errors import DemoLoadError
from webagent.demos.io import load_demo
from webagent.demos.miniwob_import import import_miniwob_dir
from webagent.demos.summary import import_lines
from webagent.training.demo_source import TrainingDemosError, select_demos

BASE = Recording().click(4).type(4, "an").backspace(4).type(4, "n").paste(6, "pw").key(6, 13).click(7).raw()
# Placeholders replaced in the JSON text: nesting deeper than the JSON parser's recursion limit.
DEEP_JSON = "__deep_json__"
DEEP_LIST = "[" * 50_000 + "]" * 50_000


def deep_dom(depth: int = 300) -> dict[str, Any]:
    root = node = {"tag": "DIV", "ref": 1, "children": []}
    for ref in range(2, depth + 2):
        child = {"tag": "DIV", "ref": ref, "children": []}
        node["children"].append(child)
        node = child
    return root


KEYS = ["tag", "ref", "children", "text", "value", "left", "width", "classes", "fgColor", "recordingTarget", "dom",
        "action", "type", "timing", "keyCode", "charCode", "utterance", "states", "fields", "reward", "rawReward"]
HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([float("nan"), float("inf"), float("-inf"), 1e308, -0.0, 0.5, 65.0, 0x110000, 0xD800]),
    st.text(max_size=6),
    st.sampled_from(["\ud800", "\udcff", "rgb(1.2.3, 0, 0)", "", "t", "INPUT_text", "SELECT", "keydown",
                     "keypress", "keyup", "mousedown", "mouseup", "click", "scroll"]),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.sampled_from(KEYS), st.integers(), max_size=2),
    st.just(DEEP_JSON),
    st.builds(deep_dom),
)


def containers(value: Any) -> list[Any]:
    return list(value) if isinstance(value, dict) else list(range(len(value))) if isinstance(value, list) else []


@st.composite
def mutated(draw: st.DrawFn) -> dict[str, Any]:
    raw = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        parent: Any = raw
        key = draw(st.sampled_from(containers(raw)))
        # walk down: usually deep, so DOM nodes and actions get mutated, not just the top level
        while containers(parent[key]) and draw(st.integers(0, 9)) > 0:
            parent, key = parent[key], draw(st.sampled_from(containers(parent[key])))
        op = draw(st.sampled_from(["replace", "replace", "delete", "insert"]))
        if op == "replace":
            parent[key] = draw(HOSTILE)
        elif op == "delete":
            del parent[key]
        elif isinstance(parent[key], dict):
            parent[key][draw(st.sampled_from(KEYS))] = draw(HOSTILE)
        elif isinstance(parent[key], list):
            parent[key].insert(0, draw(HOSTILE))
    return raw


NAMES = st.binary(min_size=1, max_size=6).filter(lambda b: b"/" not in b and b"\0" not in b)


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(raw=mutated(), name=NAMES)
def test_a_mutated_recording_imports_or_is_a_named_error(raw: dict[str, Any], name: bytes) -> None:
    text = json.dumps(raw).replace(json.dumps(DEEP_JSON), DEEP_LIST)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "src"
        (src / "login-user").mkdir(parents=True)
        path = Path(os.fsdecode(os.fsencode(src / "login-user") + b"/login-user_" + name + b".json"))
        path.write_text(text)
        report = import_miniwob_dir(src, Path(tmp) / "out")

        assert report.files == 1
        for line in import_lines(report, Path(tmp) / "out"):
            line.encode("utf-8")  # printable: no lone surrogates from the file name or the content
        if report.imported:
            demo = load_demo(report.imported[0].destination)
            assert demo.reward is None or math.isfinite(demo.reward)
        else:
            (error,) = report.errors
            assert isinstance(error, DemoLoadError) and error.path == path
            assert not error.reason.startswith("unreadable recording"), error.reason
            str(error).encode("utf-8")

        try:
            selection = select_demos(src)
        except TrainingDemosError as error:
            str(error).encode("utf-8")
        else:
            json.dumps([selection.files, selection.skipped], ensure_ascii=False).encode("utf-8")
            assert all(d.reward is None or math.isfinite(d.reward) for d in selection.demos)

