"""Hand-built observations shaped like MiniWoB pages (getDOMInfo's fields), shared by the DOMnet/featurizer tests.

The trees follow the real task HTML: body > #wrap > #area > ...; mixed text becomes ``t`` pseudo-elements.
"""

from __future__ import annotations

from webagent.core import DOMElement, Goal, Observation


def _el(ref: int, parent: int | None, depth: int, tag: str, box: tuple[float, float, float, float], *,
        text: str = "", leaf: bool = True, **kw: object) -> DOMElement:  # fmt: skip
    left, top, width, height = box
    return DOMElement(ref=ref, parent=parent, depth=depth, tag=tag, text=text, is_leaf=leaf,
                      left=left, top=top, width=width, height=height, **kw)  # fmt: skip


def _frame() -> list[DOMElement]:
    return [
        _el(1, None, 1, "body", (0, 0, 160, 210), leaf=False),
        _el(2, 1, 2, "div", (0, 0, 160, 210), leaf=False, id="wrap"),
        _el(3, 2, 3, "div", (0, 50, 160, 160), leaf=False, id="area"),
    ]


def login_user_page(username: str = "ashlea", password: str = "k0UQp", typed_user: str | None = None) -> Observation:
    goal = Goal(utterance=f'Enter the username "{username}" and the password "{password}" into the text fields '
                'and press login.', fields={"username": username, "password": password})  # fmt: skip
    elements = _frame() + [
        _el(4, 3, 4, "div", (0, 50, 160, 120), leaf=False, id="form"),
        _el(5, 4, 5, "p", (5, 55, 150, 40), leaf=False),
        _el(6, 5, 6, "label", (5, 55, 60, 16), text="Username", classes=("bold",)),
        _el(7, 5, 6, "input_text", (5, 72, 130, 20), id="username", value=typed_user or "",
            focused=typed_user is not None),  # fmt: skip
        _el(8, 4, 5, "p", (5, 97, 150, 40), leaf=False),
        _el(9, 8, 6, "label", (5, 97, 60, 16), text="Password", classes=("bold",)),
        _el(10, 8, 6, "input_password", (5, 114, 130, 20), id="password", value=""),
        _el(11, 4, 5, "button", (5, 140, 50, 22), text="Login", classes=("secondary-action",),
            bg_color=(0.9, 0.9, 0.9, 1.0)),  # fmt: skip
    ]
    return Observation(goal=goal, elements=tuple(elements), url="miniwob:login-user")


def click_checkboxes_page(targets: tuple[str, ...] = ("kd", "6D"), labels: tuple[str, ...] = ("xq", "kd", "Ab", "6D"),
                          checked: tuple[bool, ...] = (False, False, False, False)) -> Observation:  # fmt: skip
    goal = Goal(utterance="Select " + ", ".join(targets) + " and click Submit.",
                fields={f"target {i}": t for i, t in enumerate(targets)})  # fmt: skip
    elements = _frame() + [_el(4, 3, 4, "div", (0, 55, 160, 100), leaf=False, id="boxes")]
    ref = 5
    for i, (label, state) in enumerate(zip(labels, checked)):
        top = 57 + 20 * i
        elements += [
            _el(ref, 4, 5, "label", (5, top, 60, 18), leaf=False),
            _el(ref + 1, ref, 6, "input_checkbox", (7, top + 2, 13, 13), checked=state, value=""),
            _el(-(ref + 2), ref, 6, "t", (24, top + 2, 20, 14), text=label),
        ]
        ref += 3
    elements.append(_el(ref, 3, 4, "button", (5, 150, 60, 22), text="Submit"))
    return Observation(goal=goal, elements=tuple(elements), url="miniwob:click-checkboxes")


INBOX = (("Ilka", "Mauris", "Id neque."), ("Kiley", "Ut", "Sed tortor."), ("Bob", "Lorem", "Ipsum est."))


def email_inbox_page(utterance: str = "Forward the email from Ilka to Kiley.") -> Observation:
    """The inbox list of email-inbox-forward-nl (a language goal: no fields)."""
    elements = _frame() + [_el(4, 3, 4, "div", (0, 50, 160, 160), leaf=False, id="main")]
    ref = 5
    for i, (sender, subject, body) in enumerate(INBOX):
        top = 52 + 40 * i
        elements += [
            _el(ref, 4, 5, "div", (0, top, 160, 38), leaf=False, classes=("email-thread",)),
            _el(ref + 1, ref, 6, "span", (4, top + 2, 60, 12), text=sender, classes=("email-sender",)),
            _el(ref + 2, ref, 6, "span", (4, top + 14, 80, 12), text=subject, classes=("email-subject",)),
            _el(ref + 3, ref, 6, "span", (4, top + 26, 120, 12), text=body, classes=("email-body",)),
        ]
        ref += 4
    return Observation(goal=Goal(utterance=utterance), elements=tuple(elements), url="miniwob:email-inbox-forward-nl")


def email_forward_page(utterance: str = "Forward the email from Ilka to Kiley.") -> Observation:
    """The forward form of email-inbox-forward-nl: type the recipient, then Send."""
    elements = _frame() + [
        _el(4, 3, 4, "div", (0, 50, 160, 160), leaf=False, id="forward"),
        _el(5, 4, 5, "div", (0, 50, 160, 24), leaf=False),
        _el(6, 5, 6, "span", (4, 54, 20, 14), text="To:"),
        _el(7, 5, 6, "input_text", (30, 52, 120, 18), classes=("forward-sender",), value=""),
        _el(8, 4, 5, "div", (0, 76, 160, 24), leaf=False),
        _el(9, 8, 6, "span", (4, 80, 50, 14), text="Subject:"),
        _el(10, 8, 6, "input_text", (58, 78, 95, 18), classes=("forward-subject",), value="Mauris"),
        _el(11, 4, 5, "textarea", (4, 104, 150, 60), classes=("forward-body",), value="Id neque."),
        _el(12, 4, 5, "span", (4, 170, 40, 20), text="Send", classes=("email-send",)),
    ]
    return Observation(goal=Goal(utterance=utterance), elements=tuple(elements), url="miniwob:email-inbox-forward-nl")


def large_form_page(n_leaves: int) -> Observation:
    """A long form with about ``n_leaves`` leaves (label, input, button rows under nested divs), for size tests."""
    fields = {"name": "Ilka", "city": "Seattle", "code": "k0UQp"}
    elements = _frame() + [_el(4, 3, 4, "div", (0, 50, 160, 20 * n_leaves), leaf=False, id="form")]
    ref, row = 5, 0
    while len([e for e in elements if e.is_leaf]) < n_leaves:
        top = 52 + 22 * row
        elements += [
            _el(ref, 4, 5, "div", (0, top, 160, 20), leaf=False, classes=("row",)),
            _el(ref + 1, ref, 6, "div", (0, top, 160, 20), leaf=False),
            _el(ref + 2, ref + 1, 7, "label", (2, top + 2, 40, 16), text=f"Item {row}"),
            _el(ref + 3, ref + 1, 7, "input_text", (45, top + 2, 70, 16), value=""),
            _el(ref + 4, ref, 6, "button", (120, top + 2, 36, 16), text="OK", classes=("btn", f"b{row % 3}")),
        ]
        ref, row = ref + 5, row + 1
    return Observation(goal=Goal(fields=fields), elements=tuple(elements), url="large-form")


def todo_rows_page(utterance: str, titles: tuple[str, ...] = ("Buy milk", "Walk the dog", "Call mom")) -> Observation:
    """A TodoMVC-shaped list: per row a div holding a checkbox and a label (its delete button shows on hover)."""
    elements = _frame() + [_el(4, 3, 4, "ul", (0, 50, 160, 30 * len(titles)), leaf=False, classes=("todo-list",))]
    for row, title in enumerate(titles):
        ref, top = 5 + 3 * row, 50 + 30 * row
        elements += [
            _el(ref, 4, 5, "div", (0, top, 160, 30), leaf=False, classes=("view",)),
            _el(ref + 1, ref, 6, "input_checkbox", (4, top + 7, 16, 16), classes=("toggle",), checked=False),
            _el(ref + 2, ref, 6, "label", (24, top + 4, 130, 22), text=title),
        ]
    return Observation(goal=Goal(utterance=utterance), elements=tuple(elements), url="todo-rows")


def date_picker_page(utterance: str = "Select 09/15/2016 as the date and hit submit.", shown: str = "December",
                     fields: dict[str, str] | None = None) -> Observation:
    """A jQuery UI date picker open on ``shown`` 2016: Prev / Next, the month and year in the header, a day grid."""
    elements = _frame() + [
        _el(4, 3, 4, "div", (30, 70, 120, 130), leaf=False, classes=("ui-datepicker",)),
        _el(5, 4, 5, "div", (30, 70, 120, 24), leaf=False, classes=("ui-datepicker-header",)),
        _el(6, 5, 6, "span", (32, 76, 16, 16), text="Prev"),
        _el(7, 5, 6, "span", (64, 79, 34, 7), text=shown, classes=("ui-datepicker-month",)),
        _el(8, 5, 6, "span", (100, 79, 16, 7), text="2016", classes=("ui-datepicker-year",)),
        _el(9, 5, 6, "span", (132, 76, 16, 16), text="Next"),
        _el(10, 4, 5, "table", (30, 100, 120, 100), leaf=False, classes=("ui-datepicker-calendar",)),
    ]
    for day in range(1, 31):
        row, col = divmod(day - 1, 7)
        elements.append(_el(10 + day, 10, 6, "a", (31 + 17 * col, 108 + 13.5 * row, 15, 11.5), text=str(day)))
    return Observation(goal=Goal(utterance=utterance, fields=fields or {}), elements=tuple(elements),
                       url="date-picker")


def flight_results_page(utterance: str = "Book the cheapest one-way flight from: Anchorage, AK to: LAX on 12/01/2016.",
                        flights: tuple[tuple[str, str], ...] = (("5h 23m", "$318"), ("1h 5m", "$129"),
                                                                ("11h 40m", "$562")),
                        fields: dict[str, str] | None = None) -> Observation:
    """book-flight's results: one row per flight with its duration and a "Book flight for $N" button."""
    elements = _frame() + [_el(4, 3, 4, "div", (0, 50, 160, 160), leaf=False, id="results")]
    for i, (duration, price) in enumerate(flights):
        row, top = 10 * (i + 1), 52 + 50 * i
        elements += [
            _el(row, 4, 5, "div", (0, top, 160, 48), leaf=False, classes=("flight",)),
            _el(row + 1, row, 6, "div", (2, top, 60, 12), text="Depart:", classes=("flight-depart",)),
            _el(row + 2, row, 6, "div", (2, top + 14, 60, 12), text=duration, classes=("time-duration",)),
            _el(row + 3, row, 6, "button", (80, top + 30, 78, 16), text=f"Book flight for {price}",
                classes=("flight-price",)),
        ]
    return Observation(goal=Goal(utterance=utterance, fields=fields or {}), elements=tuple(elements),
                       url="flight-results")


def shapes_page(utterance: str = "Click on a green item",
                fields: dict[str, str] | None = None) -> Observation:
    """click-shape's SVG grid as the extraction reads it: a shape's fill is its background, a letter's its text
    colour; CSS names (lime, olive) and an hsl() shade of green."""
    green_shade, red_shade = (0.6, 0.84, 0.6, 1.0), (0.78, 0.34, 0.34, 1.0)  # hsl(120, 45%, 72%), hsl(0, 45%, 46%)
    shapes = [("circle", (0.0, 1.0, 0.0, 1.0), ""), ("rect", (0.5, 0.5, 0.0, 1.0), ""), ("text", None, "B"),
              ("polygon", green_shade, ""), ("rect", red_shade, ""), ("circle", (0.0, 0.0, 1.0, 1.0), "")]
    elements = _frame() + [_el(4, 3, 4, "svg", (0, 50, 160, 160), leaf=False, id="area_svg")]
    for i, (tag, fill, text) in enumerate(shapes):
        colours = {"fg_color": (1.0, 1.0, 0.0, 1.0)} if fill is None else {"bg_color": fill}
        elements.append(_el(10 + i, 4, 5, tag, (10 + 24 * i, 60, 20, 20), text=text, **colours))
    return Observation(goal=Goal(utterance=utterance, fields=fields or {}), elements=tuple(elements), url="shapes")


ALL_PAGES = (login_user_page, click_checkboxes_page, email_inbox_page, email_forward_page, date_picker_page,
             flight_results_page)


def test_pages_are_valid_observations() -> None:
    for make in ALL_PAGES:
        obs = make()
        refs = [e.ref for e in obs.elements]
        assert len(set(refs)) == len(refs), make.__name__
        for e in obs.elements:  # depths agree with the parent chain, as getDOMInfo's would
            assert e.parent is None or obs.by_ref[e.parent].depth == e.depth - 1, (make.__name__, e.ref)
        assert obs.leaves(), make.__name__
