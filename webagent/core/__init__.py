"""Core types every layer speaks: goals, DOM elements, observations, actions, episodes."""

from webagent.core.actions import (
    ELEMENT_ACTIONS,
    PRESS_KEYS,
    Action,
    Click,
    DoubleClick,
    ElementAction,
    Hover,
    Press,
    Terminate,
    Type,
    action_adapter,
    validate_action,
)
from webagent.core.dom import DOMElement
from webagent.core.episode import Episode, EpisodeStep
from webagent.core.errors import InvalidActionError, WebAgentError
from webagent.core.goal import Goal
from webagent.core.observation import Observation

__all__ = [
    "ELEMENT_ACTIONS",
    "PRESS_KEYS",
    "Action",
    "Click",
    "DOMElement",
    "DoubleClick",
    "ElementAction",
    "Hover",
    "Press",
    "Episode",
    "EpisodeStep",
    "Goal",
    "InvalidActionError",
    "Observation",
    "Terminate",
    "Type",
    "WebAgentError",
    "action_adapter",
    "validate_action",
]
