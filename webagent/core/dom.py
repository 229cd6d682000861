"""One element of a page as the agent sees it (the fields of MiniWoB's getDOMInfo, flattened)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

RGBA = tuple[float, float, float, float]

# Tags that accept typed text. Inputs are tagged ``input_<type>`` as in MiniWoB. Typing into a focused <select>
# picks the option whose label starts with the text (the browser's own type-ahead), which is how an agent chooses
# from a list whose native popup is not part of the page.
TYPEABLE_TAGS = frozenset(
    {
        "input_text", "input_password", "input_email", "input_search", "input_tel", "input_url",
        "input_number", "input_date", "input_time", "input_datetime-local", "input_month", "input_week",
        "textarea", "select",
    }
)


class DOMElement(BaseModel):
    """A visible element with a ref that stays stable within an episode.

    ``tag`` is lower-case (``div``, ``input_text``, ``t`` for a text pseudo-element made from a line of mixed
    text). ``value`` is the current value of inputs; for checkboxes and radios ``checked`` holds the state.
    Boxes are in CSS pixels relative to the page's top-left corner.
    """

    model_config = ConfigDict(frozen=True)

    ref: int
    parent: int | None = None
    tag: str
    text: str = ""
    value: str | None = None
    checked: bool | None = None
    id: str = ""
    classes: tuple[str, ...] = ()
    left: float = 0.0
    top: float = 0.0
    width: float = 0.0
    height: float = 0.0
    fg_color: RGBA = (0.0, 0.0, 0.0, 1.0)
    bg_color: RGBA = (1.0, 1.0, 1.0, 0.0)
    focused: bool = False
    tampered: bool = False
    is_leaf: bool = True
    depth: int = Field(default=1, ge=1, description="1 for the root element")

    @property
    def is_text(self) -> bool:
        """A text pseudo-element (a line of mixed text): it can be read but is never an action target."""
        return self.tag == "t"

    @property
    def is_typeable(self) -> bool:
        return self.tag in TYPEABLE_TAGS

    @property
    def center(self) -> tuple[float, float]:
        return (self.left + self.width / 2, self.top + self.height / 2)

    def contains(self, x: float, y: float) -> bool:
        """Whether the page point (x, y) lies in the element's box (edges included)."""
        return self.left <= x <= self.right and self.top <= y <= self.bottom

    @property
    def right(self) -> float:
        return self.left + self.width

    @property
    def bottom(self) -> float:
        return self.top + self.height
