"""webagent: web agents that learn from a handful of demonstrations.

Layers (imports flow downwards only, ``core`` at the bottom, ``cli`` at the top)::

    cli -> runtime -> export -> training -> policies -> workflows -> demos -> tasks -> browser -> core
"""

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

__all__ = [
    "Action",
    "Click",
    "DOMElement",
    "Episode",
    "EpisodeStep",
    "Goal",
    "InvalidActionError",
    "Observation",
    "Terminate",
    "Type",
    "__version__",
]
