"""WebEnv as a Gymnasium env: its spaces, its registered ids, and gymnasium's own env checker on real pages.

The browser tests open MiniWoB++'s click-button, the webmail site and TodoMVC's vanillajs implementation (skipped
when its package is not fetched: ``webagent sites fetch examples/todomvc/todomvc.json``) in real Chromium.
"""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.envs.registration import registry  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.utils.seeding import np_random  # noqa: E402

from tests.conftest import requires_chromium  # noqa: E402
from webagent.core import Click, DOMElement, Goal, Observation, Press, Terminate, Type, validate_action  # noqa: E402
from webagent.gym_registration import GENERIC_ID, miniwob_id, register_spec  # noqa: E402
from webagent.tasks import EnvStateError, WebEnv, list_miniwob_tasks  # noqa: E402
from webagent.tasks.gym_spaces import ActionSpace, ObservationSpace  # noqa: E402
from webagent.tasks.provision import load_or_skip  # noqa: E402

ROOT = Path(__file__).parents[1]
WEBMAIL = f"site:{ROOT / 'examples' / 'webmail' / 'task.json'}"
TODOMVC_PATH = ROOT / "examples" / "todomvc" / "todomvc.json"


def _obs(*elements: DOMElement, step: int = 0) -> Observation:
    return Observation(goal=Goal(utterance="click ok"), elements=elements, step=step)


# --- the spaces (no browser) ------------------------------------------------------------------------------------


def test_sampled_observations_are_valid_pages_and_repeat_with_the_seed() -> None:
    space = ObservationSpace(max_steps=5, seed=3)
    samples = [space.sample() for _ in range(50)]
    assert all(obs in space for obs in samples)
    for obs in samples:
        by_ref = obs.by_ref
        assert obs.elements[0].parent is None and all(by_ref[e.parent].depth == e.depth - 1
                                                      for e in obs.elements[1:])
        assert all(e.is_leaf == (not obs.children(e.ref)) for e in obs.elements)
        assert len(obs.history) == obs.step <= 5
    assert {len(obs.elements) for obs in samples} > {1} and {obs.goal.kind for obs in samples} == {
        "structured", "language"}
    again = ObservationSpace(max_steps=5, seed=3)
    assert [again.sample() for _ in range(50)] == samples
    assert space.from_jsonable(space.to_jsonable(samples)) == samples


def test_the_observation_space_rejects_what_an_episode_cannot_show() -> None:
    space = ObservationSpace(max_steps=2)
    button = DOMElement(ref=1, tag="button", text="ok")
    assert _obs(button, step=2) in space
    assert _obs(button, step=3) not in space  # more actions than the episode allows
    assert _obs(button, DOMElement(ref=1, tag="div")) not in space  # one ref, two elements
    forged = Observation.model_construct(goal=Goal(utterance="x"), elements=(button,), url="", step=-1, history=())
    assert forged not in space  # bypassed validation
    assert "click ok" not in space and None not in space


def test_sampled_actions_are_members_and_apply_to_the_page_they_are_drawn_for() -> None:
    obs = ObservationSpace(max_steps=3, seed=0).sample()
    space = ActionSpace(seed=1)
    drawn = [space.sample(mask=obs) for _ in range(300)]
    for action in drawn:
        assert action in space
        validate_action(action, obs)  # raises InvalidActionError for a ref not on the page or Type into a <div>
    kinds = {type(a) for a in drawn}
    assert {Click, Press, Terminate} <= kinds
    assert (Type in kinds) == any(e.is_typeable for e in obs.elements)
    unbound = [space.sample() for _ in range(300)]
    assert all(a in space for a in unbound) and {type(a).__name__ for a in unbound} == {
        "Click", "Type", "DoubleClick", "Hover", "Press", "Terminate"}
    assert space.from_jsonable(space.to_jsonable(drawn)) == drawn


def test_the_action_space_is_the_pydantic_union() -> None:
    space = ActionSpace()
    assert Click(ref=3) in space and Press(ref=3, key="Enter") in space and Terminate() in space
    assert Press.model_construct(ref=3, key="F5", kind="press") not in space  # not one of PRESS_KEYS
    assert Type.model_construct(ref=3, kind="type") not in space  # no text
    assert {"kind": "click", "ref": 3} not in space and 3 not in space and Goal(utterance="x") not in space


def test_a_copied_action_space_no_longer_draws_from_its_env() -> None:
    class Holder:
        obs = _obs(DOMElement(ref=7, tag="button"))

    holder = Holder()
    space = ActionSpace.bound_to(holder, seed=0)
    assert {a.ref for a in (space.sample() for _ in range(40)) if not isinstance(a, Terminate)} == {7}
    for copied in (copy.deepcopy(space), pickle.loads(pickle.dumps(space))):
        assert copied == space
        assert {a.ref for a in (copied.sample() for _ in range(40)) if not isinstance(a, Terminate)} - {7}


def test_without_gymnasium_episode_seeds_are_drawn_the_same_way() -> None:
    """WebEnv's stand-in for gymnasium.Env seeds with np.random.default_rng: the same stream as gymnasium's."""
    rng, _ = np_random(42)
    assert (rng.integers(2**31 - 1, size=5) == np.random.default_rng(42).integers(2**31 - 1, size=5)).all()


# --- registration -------------------------------------------------------------------------------------------------


def _python(code: str) -> str:
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_every_miniwob_task_has_an_id() -> None:
    assert GENERIC_ID in registry
    ids = {i for i in registry if i.startswith("webagent/miniwob-")}
    assert ids == {miniwob_id(t) for t in list_miniwob_tasks()} and len(ids) > 100
    assert registry[miniwob_id("click-button")].kwargs == {"spec": "miniwob:click-button"}


def test_ids_are_registered_in_either_import_order_without_loading_playwright() -> None:
    count = "sum(i.startswith('webagent/') for i in gymnasium.envs.registry)"
    heavy = "[m for m in ('playwright', 'torch', 'webagent.tasks') if m in sys.modules]"
    # import webagent alone leaves gymnasium unimported; importing it afterwards registers the ids
    out = _python(f"import sys, webagent; print('gymnasium' in sys.modules); import gymnasium; print({count}, {heavy})")
    assert out.splitlines() == ["False", f"{len(list_miniwob_tasks()) + 1} []"]
    out = _python(f"import sys, gymnasium, webagent; print({count}, {heavy})")
    assert out == f"{len(list_miniwob_tasks()) + 1} []"


def test_without_gymnasium_importing_webagent_and_webenv_still_works() -> None:
    out = _python("import sys; sys.modules['gymnasium'] = None\n"
                  "import webagent\nfrom webagent.tasks import WebEnv\n"
                  "print([c.__module__ for c in WebEnv.__mro__])")
    assert "gymnasium" not in out and "webagent.tasks.gym" in out


# --- real pages -----------------------------------------------------------------------------------------------------


def _check_env_quietly(env_id: str) -> None:
    """gymnasium's full checker (its determinism checks need the spec ``make`` sets), failing on any warning."""
    env = gymnasium.make(env_id)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped)
    finally:
        env.close()


@pytest.mark.browser
@requires_chromium
def test_check_env_passes_on_a_miniwob_task() -> None:
    _check_env_quietly(miniwob_id("click-button"))


@pytest.mark.browser
@requires_chromium
def test_check_env_passes_on_the_webmail_site() -> None:
    _check_env_quietly(register_spec(WEBMAIL, "test-webmail"))


@pytest.mark.browser
@requires_chromium
def test_check_env_passes_on_todomvc() -> None:
    load_or_skip(TODOMVC_PATH)
    _check_env_quietly(register_spec(f"site:{TODOMVC_PATH}#vanillajs", "test-todomvc-vanillajs"))


@pytest.mark.browser
@requires_chromium
def test_make_by_id_and_by_spec_solves_and_truncates() -> None:
    env = gymnasium.make(miniwob_id("click-button"))
    try:
        obs, info = env.reset(seed=4)
        assert info["seed"] == 4 and obs in env.observation_space
        target = next(e for e in obs.elements if e.tag == "button" and e.text == obs.goal.fields["target"])
        assert env.step(Click(ref=target.ref))[1:4] == (1.0, True, False)
    finally:
        env.close()
    env = gymnasium.make(GENERIC_ID, spec="miniwob:click-button", max_steps=2)
    try:
        assert env.observation_space == ObservationSpace(max_steps=2)
        obs, _ = env.reset(seed=4)
        area = next(e for e in obs.elements if e.id == "area")
        assert env.step(Click(ref=area.ref))[1:4] == (0.0, False, False)
        assert env.step(Click(ref=area.ref))[1:4] == (-1.0, False, True)  # a truncated episode failed, as rollout() records
    finally:
        env.close()


@pytest.mark.browser
def test_seeded_resets_repeat_and_unseeded_ones_follow_the_seed(browser) -> None:
    env = WebEnv("miniwob:click-button", browser=browser)
    try:
        first = [env.reset(seed=11)] + [env.reset() for _ in range(3)]
        again = [env.reset(seed=11)] + [env.reset() for _ in range(3)]
        assert [obs for obs, _ in first] == [obs for obs, _ in again]
        assert [info["seed"] for _, info in first] == [info["seed"] for _, info in again]
        assert first[0][1]["seed"] == 11 and len({info["seed"] for _, info in first}) == 4
        assert len({obs.goal.fields["target"] for obs, _ in first}) > 1  # the drawn seeds are different episodes
        other, _ = env.reset(seed=12)
        assert other != first[0][0]
    finally:
        env.close()
    assert browser.is_connected()  # a shared browser stays open


@pytest.mark.browser
def test_sampled_actions_play_whole_episodes_on_a_site(browser) -> None:
    """env.step(env.action_space.sample()) is a random policy: every draw applies to the page it is drawn for."""
    env = WebEnv(WEBMAIL, browser=browser, max_steps=6)
    env.action_space.seed(0)
    kinds = set()
    try:
        for seed in range(4):
            obs, _ = env.reset(seed=seed)
            done = False
            while not done:
                action = env.action_space.sample()
                assert action in env.action_space
                validate_action(action, obs)
                kinds.add(type(action).__name__)
                obs, reward, terminated, truncated, info = env.step(action)
                assert obs in env.observation_space
                assert "action failed" not in info["reason"], info["reason"]
                done = terminated or truncated
            assert reward in (-1.0, 0.0, 1.0)
    finally:
        env.close()
    assert len(kinds) >= 3


@pytest.mark.browser
def test_an_action_the_page_cannot_take_ends_the_episode_as_a_failure(browser) -> None:
    env = WebEnv("miniwob:click-button", browser=browser)
    try:
        obs, _ = env.reset(seed=0)
        missing = max(e.ref for e in obs.elements) + 100
        after, reward, terminated, truncated, info = env.step(Click(ref=missing))
        assert (after, reward, terminated, truncated) == (obs, -1.0, True, False)
        assert info["reason"].startswith("action failed") and f"ref {missing}" in info["reason"]
        with pytest.raises(EnvStateError):
            env.step(Terminate())
        obs, _ = env.reset(seed=0)
        with pytest.raises(TypeError):
            env.step("click the button")
        target = next(e for e in obs.elements if e.tag == "button" and e.text == obs.goal.fields["target"])
        assert env.step(Click(ref=target.ref))[1] == 1.0
    finally:
        env.close()
        env.close()  # closing twice is allowed (check_env asks for it)
