"""The stop head's "not done yet" states from failed episodes: an environment ends an episode once its task is
done, so every state of a failed one (its final page included) is a state where a run must not stop."""

from __future__ import annotations

import torch

from webagent.core import Click, Episode, EpisodeStep, Goal, Observation
from webagent.core.actions import history_of
from webagent.core.dom import DOMElement
from webagent.policies.action_coding import STOP
from webagent.policies.neural_policy import NeuralPolicy
from webagent.training.losses import gradient_step, replay_loss

GOAL = Goal(utterance='Delete "buy milk"')


def _page(step: int, actions: list, listed: bool = True) -> Observation:
    elements = (
        DOMElement(ref=1, tag="body", is_leaf=False, depth=1, width=300, height=200),
        DOMElement(ref=3, parent=1, tag="button", text="x", depth=2, left=250, width=20, height=20),
        *([DOMElement(ref=2, parent=1, tag="label", text="buy milk", depth=2, width=200, height=20)] if listed else []),
    )
    return Observation(goal=GOAL, elements=elements, step=step, history=history_of(actions))


def _episode(reward: float) -> Episode:
    """Two clicks; the todo is gone at the end of the successful episode only."""
    actions = [Click(ref=2), Click(ref=3)] if reward > 0 else [Click(ref=2), Click(ref=2)]
    steps = tuple(EpisodeStep(observation=_page(k, actions[:k]), action=a) for k, a in enumerate(actions))
    final = _page(2, actions, listed=reward <= 0)
    return Episode(task="t", goal=GOAL, steps=steps, final_observation=final, reward=reward)


def test_the_states_of_a_failed_episode_it_judges_done_are_not_done_and_it_learns_so() -> None:
    torch.manual_seed(0)
    policy = NeuralPolicy()
    failed, won = _episode(-1.0), _episode(1.0)
    assert policy.unfinished_stop_log_probs([won]).numel() == 0  # a success says where it was done instead
    # an untrained head (p(stop) ~ STOP_PRIOR) gets these right: no hard negatives, nothing to learn
    assert policy.unfinished_stop_log_probs([failed]).numel() == 0
    with torch.no_grad():  # a head that wrongly says "done" everywhere
        policy.model.stop.bias[STOP] += 6.0
    # every state after an action is now one it gets wrong (the first page is never asked)
    assert policy.unfinished_stop_log_probs([failed]).numel() == len(failed.states()) - 1 == 2
    before = policy.stop_probabilities(failed.states())
    optimizer = torch.optim.Adam(policy.model.parameters(), lr=1e-2)
    for _ in range(20):
        loss = replay_loss(policy, [won], baseline=0.1, stop_weight=1.0, unfinished=[failed])
        assert loss is not None
        gradient_step(loss, optimizer, policy, None)
    after = policy.stop_probabilities(failed.states())
    assert before[0] == after[0] == 0.0  # the first page: nothing was done yet, so it is never judged done
    assert (after[1:] < before[1:]).all() and after.max() < 0.5, (before, after)
    assert policy.stop_probabilities([won.states()[-1]])[0] > 0.5  # where the todo is gone, it is done
