"""Faults give typed errors, and the env recovers from them without leaking Chromium processes."""

from __future__ import annotations

import os
import signal

import pytest

from webagent.browser import (
    AsyncBrowser,
    BrowserCrashedError,
    DetachedElementError,
    NavigationError,
    PageCrashedError,
    StaleRefError,
)
from webagent.core import Click, InvalidActionError
from webagent.tasks import AsyncWebEnv, MiniWoBTask

pytestmark = pytest.mark.browser


def _ref(elements, id_):
    return next(e.ref for e in elements if e.id == id_)


def test_stale_ref_after_new_episode(run, page):
    task = MiniWoBTask("click-button", page)
    run(task.reset(seed=0))
    old = [e for e in run(page.observe()) if e.tag == "button"][0]
    run(page.evaluate("() => { core.endEpisode(0); core.startEpisodeReal(); }"))  # a new episode, not observed
    with pytest.raises(StaleRefError, match="new episode"):
        run(page.act(Click(ref=old.ref)))


def test_unknown_and_removed_refs(run, page, local_url):
    run(page.goto(local_url("navigate.html")))
    elements = run(page.observe())
    with pytest.raises(StaleRefError, match="ref 999"):
        run(page.act(Click(ref=999)))
    vanish = _ref(elements, "vanish")
    run(page.act(Click(ref=vanish)))  # the button removes itself when clicked
    with pytest.raises(DetachedElementError, match=f"ref {vanish}"):
        run(page.act(Click(ref=vanish)))
    with pytest.raises(InvalidActionError):
        run(page.act(Click(ref=-1)))


def test_page_that_navigated_away(run, page, local_url):
    run(page.goto(local_url("navigate.html")))
    elements = run(page.observe())
    stay = _ref(elements, "stay")
    run(page.act(Click(ref=_ref(elements, "leave"))))  # a link: the page goes to other.html
    run(page.raw.wait_for_url("**/other.html", timeout=5000))
    with pytest.raises(NavigationError, match="navigated away"):
        run(page.act(Click(ref=stay)))
    assert any(e.id == "arrived" for e in run(page.observe()))  # observing the new page just works


def test_killed_browser_gives_typed_error_and_env_recovers(run):
    browser = run(AsyncBrowser.launch())
    env = run(AsyncWebEnv.create("miniwob:click-button", browser=browser))
    try:
        obs, _ = run(env.reset(seed=0))
        old_pid, old_processes = browser.pid, browser.process_ids()
        assert old_pid is not None and old_pid in old_processes and len(old_processes) >= 2
        os.kill(old_pid, signal.SIGKILL)
        button = next(e for e in obs.elements if e.tag == "button")
        with pytest.raises(BrowserCrashedError):
            run(env.step(Click(ref=button.ref)))
        obs, _ = run(env.reset(seed=1))  # relaunches the browser and opens a new page
        assert browser.is_connected() and browser.pid != old_pid
        assert obs.goal.fields["target"]
        # nothing of the old instance survives (its whole process group is gone)
        assert not [pid for pid in old_processes if os.path.exists(f"/proc/{pid}") and _alive(pid)]
        assert len(browser.process_ids()) == len(old_processes)
    finally:
        run(env.close())
        run(browser.close())
    assert browser.process_ids() == []


def test_crashed_page_is_replaced_on_reset(run, browser):
    env = run(AsyncWebEnv.create("miniwob:click-button", browser=browser))
    try:
        run(env.reset(seed=0))
        old_page = env.page
        with pytest.raises(PageCrashedError):
            run(old_page.goto("chrome://crash", timeout_s=5))
        assert not old_page.is_usable
        obs, _ = run(env.reset(seed=0))
        assert env.page is not old_page and any(e.tag == "button" for e in obs.elements)
    finally:
        run(env.close())


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
