"""The knobs of workflow induction (``webagent.workflows.induction``), in a module of their own so that the
modules induction is made of (``candidates``, ``induction``) can share them without importing each other."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class InductionConfig:
    max_candidates: int = 50  # per lattice edge group, smallest action sets first (authors' value)
    max_ngram: int = 3  # literals: 1..3-grams of element text
    max_shortcut_span: int = 5  # shortcut edges i -> j for j <= i + 5
    max_leaf_expansion: int = 8  # a click on a non-leaf becomes a click on any of at most 8 leaves under it
    max_utterance_span: int = 6  # After(anchor, n) for typed text of up to 6 utterance tokens (e-mail addresses)
    diff_tampered: bool = True  # count the 'tampered' flag as a DOM change (authors' diff)
    best_logit: float = 1.0  # initial logit bonus of the candidates with the smallest action set (authors: 1, others 0)
    # Our addition: every candidate also starts at -size_prior * log|z(s_demo)|, i.e. pi(z) ∝ p(a_demo | z)^size_prior,
    # the chance that the step reproduces the demonstrated action. With the authors' flat 0 for every non-minimal
    # candidate, the ~45 broad steps (Type(SameCol(Tag("div")),Field(*))) hold most of the mass at every vertex
    # and most exploration episodes pick one wrong step somewhere. 0 restores the authors' initialisation
    # (docs/method.md has the measurements behind 2).
    size_prior: float = 2.0
    skip_logit: float = 1.0
    # Never skip the demo's last action: a recording's final snapshot is taken as the episode ends, so the page's
    # answer to the final submit (the reward) is not in the DOM and "nothing changed" is no evidence of a no-op.
    keep_last_action: bool = True
    # Our addition: InGroup(es), the tree relation ("the button in the same tweet as @emile"), beside the paper's
    # Near/SameRow/SameCol. False gives the paper's (and the authors' code's) candidate set.
    group_relation: bool = True
