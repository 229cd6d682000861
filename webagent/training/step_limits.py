"""Episode step limits per MiniWoB++ task (the authors' configs); 10 for every other task."""

from __future__ import annotations

from webagent.core.limits import DEFAULT_MAX_STEPS

MINIWOB_STEP_LIMITS: dict[str, int] = {
    "click-checkboxes": 7, "click-checkboxes-soft": 7, "click-tab-2-hard": 7, "click-checkboxes-large": 18,
    "book-flight": 15, "book-flight-nodelay": 15, "choose-date": 15, "choose-date-nodelay": 15,
    "choose-date-easy": 15, "choose-date-medium": 15, "social-media": 3, "use-spinner": 20,
    "email-inbox-nl-turk": 6, "email-inbox-forward-nl": 6, "email-inbox-forward-nl-turk": 6,
}


def default_max_steps(task_spec: str) -> int:
    """``miniwob:NAME`` -> that task's limit; flight.* pages 15; anything else 10."""
    name = task_spec.removeprefix("miniwob:")
    if name.startswith("flight."):
        return 15
    return MINIWOB_STEP_LIMITS.get(name, DEFAULT_MAX_STEPS)
