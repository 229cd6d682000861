"""The episode's history as DOMnet reads it: who fills ``Observation.history``, what the arrays say, and that
the network's decisions depend on it (a page alone cannot say whether Enter was already pressed)."""

from __future__ import annotations

import numpy as np
import torch

from webagent.core import Click, Goal, Observation, Press, Terminate, Type
from webagent.core.actions import history_of
from webagent.core.dom import DOMElement
from webagent.core.observation import PastAction
from webagent.demos.format import Demo, DemoStep, Provenance, Unresolved
from webagent.policies.domnet import DOMnet, DOMnetConfig, to_tensors
from webagent.policies.featurize import (
    ACTED_WIDTH,
    HISTORY_COUNT_BUCKETS,
    HISTORY_KINDS,
    HISTORY_WIDTH,
    INPUT_NAMES,
    HISTORY_INPUT_NAMES,
    PAGE_INPUT_NAMES,
    Featurizer,
    collate,
)


def _page(history: tuple[PastAction, ...] = ()) -> Observation:
    elements = (
        DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=300, height=200),
        DOMElement(ref=2, parent=1, tag="input_text", depth=2, width=200, height=20, value="buy milk"),
        DOMElement(ref=3, parent=1, tag="button", text="Save", depth=2, top=40, width=50, height=20),
    )
    return Observation(goal=Goal(utterance='Add "buy milk"'), elements=elements, step=len(history), history=history)


def test_history_of_keeps_element_actions_in_order() -> None:
    actions = [Click(ref=2), Type(ref=2, text="buy milk"), Terminate(), Press(ref=2, key="Enter")]
    assert history_of(actions) == (PastAction(kind="click", ref=2), PastAction(kind="type", ref=2),
                                   PastAction(kind="press", ref=2))
    assert HISTORY_KINDS == ("click", "type", "double_click", "hover", "press")
    assert HISTORY_INPUT_NAMES == (*PAGE_INPUT_NAMES, "acted", "history")
    assert INPUT_NAMES == (*HISTORY_INPUT_NAMES, "order")


def test_history_arrays_mark_targets_kinds_and_counts() -> None:
    fresh = Featurizer().featurize(_page())
    assert fresh.arrays["acted"].shape == (fresh.n_elements, ACTED_WIDTH) and not fresh.arrays["acted"].any()
    summary = fresh.arrays["history"]
    assert summary.shape == (HISTORY_WIDTH,)
    assert summary[len(HISTORY_KINDS)] == 1  # no last action
    assert summary[len(HISTORY_KINDS) + 1] == 1  # zero actions taken

    done = Featurizer().featurize(_page(history_of([Click(ref=2), Type(ref=2, text="buy milk"),
                                                    Press(ref=2, key="Enter")])))
    row = done.index_of(2)
    acted = done.arrays["acted"]
    assert acted[row, HISTORY_KINDS.index("click")] == acted[row, HISTORY_KINDS.index("type")] == 1
    assert acted[row, HISTORY_KINDS.index("press")] == 1 and acted[row, -1] == 1  # the last target
    assert not acted[done.index_of(3)].any()
    summary = done.arrays["history"]
    assert summary[HISTORY_KINDS.index("press")] == 1 and summary[: len(HISTORY_KINDS) + 1].sum() == 1
    assert summary[len(HISTORY_KINDS) + 1 + 3] == 1  # three actions
    counts = summary[len(HISTORY_KINDS) + 1 + HISTORY_COUNT_BUCKETS:]
    assert np.count_nonzero(counts) == 3

    gone = Featurizer().featurize(_page((PastAction(kind="click", ref=99),)))  # its element left the page
    assert not gone.arrays["acted"].any() and gone.arrays["history"][HISTORY_KINDS.index("click")] == 1


def test_demo_states_carry_the_demo_history() -> None:
    steps = (DemoStep(observation=_page(), action=Click(ref=2)),
             DemoStep(observation=_page(), action=Unresolved(reason="hotkey")),
             DemoStep(observation=_page(), action=Type(ref=2, text="buy milk")))
    demo = Demo(goal=Goal(utterance='Add "buy milk"'), steps=steps, final_observation=_page(),
                provenance=Provenance(recorder="test"))
    assert [len(s.observation.history) for s in demo.steps] == [0, 1, 1]
    assert demo.final_observation is not None
    assert [a.kind for a in demo.final_observation.history] == ["click", "type"]
    again = Demo.model_validate_json(demo.model_dump_json())
    assert again.steps[2].observation.history == demo.steps[2].observation.history


def test_domnet_reads_the_history_unless_ablated() -> None:
    torch.manual_seed(0)
    featurizer = Featurizer()
    before = collate([featurizer.featurize(_page())])
    after = collate([featurizer.featurize(_page(history_of([Type(ref=2, text="buy milk")])))])
    for config, differs in ((DOMnetConfig(), True), (DOMnetConfig(read_history=False), False)):
        model = DOMnet(featurizer.config, config).eval()
        with torch.no_grad():
            a, b = model.run(to_tensors(before)), model.run(to_tensors(after))
        for name in ("element_logp", "stop_logp", "value"):
            assert (not torch.allclose(getattr(a, name), getattr(b, name))) is differs, (config, name)
