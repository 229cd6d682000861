"""A Gymnasium-compatible, blocking env over AsyncWebEnv (gymnasium itself stays optional)."""

from __future__ import annotations

from typing import Any

from webagent.browser.sync import shared_loop
from webagent.core import Action, Observation
from webagent.tasks.env import AsyncWebEnv, TaskFactory

try:  # subclass gymnasium.Env only when it is installed, so the core path never needs it
    import gymnasium

    _Base: type = gymnasium.Env
except ImportError:  # pragma: no cover - exercised only without gymnasium
    _Base = object


class WebEnv(_Base):  # type: ignore[misc, valid-type]
    """``env = WebEnv("miniwob:click-button")``; ``obs, info = env.reset(seed=0)``; ``env.step(Click(ref=4))``.

    Observations are ``webagent.core.Observation`` objects and actions ``Click``/``Type``/``Terminate``:
    variable-size structured data with no fixed Gymnasium space, so ``observation_space`` and ``action_space``
    are None (placeholders; wrap the env to vectorise). Step semantics are AsyncWebEnv's.
    """

    metadata: dict[str, Any] = {"render_modes": []}
    observation_space = None
    action_space = None

    def __init__(self, spec: str | TaskFactory, max_steps: int = 10, **task_kwargs: Any) -> None:
        self._runner = shared_loop()
        self.env: AsyncWebEnv = self._runner.run(AsyncWebEnv.create(spec, max_steps=max_steps, **task_kwargs))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Observation, dict[str, Any]]:
        return self._runner.run(self.env.reset(seed, options))

    def step(self, action: Action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        return self._runner.run(self.env.step(action))

    def close(self) -> None:
        self._runner.run(self.env.close())
