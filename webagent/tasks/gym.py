"""A Gymnasium env over AsyncWebEnv, blocking (gymnasium itself stays optional).

``gymnasium.make("webagent/miniwob-click-button")`` or ``WebEnv("site:examples/webmail/task.json")``; the ids are
listed in ``webagent.gym_registration``. Observations are ``webagent.core.Observation`` objects and actions the
``webagent.core.Action`` union, each described by a custom space (``webagent.tasks.gym_spaces``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from webagent.browser import AsyncBrowser
from webagent.browser.sync import shared_loop
from webagent.core import Action, InvalidActionError, Observation
from webagent.core.limits import DEFAULT_MAX_STEPS
from webagent.tasks.env import ACTION_FAILED_REWARD, ACTION_FAILURES, AsyncWebEnv, EnvStateError, TaskFactory

try:  # subclass gymnasium.Env only when it is installed, so the core path never needs it
    import gymnasium

    from webagent.tasks.gym_spaces import ActionSpace, ObservationSpace

    _Base: type = gymnasium.Env
except ImportError:  # pragma: no cover - exercised only without gymnasium
    ActionSpace = ObservationSpace = None  # type: ignore[assignment, misc]

    class _Base:  # type: ignore[no-redef]
        """What WebEnv takes from gymnasium.Env: the episode seed generator, seeded the same way
        (``np.random.default_rng(seed)`` is gymnasium's ``seeding.np_random(seed)``), so a run's seeds do not
        depend on whether gymnasium is installed."""

        _np_random: np.random.Generator | None = None

        @property
        def np_random(self) -> np.random.Generator:
            if self._np_random is None:
                self._np_random = np.random.default_rng()
            return self._np_random

        def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
            if seed is not None:
                self._np_random = np.random.default_rng(seed)

# Task seeds drawn for an unseeded reset lie in [0, SEED_BOUND): every task's RNG takes them (JS seedrandom,
# Python's random.Random).
SEED_BOUND = 2**31 - 1


class WebEnv(_Base):  # type: ignore[misc, valid-type]
    """``env = WebEnv("miniwob:click-button")``; ``obs, info = env.reset(seed=0)``; ``env.step(Click(ref=4))``.

    Step semantics are AsyncWebEnv's (the same rewards, ``truncated`` after ``max_steps`` actions), with two
    differences a Gymnasium caller needs. Seeding: ``reset(seed=s)`` runs the task's episode ``s``, as
    AsyncWebEnv.reset(s) and rollout(seed=s) do, and seeds ``np_random``; ``reset()`` then runs an episode whose
    seed is drawn from ``np_random`` (in ``info["seed"]``), so a seeded sequence of resets repeats. Failed
    actions: every member of ``action_space`` can be stepped, so an action the page cannot take (a ref not on it,
    Type into a non-input, a target gone stale since it was observed) ends the episode as rollout() records it,
    with ACTION_FAILED_REWARD, the unchanged observation and ``info["reason"]`` saying why, instead of raising.
    ``browser``: share an open AsyncBrowser (the env then leaves it open) instead of launching one.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, spec: str | TaskFactory, max_steps: int = DEFAULT_MAX_STEPS, browser: AsyncBrowser | None = None,
                 **task_kwargs: Any) -> None:
        self._runner = shared_loop()
        self.env: AsyncWebEnv = self._runner.run(
            AsyncWebEnv.create(spec, browser=browser, max_steps=max_steps, **task_kwargs))
        self._ended = True
        self._closed = False
        if ObservationSpace is not None:
            self.observation_space = ObservationSpace(max_steps=max_steps)
            self.action_space = ActionSpace.bound_to(self.env)
        else:  # pragma: no cover - exercised only without gymnasium
            self.observation_space = self.action_space = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Observation, dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(SEED_BOUND))
        obs, info = self._runner.run(self.env.reset(episode_seed, options))
        self._ended = False
        return obs, info

    def step(self, action: Action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if self._ended:
            raise EnvStateError("call reset() before step() (the episode has ended)")
        if self.action_space is not None and action not in self.action_space:
            raise TypeError(f"{action!r} is not in the action space (Click, Type, DoubleClick, Hover, Press, "
                            "Terminate)")
        obs_before = self.env.obs
        try:
            obs, reward, terminated, truncated, info = self._runner.run(self.env.step(action))
        except (InvalidActionError, *ACTION_FAILURES) as error:
            assert obs_before is not None  # not ended, so reset() observed the page
            self._ended = True
            return obs_before, ACTION_FAILED_REWARD, True, False, {"reason": f"action failed: {error}",
                                                                   "outcome": None}
        except BaseException:
            self._ended = True  # a crashed page or browser: AsyncWebEnv replaces it on the next reset
            raise
        self._ended = terminated or truncated
        return obs, float(reward), terminated, truncated, info

    def close(self) -> None:
        """Close the page (and the browser, when the env launched it); closing again does nothing."""
        if not self._closed:
            self._closed = True
            self._runner.run(self.env.close())
