"""Layer 8: the driving simulator with a device wheel (spec 2.2.2, 3.2.2).

``rig`` the UDP rig protocol and the simulator's end of it; ``emulator`` a motorized wheel held
by a synthetic arm behind that protocol; ``runtime`` the wall-clock runner (device wheel plant,
NMPC in its own process, rate monitor, safe state); ``server`` the browser UI; ``session`` studies
with real participants; ``evdev_wheel`` Linux force-feedback wheels; ``wheels`` their profiles, torque map and stored
calibrations; ``wheel_calibration`` ``wheel list|calibrate``. See ``docs/simulator.md``.
"""
