"""webagent: web agents that learn from a handful of demonstrations.

Layers (imports flow downwards only, ``core`` at the bottom, ``cli`` at the top)::

    cli -> runtime -> training -> export -> policies -> workflows -> demos -> tasks -> browser -> core

(the runtime needs only policies' numpy featurisation, tasks, browser and core: never torch, training or export).
"""

from webagent import gym_registration as _gym_registration
from webagent.core import (
    Action,
    Click,
    DOMElement,
    Episode,
    EpisodeStep,
    Goal,
    InvalidActionError,
    Observation,
    Terminate,
    Type,
)

__version__ = "0.1.0"

# gymnasium.make("webagent/...") ids, registered without importing gymnasium (see webagent.gym_registration).
_gym_registration.install()

# The runtime (onnxruntime + Playwright) loads on first use, so ``import webagent`` stays light.
_RUNTIME_NAMES = ("Agent", "AsyncAgent", "RunResult")


def __getattr__(name: str) -> object:
    if name in _RUNTIME_NAMES:
        import webagent.runtime

        return getattr(webagent.runtime, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Action",
    "Agent",
    "AsyncAgent",
    "Click",
    "DOMElement",
    "Episode",
    "EpisodeStep",
    "Goal",
    "InvalidActionError",
    "Observation",
    "RunResult",
    "Terminate",
    "Type",
    "__version__",
]
