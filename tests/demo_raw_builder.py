"""Build small raw MiniWoB++ recordings by hand (our own, modelled on the recorder's format) for tests."""

from __future__ import annotations

from typing import Any


def login_dom(username: str = "", password: str = "", target: int | None = None) -> dict[str, Any]:
    """A login-user page: labels, two inputs (refs 4 and 6) and a Login button (ref 7)."""

    def node(tag: str, ref: int, top: float, children: list | None = None, **extra: Any) -> dict[str, Any]:
        out = {"tag": tag, "ref": ref, "left": 2, "top": top, "width": 120, "height": 20, "id": extra.pop("id", ""),
               "classes": extra.pop("classes", ""), "bgColor": "rgba(0, 0, 0, 0)", "fgColor": "rgb(0, 0, 0)",
               "children": children or [], **extra}
        if ref == target:
            out["recordingTarget"] = True
        return out

    return node("BODY", 1, 0, [
        node("DIV", 2, 50, [
            node("LABEL", 3, 60, text="Username", classes="bold"),
            node("INPUT_text", 4, 75, text="", value=username, id="username", bgColor="rgb(255, 255, 255)"),
            node("LABEL", 5, 100, text="Password", classes="bold"),
            node("INPUT_password", 6, 115, text="", value=password, id="password"),
            node("BUTTON", 7, 140, [{"tag": "t", "ref": -1, "left": 4, "top": 142, "width": 30, "height": 10,
                                     "text": "Login", "children": []}], id="subbtn"),
        ], id="area"),
    ], focused=True)


class Recording:
    """Appends events the way MiniWoB's recorder logs them: each once before (timing 1) and after (timing 3)."""

    def __init__(self, utterance: str = 'Enter the username "ann" and the password "pw" into the text fields and press login.'):
        self.utterance = utterance
        self.username = ""
        self.password = ""
        self.states: list[dict[str, Any]] = [{"time": 0, "action": None, "dom": login_dom()}]

    def _dom(self, target: int | None) -> dict[str, Any]:
        return login_dom(self.username, self.password, target)

    def event(self, kind: str, target: int | None, effect: Any = None, **fields: Any) -> Recording:
        time = len(self.states) * 10
        self.states.append({"time": time, "action": {"type": kind, "timing": 1, **fields}, "dom": self._dom(target)})
        if effect is not None:
            effect()
        self.states.append({"time": time, "action": {"type": kind, "timing": 3, **fields}, "dom": self._dom(target)})
        return self

    def click(self, target: int | None, mouseup: bool = True, click_event: bool = True) -> Recording:
        self.event("mousedown", target, x=10, y=10)
        if mouseup:
            self.event("mouseup", target, x=10, y=10)
        if click_event:
            self.event("click", target, x=10, y=10)
        return self

    def _set(self, target: int, value: str) -> None:
        if target == 4:
            self.username = value
        else:
            self.password = value

    def _get(self, target: int) -> str:
        return self.username if target == 4 else self.password

    def type(self, target: int, text: str) -> Recording:
        for ch in text:
            code = ord(ch.upper())
            self.event("keydown", target, keyCode=code, charCode=0)
            self.event("keypress", target, keyCode=ord(ch), charCode=ord(ch))
            self._set(target, self._get(target) + ch)  # the browser inserts it after the keypress
            self.event("keyup", target, keyCode=code, charCode=0)
        return self

    def key(self, target: int, code: int, modifier: int | None = None, effect: Any = None) -> Recording:
        if modifier is not None:
            self.event("keydown", target, keyCode=modifier, charCode=0)
        self.event("keydown", target, keyCode=code, charCode=0)
        self.event("keyup", target, effect=effect, keyCode=code, charCode=0)
        if modifier is not None:
            self.event("keyup", target, keyCode=modifier, charCode=0)
        return self

    def backspace(self, target: int) -> Recording:
        return self.key(target, 8, effect=lambda: self._set(target, self._get(target)[:-1]))

    def paste(self, target: int, text: str, modifier: int = 17) -> Recording:
        return self.key(target, 86, modifier, effect=lambda: self._set(target, self._get(target) + text))

    def raw(self, reward: float = 1.0) -> dict[str, Any]:
        return {"taskName": "login-user", "utterance": self.utterance, "states": self.states,
                "reward": reward * 0.8, "rawReward": reward}
