"""Who may use the browser UI and what it accepts (issue 18; docs/reliability.md)."""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
import urllib.error
import urllib.request

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from sharedsteer.errors import InputError
from sharedsteer.hil.server import (MAX_CONNECTIONS, MAX_MESSAGE_BYTES, AccessPolicy, UiServer, load_ui_token,
                                    validate_request)

TOKEN = "the-session-token-for-tests"


@pytest.fixture(scope="module")
def server():
    s = UiServer(0, token=TOKEN).start()
    yield s
    s.stop()


def _ws(server, *, origin="own", token=True, host=None):
    headers = {"Cookie": f"sharedsteer_token_{server.port}={TOKEN}"} if token else {}
    if host:
        headers["Host"] = host
    return connect(f"ws://127.0.0.1:{server.port}/ws",
                   origin=f"http://127.0.0.1:{server.port}" if origin == "own" else origin,
                   additional_headers=headers, open_timeout=5)


def _errors_until_quiet(ws, timeout=1.0):
    out = []
    try:
        while True:
            m = json.loads(ws.recv(timeout=timeout))
            if m["type"] == "error":
                out.append(m)
    except TimeoutError:
        return out


def test_access_policy_names_only_the_server_itself():
    p = AccessPolicy("127.0.0.1", 8765, TOKEN)
    for good in ("127.0.0.1:8765", "localhost:8765", "[::1]:8765", "LOCALHOST:8765"):
        assert p.host_ok(good), good
    for bad in ("evil.example:8765", "127.0.0.1:8766", "127.0.0.1", "", None, "[::1:8765", "localhost:87a5"):
        assert not p.host_ok(bad), bad
    assert p.origin_ok("http://localhost:8765") and not p.origin_ok("http://evil.example")
    assert not p.origin_ok("https://127.0.0.1:8765") and not p.origin_ok("null")
    wild = AccessPolicy("0.0.0.0", 8765, TOKEN, hostnames=("simpc",))
    assert wild.host_ok("192.168.1.20:8765") and wild.host_ok("simpc:8765")
    assert not wild.host_ok("rebound.evil.example:8765")  # a DNS-rebinding name
    ok = {"Host": "127.0.0.1:8765", "Origin": "http://127.0.0.1:8765"}
    assert p.check("/ws?token=" + TOKEN, ok, websocket=True) is None
    assert p.check("/ws", dict(ok, Cookie=f"a=b; sharedsteer_token_8765={TOKEN}"), websocket=True) is None
    assert p.check("/ws?token=wrong", ok, websocket=True)[0] == 403
    assert p.check("/ws?token=" + TOKEN, {"Host": "127.0.0.1:8765"}, websocket=True)[0] == 403  # no Origin
    assert p.check("/driver?token=" + TOKEN, {"Host": "127.0.0.1:8765"}, websocket=False) is None


def test_pages_refuse_a_foreign_host_or_origin(server):
    url = f"http://127.0.0.1:{server.port}/driver?token={TOKEN}"
    for headers, code in (({"Host": f"rebound.evil.example:{server.port}"}, 421),
                          ({"Origin": "http://evil.example"}, 403)):
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=5)
        assert e.value.code == code


def test_websocket_refuses_another_origin_or_no_token(server):
    """Issue: a web page the operator happened to open could read telemetry and steer."""
    for kw in ({"origin": "http://evil.example"}, {"origin": None}, {"token": False},
               {"host": f"evil.example:{server.port}"}):
        with pytest.raises(InvalidStatus) as e:
            _ws(server, **kw)
        assert e.value.response.status_code in (400, 403, 421), kw


def test_invalid_messages_are_answered_with_an_error_and_valid_ones_pass(server):
    hub = server.hub
    hub.take_requests()
    with _ws(server) as ws:
        bad = ["not json", "[1, 2]", json.dumps({"type": "teleport"}), json.dumps({"type": "input", "steer": 5}),
               json.dumps({"type": "input", "steer": "left"}), json.dumps({"type": "input", "steer": 0.1, "x": 1}),
               json.dumps({"type": "operator", "action": "self-destruct"}),
               json.dumps({"type": "survey", "answers": [4, 4, 4, 4]}),
               json.dumps({"type": "survey", "answers": {"comments": "y" * 24000}}), b"\x00\x01"]
        for m in bad:
            ws.send(m)
        errors = _errors_until_quiet(ws)
        assert len(errors) == len(bad)
        assert "steer must be a number from -1 to 1" in errors[3]["message"] and errors[3]["request"] == "input"
        assert errors[7]["request"] == "survey" and "got list" in errors[7]["message"]
        ws.send(json.dumps({"type": "operator", "action": "next"}))
        ws.send(json.dumps({"type": "input", "steer": -0.5, "button": True}))
        deadline = time.monotonic() + 5
        got = []
        while len(got) < 4 and time.monotonic() < deadline:
            got += hub.take_requests()
            time.sleep(0.01)
    # refused survey answers reach the session too (it keeps them on disk and asks again); no
    # other invalid message reaches the simulation
    assert got == [{"type": "survey", "answers": [4, 4, 4, 4]},
                   {"type": "survey", "answers": {"comments": "y" * 24000}}, {"type": "operator", "action": "next"}, {"type": "input", "steer": -0.5, "button": 1}]
    assert hub.wait_for_survey(timeout=1) == [4, 4, 4, 4]
    assert hub.wait_for_survey(timeout=1) == {"comments": "y" * 24000}
    # the simulation side checks too: anything posted that is not a valid request is dropped
    before = hub.invalid
    for m in ([1], {"type": "input", "steer": float("nan")}, {"type": "operator"}, "x", {1: 2}):
        assert hub.post(m) is False
    assert hub.invalid == before + 5 and hub.take_requests() == []


def test_message_and_connection_caps_close_with_a_reason(server):
    with _ws(server) as ws:
        ws.send(json.dumps({"type": "survey", "answers": {"comments": "z" * MAX_MESSAGE_BYTES}}))
        with pytest.raises(ConnectionClosed) as e:
            ws.recv(timeout=5)
        # the reason is websockets' own: "... exceeds limit" (14+) or "over size limit" (13)
        assert e.value.rcvd.code == 1009 and "limit" in e.value.rcvd.reason
    with contextlib.ExitStack() as stack:
        for _ in range(MAX_CONNECTIONS):
            stack.enter_context(_ws(server))
        extra = stack.enter_context(_ws(server))
        with pytest.raises(ConnectionClosed) as e:
            while True:
                extra.recv(timeout=5)
        assert e.value.rcvd.code == 1013 and "too many connections" in e.value.rcvd.reason


def test_the_token_is_on_no_command_line(server):
    for pid in (server._process.pid, os.getpid()):
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            assert TOKEN.encode() not in fh.read()


def test_schema_of_requests():
    assert validate_request({"type": "input", "steer": 1}) == {"type": "input", "steer": 1.0, "button": 0}
    with pytest.raises(InputError, match="button must be 0 or 1"):
        validate_request({"type": "input", "steer": 0.0, "button": 0.5})
    with pytest.raises(InputError, match="steer"):
        validate_request({"type": "input", "steer": True})
    with pytest.raises(InputError, match="unknown field"):
        validate_request({"type": "operator", "action": "stop", "force": 1})
    answers = {"driving_satisfaction": 1, "trust_in_automation": 2, "awareness_of_automation_actions": 3,
               "perceived_control": 4}
    assert validate_request({"type": "survey", "answers": answers})["answers"] == answers


def test_token_from_file_or_environment(tmp_path):
    f = tmp_path / "ui.token"
    f.write_text("x" * 20 + "\n")
    os.chmod(f, 0o600)
    assert load_ui_token(f, environ={}) == "x" * 20
    os.chmod(f, 0o640)
    with pytest.raises(InputError, match="chmod 600"):
        load_ui_token(f, environ={})
    assert load_ui_token(None, environ={"SHAREDSTEER_UI_TOKEN": "y" * 16}) == "y" * 16
    with pytest.raises(InputError, match="16-256 characters"):
        load_ui_token(None, environ={"SHAREDSTEER_UI_TOKEN": "a b"})
    assert load_ui_token(None, environ={}) is None


def test_an_operator_stop_is_recorded_aborted_not_completed(server, tmp_path):
    """Issue: a trial stopped from the operator page was recorded as completed."""
    import sqlite3

    from sharedsteer.hil.runtime import KeyboardWheel
    from sharedsteer.hil.session import run_session

    study = tmp_path / "one.toml"
    study.write_text('name = "one"\nchapter = 3\ndesign = "within"\nparticipants = 1\nscenario = "ch3"\n'
                     '[[conditions]]\nscheme = "manual"\nrepetitions = 2\n')
    result = {}

    def session():
        result["res"] = run_session(study, tmp_path / "study", wheel=KeyboardWheel(), ui=server.hub,
                                    break_seconds=0, duration=20.0, storm_misses=10**6, survey=None,
                                    log=lambda m: None)

    th = threading.Thread(target=session, daemon=True)
    with _ws(server) as ws:
        th.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                m = json.loads(ws.recv(timeout=1))
            except TimeoutError:
                continue
            if m["type"] == "frame" and m["time"] > 0.5:
                break
        ws.send(json.dumps({"type": "operator", "action": "stop"}))
        th.join(timeout=30)
    res = result["res"]
    assert res.stopped == ["P01-T01"] and res.completed == []
    with sqlite3.connect(tmp_path / "study" / "study.sqlite") as c:
        rows = dict(c.execute("SELECT run_id, status || ': ' || coalesce(error, '') FROM trials"))
    assert rows == {"P01-T01": "failed: stopped by the operator (aborted, not completed)", "P01-T02": "pending: "}
