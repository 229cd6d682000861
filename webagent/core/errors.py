"""The root of webagent's exception hierarchy; every layer's errors derive from WebAgentError."""


class WebAgentError(Exception):
    """Base class for every error webagent raises on purpose."""


class InvalidActionError(WebAgentError, ValueError):
    """An action that cannot apply to the observation it was chosen for (unknown ref, Type on a non-input...)."""
