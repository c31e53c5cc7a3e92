"""The browser UI against headless Chromium: frames, dashboard, operator page, keyboard wheel."""

from __future__ import annotations

import os
import threading
import time
import urllib.error
import urllib.request

import pandas as pd
import pytest

from sharedsteer.errors import InputError
from sharedsteer.hil.runtime import KeyboardWheel, build_realtime_run
from sharedsteer.hil.server import UiServer, scene_of
from sharedsteer.scenarios.scenario import load_scenario

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--autoplay-policy=no-user-gesture-required"]


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.skip("Chromium not found at /usr/bin/chromium; install the Debian package: apt-get install chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def server():
    s = UiServer(0).start()
    yield s
    s.stop()


def _frame(**kw):
    f = {"x": 0.0, "y": 0.0, "heading": 0.0, "time": 0.0, "hmi_message": "", "beep": 0, "obstacles": [],
         "automation_engaged": 0, "safe_state": 0, "steering_angle": 0.0}
    f.update(kw)
    return f


def test_a_token_is_always_required_and_kept_in_a_cookie():
    s = UiServer(0, token="a-token-of-sixteen-or-more").start()
    try:
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://127.0.0.1:{s.port}/driver", timeout=5)
        assert e.value.code == 403
        assert s.url("driver").endswith("/driver?token=a-token-of-sixteen-or-more")
        r = urllib.request.urlopen(s.url("driver"), timeout=5)
        assert b"<canvas" in r.read()
        cookie = r.headers["Set-Cookie"].split(";")[0]
        assert cookie == f"sharedsteer_token_{s.port}=a-token-of-sixteen-or-more"
        assert "HttpOnly" in r.headers["Set-Cookie"] and "SameSite=Strict" in r.headers["Set-Cookie"]
        css = urllib.request.Request(f"http://127.0.0.1:{s.port}/static/style.css", headers={"Cookie": cookie})
        assert b"#survey" in urllib.request.urlopen(css, timeout=5).read()
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://127.0.0.1:{s.port}/static/../server.py?token=a-token-of-sixteen-or-more",
                                   timeout=5)
        assert e.value.code == 404
    finally:
        s.stop()
    loopback = UiServer(0)  # no token given: a random one, on loopback too
    assert len(loopback.token) >= 32 and loopback.token != UiServer(0).token


def test_dashboard_follows_hmi_events(browser, server):
    hub = server.hub
    hub.set_scene(scene_of(load_scenario("ch3"), "coupled_low"))
    page = browser.new_page()
    page.goto(server.url("driver"))
    page.wait_for_function("window.sharedsteer.scene !== null", timeout=10000)
    assert page.inner_text("#label") == ""  # the condition name is a Chapter 2 feature
    for msg, cls in [("LANE DEPARTURE", "warning"), ("AUTOMATION IS ON", "info"), ("TAKE OVER CONTROL", "alert"),
                     ("", "")]:
        hub.publish(_frame(x=10.0, y=-2.0, hmi_message=msg, automation_engaged=int(bool(msg))))
        page.wait_for_function(f"document.getElementById('message').textContent === {msg!r}", timeout=5000)
        assert page.get_attribute("#message", "class") == cls
    hub.publish(_frame(beep=1))
    hub.publish(_frame(beep=1))
    page.wait_for_function("window.sharedsteer.beeps === 2", timeout=5000)
    # Chapter 2: the condition name in the corner and the Autopilot symbol
    hub.set_scene(scene_of(load_scenario("ch2"), "autopilot"))
    page.wait_for_function("document.getElementById('label').textContent === 'Autopilot'", timeout=5000)
    hub.publish(_frame(hmi_message="AUTOPILOT ENGAGED", automation_engaged=1))
    page.wait_for_function("document.getElementById('engaged').className === 'on'", timeout=5000)
    hub.publish(_frame(hmi_message="", automation_engaged=0))
    page.wait_for_function("document.getElementById('engaged').className === ''", timeout=5000)
    assert page.is_visible("#engaged")
    page.close()


def test_live_run_frames_operator_page_and_keyboard_wheel(browser, server, tmp_path):
    wheel = KeyboardWheel()
    rr = build_realtime_run("ch2", scheme="manual", wheel=wheel, out=tmp_path / "ui.parquet", duration=12.0,
                            ui=server.hub, storm_misses=10**6)
    result = {}
    th = threading.Thread(target=lambda: result.update(res=rr.execute()), daemon=True)
    driver = browser.new_page(viewport={"width": 960, "height": 540})
    operator = browser.new_page(viewport={"width": 1280, "height": 720})
    driver.goto(server.url("driver"))
    operator.goto(server.url("operator"))
    th.start()
    try:
        driver.wait_for_function("window.sharedsteer.frame !== null && window.sharedsteer.frames > 5", timeout=15000)
        a = driver.evaluate("document.getElementById('view').toDataURL()")
        f1 = driver.evaluate("window.sharedsteer.frame.time")
        time.sleep(0.5)
        assert driver.evaluate("window.sharedsteer.frame.time") > f1 + 0.2
        # the view moves with the vehicle; a loaded machine may repaint the canvas late, so wait
        # for the change (a frozen view still fails after 10 s)
        driver.wait_for_function("a => document.getElementById('view').toDataURL() !== a", arg=a, timeout=10000)
        driver.keyboard.down("ArrowLeft")
        time.sleep(1.5)
        driver.keyboard.up("ArrowLeft")
        operator.wait_for_function("window.sharedsteer.plotted > 20", timeout=10000)
        assert operator.inner_text("#rate").endswith("Hz")
        assert operator.inner_text("#condition").startswith("Manual Control")
        operator.click("#stop")
        th.join(timeout=20)
    finally:
        th.join(timeout=20)
        rr.close()
        driver.close()
        operator.close()
    res = result["res"]
    assert res.message == "ui: stopped by the operator" and res.time < 11.0
    df = pd.read_parquet(tmp_path / "ui.parquet")
    assert df.steering_angle.max() > 0.2  # the arrow key turned the keyboard wheel to the left
    assert df.heading.max() > 0.0


def test_session_with_operator_start_and_web_survey(browser, server, tmp_path):
    """A one-trial session: the operator starts it, the participant answers the survey in the page."""
    import sqlite3

    from sharedsteer.hil.session import run_session

    study = tmp_path / "one.toml"
    study.write_text('name = "one"\nchapter = 3\ndesign = "within"\nparticipants = 1\nscenario = "ch3"\n'
                     '[[conditions]]\nscheme = "coupled_low"\nrepetitions = 1\n')
    hub = server.hub
    result = {}

    def session():
        try:
            result["res"] = run_session(study, tmp_path / "study", wheel=KeyboardWheel(), ui=hub,
                                        wait_for_operator=True, break_seconds=0, duration=1.5, storm_misses=10**6,
                                        survey=lambda p, problem: hub.wait_for_survey(timeout=60), log=lambda m: None)
        except Exception as exc:  # reported by the assertion below
            result["error"] = exc

    driver = browser.new_page()
    operator = browser.new_page()
    driver.goto(server.url("driver"))
    operator.goto(server.url("operator"))
    th = threading.Thread(target=session, daemon=True)
    th.start()
    try:
        operator.wait_for_function("window.sharedsteer.status && window.sharedsteer.status.state === 'waiting'",
                                   timeout=30000)
        operator.click("#start")
        driver.wait_for_selector("#survey", state="visible", timeout=60000)
        for item, value in (("driving_satisfaction", 4), ("trust_in_automation", 2),
                            ("awareness_of_automation_actions", 5), ("perceived_control", 3)):
            driver.check(f"input[name={item}][value='{value}']")
        # a 24 kB comment (the issue's, once dropped silently) is refused where the participant sees it
        driver.fill("#comments", "x" * 24000)
        driver.click("#submit-survey")
        driver.wait_for_function("document.getElementById('survey-error').textContent.includes('limit is 4000')",
                                 timeout=10000)
        assert driver.is_visible("#survey") and "24000 characters" in driver.inner_text("#survey-error")
        driver.fill("#comments", "the beeps were loud")
        driver.click("#submit-survey")
        th.join(timeout=30)
    finally:
        th.join(timeout=30)
        driver.close()
        operator.close()
    assert "error" not in result, result.get("error")
    assert result["res"].completed == ["P01-T01"]
    with sqlite3.connect(tmp_path / "study" / "study.sqlite") as c:
        rows = dict((item, rating if rating is not None else text)
                    for item, rating, text in c.execute("SELECT item, rating, free_text FROM survey"))
    assert rows == {"driving_satisfaction": 4, "trust_in_automation": 2, "awareness_of_automation_actions": 5,
                    "perceived_control": 3, "comments": "the beeps were loud"}
