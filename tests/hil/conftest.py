"""Shared fixtures of the real-time (hil) tests."""

import random
import socket
from pathlib import Path

import pytest


def _ephemeral_range() -> tuple[int, int]:
    try:
        low, high = (int(v) for v in Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
        return low, high
    except (OSError, ValueError):
        return 32768, 60999  # the Linux default


@pytest.fixture
def udp_port():
    """A free UDP port on 127.0.0.1 for a process that binds it later, outside the ephemeral range.

    Binding port 0, closing and handing the number on is racy: the next automatic bind (the rig
    emulator's own socket, started first) may be given the same number, and the process that
    binds the port by name then fails with "Address already in use" (seen once in CI). A port
    below the ephemeral range is never handed out automatically, so only an explicit bind can
    take it, and it is checked free here.
    """
    low, _ = _ephemeral_range()
    rng = random.Random()
    for _ in range(200):
        port = rng.randrange(max(1024, low - 12000), low)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    pytest.fail(f"no free UDP port below the ephemeral range (starting at {low})")
