"""The settings of workflow induction (``webagent.workflows.induction``) and of the workflow policy pi_w
(``webagent.workflows.policy``), in a module of their own so that the modules that read them (``candidates``,
``induction``, ``policy``) and ``TrainConfig`` can share them without importing each other."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class InductionConfig(BaseModel):
    """How a demo becomes a workflow lattice (paper section 3.1). Defaults follow the authors' code unless a
    field's description says otherwise."""

    model_config = ConfigDict(frozen=True)

    max_candidates: int = Field(default=50, ge=1, description="workflow steps kept per lattice edge group, "
                                "smallest action sets first")
    max_ngram: int = Field(default=3, ge=1, description="literals: 1..n-grams of element text")
    max_shortcut_span: int = Field(default=5, ge=1, description="shortcut edges i -> j for j <= i + this")
    max_leaf_expansion: int = Field(default=8, ge=0, description="a click on a non-leaf becomes a click on any of "
                                    "at most this many leaves under it")
    max_utterance_span: int = Field(default=6, ge=1, description="After(anchor, n) for typed text of up to this "
                                    "many utterance tokens (e-mail addresses)")
    diff_tampered: bool = Field(default=True, description="count the 'tampered' flag as a DOM change (the "
                                "authors' diff)")
    best_logit: float = Field(default=1.0, description="initial logit bonus of the candidates with the smallest "
                              "action set (the authors': 1, others 0)")
    size_prior: float = Field(default=2.0, ge=0.0, description="ours: every candidate also starts at "
                              "-size_prior * log|z(s_demo)|, i.e. pi(z) ~ p(a_demo | z)^size_prior, so broad steps "
                              "do not hold most of the mass at every vertex; 0: the authors' initialisation "
                              "(docs/method.md)")
    skip_logit: float = 1.0
    until_logit: float = Field(default=1.0, description="ours: initial logit bonus of a step repeated until the "
                               "page shows a goal field (the demo's Prev clicks until the goal's month) over the "
                               "same step taken the demo's number of times")
    each_logit: float = Field(default=1.0, description="ours: initial logit bonus of a step taken once on each "
                              "element it selects (the demo clicked every shade of the goal's colour, one after "
                              "the other) over the same step taken the demo's number of times")
    keep_last_action: bool = Field(default=True, description="never skip the demo's last action: a recording's "
                                   "final snapshot is taken as the episode ends, so the page's answer to the final "
                                   "submit is not in the DOM and 'nothing changed' is no evidence of a no-op")
    group_relation: bool = Field(default=True, description="ours: InGroup(es), the tree relation ('the button in "
                                 "the same tweet as @emile'), beside the paper's Near/SameRow/SameCol; False: the "
                                 "paper's candidate set")


class WorkflowPolicyConfig(BaseModel):
    """pi_w's update and sampling (paper section 4)."""

    model_config = ConfigDict(frozen=True)

    learning_rate: float = Field(default=0.8, gt=0.0, description="the authors' value")
    baseline_alpha: float = Field(default=0.1, gt=0.0, le=1.0, description="EMA rate of the per-(demo, vertex) "
                                  "return baseline")
    min_action_prob: float = Field(default=1e-5, gt=0.0, description="p(a|z) = max(1/|z(s)|, this) when a is in "
                                   "z(s)")
    executable_only: bool = Field(default=True, description="ours: sample only among edges that can act on the "
                                  "current page (skips always can); the authors end the episode when the sampled "
                                  "step selects nothing, which on a fresh goal is what over-specific literal steps "
                                  "do. The update uses the same restricted pi")
    max_repeats: int = Field(default=12, ge=1, description="an until or each edge's step acts at most this many "
                             "times in a row before the cursor moves on (a page that never shows the field)")
    greedy: bool = False
