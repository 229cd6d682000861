"""Hostile manifests: a shipped policy's manifest, mutated (wrong types, missing keys, deep nesting, huge numbers,
booleans for numbers, featurizer settings that do not fit the graph), must give ManifestError or a PolicyFileError
(ModelLoadError...) naming the file, or a policy that loaded exactly what the file says and runs. Never another
exception, and never a policy that fails on its first page."""

from __future__ import annotations

import json
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from webagent.core import DOMElement, Goal, Observation
from webagent.policies.featurizer_config import FeaturizationError
from webagent.policies.manifest import MAX_MANIFEST_BYTES, ManifestError, load_manifest
from webagent.runtime.errors import ModelLoadError, PolicyFileError
from webagent.runtime.inference import OnnxPolicy

REPO = Path(__file__).parents[2]
SHIPPED = "webmail"
BASE: dict[str, Any] = json.loads((REPO / "policies" / f"{SHIPPED}.json").read_text(encoding="utf-8"))
# The whole structure but pi_w's scores, whose thousands of edges would drown every other path in the sample.
PATHS: list[tuple[Any, ...]] = []


def _collect(value: Any, path: tuple[Any, ...]) -> None:
    PATHS.append(path)
    if path[:2] == ("workflows", "scores") and len(path) >= 3:
        return
    if isinstance(value, dict):
        for key, child in value.items():
            _collect(child, (*path, key))
    elif isinstance(value, list):
        for index, child in enumerate(value):
            _collect(child, (*path, index))


_collect(BASE, ())
PATHS.remove(())

# Values JSON can carry that no manifest field should accept as something else. Deep nesting and numbers with
# thousands of digits cannot go through json.dumps, so they travel as markers spliced into the text.
DEEP, LONG_INT = "\x00deep:", "\x00digits:"
hostile_values = st.one_of(
    st.booleans(), st.none(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2, 3, 1000, 1001, 2**31, 2**63, 10**30]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=30),
    st.sampled_from(["", "10", "true", "NaN", "..", "/dev/zero", "a\x00b", "x" * 5000]),
    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
    st.integers(min_value=1, max_value=200_000).map(lambda n: f"{DEEP}{n}"),
    st.integers(min_value=400, max_value=20_000).map(lambda n: f"{LONG_INT}{n}"),
)
mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), hostile_values),
    st.tuples(st.just("delete"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from(PATHS), hostile_values),
)


def _mutate(data: Any, op: str, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return data
    parent = data
    for key in path[:-1]:
        if isinstance(parent, dict) and key in parent or isinstance(parent, list) and isinstance(key, int) \
                and key < len(parent):
            parent = parent[key]
        else:
            return data  # an earlier mutation removed or replaced this path
    last = path[-1]
    if not isinstance(parent, (dict, list)) or (isinstance(parent, list) and not isinstance(last, int)):
        return data
    if isinstance(parent, list) and last >= len(parent) or isinstance(parent, dict) and op != "add" \
            and last not in parent:
        return data
    if op == "set":
        parent[last] = value
    elif op == "delete":
        del parent[last]
    elif isinstance(parent, dict):
        parent[f"unknown_{last}"] = value
    else:
        parent.append(value)
    return data


def _encode(data: Any) -> str:
    text = json.dumps(data, allow_nan=True)  # NaN and Infinity as JavaScript writes them
    while '"\\u0000deep:' in text:
        start = text.index('"\\u0000deep:')
        end = text.index('"', start + 1)
        depth = int(text[start + len('"\\u0000deep:'):end])
        text = text[:start] + "[" * depth + "]" * depth + text[end + 1:]
    while '"\\u0000digits:' in text:
        start = text.index('"\\u0000digits:')
        end = text.index('"', start + 1)
        digits = int(text[start + len('"\\u0000digits:'):end])
        text = text[:start] + "9" * digits + text[end + 1:]
    return text


def _kept(sent: Any, got: Any, where: str) -> None:
    """What the file said is what was loaded: no value was coerced into another type (``true`` into 1)."""
    if isinstance(sent, dict):
        assert isinstance(got, dict), where
        for key, value in sent.items():
            if key in got:  # a default fills a missing key; FeaturizerConfig ignores unknown ones
                _kept(value, got[key], f"{where}.{key}")
    elif isinstance(sent, list):
        assert isinstance(got, list) and len(got) == len(sent), where
        for index, (a, b) in enumerate(zip(sent, got)):
            _kept(a, b, f"{where}[{index}]")
    elif isinstance(sent, bool):
        assert got is sent, where
    elif isinstance(sent, int):  # an integer may fill a float field: 160 is 160.0
        assert type(got) in (int, float) and got == sent, (where, sent, got)
    else:
        assert type(got) is type(sent) and got == sent, (where, sent, got)


PAGE = Observation(goal=Goal(utterance="Forward Bob's message to Alice"), url="http://localhost/inbox", elements=(
    DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=400, height=300),
    DOMElement(ref=2, parent=1, tag="span", text="Bob", classes=("sender",), depth=2, top=20, width=60, height=16),
    DOMElement(ref=3, parent=1, tag="span", text="Lunch on Friday?", classes=("subject",), depth=2, left=70,
               top=20, width=120, height=16),
    DOMElement(ref=4, parent=1, tag="button", text="Forward", depth=2, top=60, width=60, height=20),
    DOMElement(ref=5, parent=1, tag="input_text", id="to", depth=2, top=90, width=120, height=16),
))


@pytest.fixture(scope="module")
def policy_root() -> Path:
    with tempfile.TemporaryDirectory() as folder:  # module scope: hypothesis re-runs the test body many times
        root = Path(folder)
        (root / "policies").mkdir()
        shutil.copytree(REPO / "models", root / "models")
        yield root


def _load_hostile(root: Path, text: str) -> None:
    path = root / "policies" / "hostile.json"
    path.write_text(text, encoding="utf-8")
    try:
        policy = OnnxPolicy.load(path)
    except (ManifestError, PolicyFileError) as error:
        assert str(path) in str(error) or "models" in str(error)  # names the manifest or its model file
        return
    _kept(json.loads(text), json.loads(policy.manifest.model_dump_json()), "manifest")
    try:
        policy.decide(PAGE)  # a policy that loads runs: nothing in its settings is left to fail mid-run
    except FeaturizationError as error:
        # except a page beyond the manifest's own caps (max_elements, max_goal_units with on_overflow "error"),
        # which is refused by name: the probe at load allows caps smaller than a page
        assert re.search(r"> max_(elements|goal_units)=\d+", str(error)), error


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(st.lists(mutation, min_size=1, max_size=3))
# The reported cases, always tried: a table the graph does not have, a boolean step count, deep nesting, and an
# integer longer than Python parses.
@example([("set", ("featurizer", "text_buckets"), 65536)])
@example([("set", ("featurizer", "tag_buckets"), 100_000)])
@example([("set", ("limits", "max_steps"), True)])
@example([("set", ("provenance",), f"{DEEP}100000")])
@example([("set", ("limits", "max_steps"), f"{LONG_INT}5000")])
@example([("set", ("model", "path"), "a\x00b")])
@example([("set", ("featurizer", "position_scale"), 9_007_199_254_740_993)])
@example([("set", ("featurizer", "max_goal_units"), 1)])
@example([("set", ("featurizer", "max_elements"), 1)])
def test_mutated_manifest_is_refused_or_loads_what_it_says(policy_root: Path, mutations: list) -> None:
    data = json.loads(json.dumps(BASE))
    for op, path, value in mutations:
        data = _mutate(data, op, path, value)
    _load_hostile(policy_root, _encode(data))


TEXT = json.dumps(BASE)
# Cuts between JSON tokens (after a separator or an opening bracket), where spliced bytes change the structure
# rather than the text of a string.
CUTS = [0, len(TEXT)] + [i + 1 for i, char in enumerate(TEXT) if char in ",:[{"]
JUNK = ["", "[" * 5000, "{" * 5000, '{"a":' * 3000, "{", "\ud800", "1e999", "-Infinity", "NaN", "\x00", '"', "]",
        "9" * 5000, "true", "null", "[]"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(CUTS), st.sampled_from(JUNK), st.integers(min_value=0, max_value=20))
@example(0, "[" * 5000, 0)
@example(CUTS[5], "9" * 5000, 0)
def test_damaged_manifest_text_is_a_manifest_error(policy_root: Path, cut: int, junk: str, dropped: int) -> None:
    """Spliced or truncated bytes: load_manifest refuses them with ManifestError or reads a valid manifest."""
    path = policy_root / "policies" / "damaged.json"
    path.write_bytes((TEXT[:cut] + junk + TEXT[cut + dropped:]).encode("utf-8", "surrogatepass"))
    try:
        load_manifest(path)
    except ManifestError as error:
        assert str(path) in str(error)


def test_featurizer_settings_must_match_the_graphs_tables(policy_root: Path) -> None:
    """Larger tables fail in ONNX Runtime mid-run and smaller ones silently hash words into other rows: both
    are refused at load, naming the setting and the graph's size."""
    for setting, value, rows in (("text_buckets", 65536, 8192), ("text_buckets", 4096, 8192),
                                 ("tag_buckets", 100_000, 128), ("class_buckets", 256, 512)):
        data = json.loads(json.dumps(BASE))
        data["featurizer"][setting] = value
        path = policy_root / "policies" / "tables.json"
        path.write_text(json.dumps(data))
        with pytest.raises(ModelLoadError, match=rf"featurizer\.{setting} = {value}, but the graph's embedding "
                                                 rf"table for \w+ has {rows} rows"):
            OnnxPolicy.load(path)


def test_manifest_limits_are_bounded_and_typed(policy_root: Path) -> None:
    path = policy_root / "policies" / "limits.json"
    for limits, problem in (({"max_steps": True}, "limits.max_steps: Input should be a valid integer"),
                            ({"max_steps": 0}, "limits.max_steps"), ({"max_steps": 1001}, "limits.max_steps"),
                            ({"max_steps": "10"}, "limits.max_steps"), ({"max_seconds": 0}, "limits.max_seconds"),
                            ({"max_seconds": 3601}, "limits.max_seconds"),
                            ({"max_seconds": True}, "limits.max_seconds")):
        path.write_text(json.dumps({**BASE, "limits": limits}))
        with pytest.raises(ManifestError, match=f"limits.json: invalid manifest .*{problem}"):
            load_manifest(path)
    path.write_text(json.dumps({**BASE, "limits": {"max_steps": 25, "max_seconds": 30}}))
    limits = load_manifest(path).limits
    assert limits.max_steps == 25 and limits.max_seconds == 30.0


def test_oversized_and_deeply_nested_files_are_manifest_errors(policy_root: Path) -> None:
    path = policy_root / "policies" / "big.json"
    path.write_text(json.dumps({**BASE, "provenance": {"padding": "x" * MAX_MANIFEST_BYTES}}))
    with pytest.raises(ManifestError, match="big.json: larger than 16 MiB"):
        load_manifest(path)
    for depth in (100, 100_000):  # within json's recursion limit, and far past it
        path.write_text(json.dumps(BASE)[:-1] + ', "provenance": ' + "[" * depth + "]" * depth + "}")
        with pytest.raises(ManifestError, match="big.json: not a policy manifest .JSON nested deeper than 64"):
            load_manifest(path)
    path.write_text(json.dumps(BASE).replace('"max_steps": 10', '"max_steps": ' + "9" * 5000))
    with pytest.raises(ManifestError, match="big.json: not a readable JSON file"):
        load_manifest(path)
    path.write_text(json.dumps({**BASE, "metrics": {"x": float("nan")}}))
    with pytest.raises(ManifestError, match="NaN is not a number a manifest may hold"):
        load_manifest(path)


def test_a_graph_that_does_not_take_the_featurizers_arrays_is_refused_at_load(policy_root: Path) -> None:
    """A width the graph declares differently from what the featurizer makes, or an output the manifest lists
    that the graph lacks, used to load and then fail inside ONNX Runtime on the first page."""
    import onnx

    from webagent.policies.manifest import sha256_of

    graph = onnx.load(policy_root / "models" / f"{SHIPPED}.onnx")
    next(i for i in graph.graph.input if i.name == "tree_spans").type.tensor_type.shape.dim[2].dim_value = 5
    onnx.save(graph, policy_root / "models" / "wider.onnx")
    path = policy_root / "policies" / "wider.json"
    model = {**BASE["model"], "path": "../models/wider.onnx", "sha256": sha256_of(policy_root / "models" / "wider.onnx")}
    path.write_text(json.dumps({**BASE, "model": model}))
    with pytest.raises(ModelLoadError, match=r"wider.onnx: graph input tree_spans has shape \['batch', 'elements', "
                                             r"5, 2\], and .*wider.json's featurizer gives \[1, \d+, 4, 2\]"):
        OnnxPolicy.load(path)
    path.write_text(json.dumps({**BASE, "model": {**BASE["model"], "output_names": [*BASE["model"]["output_names"],
                                                                                    "value"]}}))
    with pytest.raises(ModelLoadError, match=r"wider.json lists outputs \['value'\] the graph does not have"):
        OnnxPolicy.load(path)
