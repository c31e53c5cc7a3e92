"""Cost of the rig protocol's per-packet authentication (docs/simulator.md, rig protocol v2).

A micro-measurement, not a target: CPU time (``time.process_time``, so that other processes on
a shared machine do not count) of the HMAC-SHA256 tag and of encoding and decoding (verifying)
one wheel and one torque packet, best of 7 repeats of 20000 calls. The simulator decodes one
wheel packet and encodes one torque packet per 1 ms tick. Prints JSON (microseconds).

Usage::

    .venv/bin/python benchmarks/rig_mac.py
"""

from __future__ import annotations

import json
import platform
import time
import timeit

from sharedsteer.hil.rig import TorquePacket, WheelPacket, _tag, decode_torque, decode_wheel


def main() -> dict:
    key = b"k" * 32
    wheel = WheelPacket(7, 1.5, 0.25, 0.0, 1, 0, 99)
    torque = TorquePacket(3, 7, 1.5, -2.0, 1, 5)
    wd, td = wheel.encode(key), torque.encode(key)
    cases = {"tag_us": lambda: _tag(key, wd[:44]), "wheel_encode_us": lambda: wheel.encode(key),
             "wheel_decode_us": lambda: decode_wheel(wd, key), "torque_encode_us": lambda: torque.encode(key),
             "torque_decode_us": lambda: decode_torque(td, key)}
    n = 20000
    out = {name: min(timeit.repeat(f, number=n, repeat=7, timer=time.process_time)) / n * 1e6
           for name, f in cases.items()}
    out["per_tick_us"] = out["wheel_decode_us"] + out["torque_encode_us"]
    out["machine"] = platform.machine()
    return out


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
