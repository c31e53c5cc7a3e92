"""Every control-sharing scheme of Chapters 2 and 3 and the adaptive scheme of 6.3.1.

Gains: Table 2.1 through :func:`sharedsteer.automation.torque.table_2_1_gains` (PI, converted from
V/rad to N m/rad there); Table 3.1 automation impedance K_A through
:func:`sharedsteer.automation.torque.table_3_1_gains` (proportional). The self-centering torque
(1.98 N m/rad in Chapter 3) belongs to the steering model, present in every scheme.
"""

from __future__ import annotations

import math

from sharedsteer.automation.torque import table_2_1_gains, table_3_1_gains
from sharedsteer.errors import InputError, require_in
from sharedsteer.schemes.base import Coupling, Scheme, SchemeEvent
from sharedsteer.schemes.ids import CHAPTER2, CHAPTER3, LABELS, SCHEME_IDS

__all__ = ["make_scheme", "SCHEME_IDS", "CHAPTER2", "CHAPTER3", "LABELS"]

B, REQ, DONE = SchemeEvent.BUTTON, SchemeEvent.AUTOMATION_REQUEST, SchemeEvent.AUTOMATION_DONE

def _pi(condition: str, automation_stiffness: float | None, **kw) -> Coupling:
    g = table_2_1_gains(condition)
    stiffness = g.proportional_gain if automation_stiffness is None else automation_stiffness
    return Coupling(automation_stiffness=stiffness, automation_integral_gain=g.integral_gain, automation_engaged=True, **kw)


def make_scheme(name: str, *, automation_stiffness: float | None = None) -> Scheme:
    """A fresh state machine of scheme ``name``.

    Parameters
    ----------
    name : str
        Scheme identifier (:data:`SCHEME_IDS`).
    automation_stiffness : float, optional
        Proportional automation stiffness K_A (N m/rad) in every state where the automation
        acts, instead of the scheme's Table 2.1 proportional gain or Table 3.1 K_A (the sweep of
        Fig. 3.1); the integral gain is kept. None keeps the published value.

    Returns
    -------
    Scheme
        In its initial state.

    Raises
    ------
    InputError
        For an unknown name, or a negative or non-finite ``automation_stiffness``.

    Examples
    --------
    >>> s = make_scheme("coupled_low", automation_stiffness=12.0)
    >>> {state: c.automation_stiffness for state, c in s.couplings.items()}
    {'driver': 0.0, 'evasion': 12.0, 'take_over_request': 12.0}
    """
    require_in("scheme", name, SCHEME_IDS)
    if automation_stiffness is not None:
        if not (automation_stiffness >= 0 and math.isfinite(automation_stiffness)):
            raise InputError(f"automation_stiffness must be >= 0 N m/rad, got {automation_stiffness!r}")
        automation_stiffness = float(automation_stiffness)
    k = automation_stiffness
    label = LABELS[name]
    if name == "manual":
        # 2.2.4.1 / 3.2.4: the driver alone; the wheel only has its self-centering torque
        return Scheme(name, "manual", {"manual": Coupling()}, {"manual": {}}, label=label)
    if name == "automatic":
        # 2.2.4.2: the automation drives the course alone through the PI law
        return Scheme(name, "engaged", {"engaged": _pi("automatic", k)}, {"engaged": {}}, label=label)
    if name in ("hsc", "adaptive_hsc"):
        # 2.2.4.5: automation torque throughout the run, driver free to act at any time;
        # adaptive_hsc scales the gains with the 6.3.1 law (schemes.adaptive) on top of these
        return Scheme(name, "shared", {"shared": _pi("haptic_shared_control", k)}, {"shared": {}}, label=label)
    if name == "autopilot":
        # 2.2.4.4: the red button toggles between engaged automation and manual control
        return Scheme(name, "engaged",
                      {"engaged": _pi("autopilot", k, message="AUTOPILOT ENGAGED"), "disengaged": Coupling()},
                      {"engaged": {B: "disengaged"}, "disengaged": {B: "engaged"}}, label=label)
    if name == "active_safety":
        # 2.2.4.3: the automation takes complete control when it deems a perceived obstacle
        # likely to be hit, with the higher gains; it turns off once the obstacle is passed
        return Scheme(name, "monitoring", {"monitoring": Coupling(), "intervening": _pi("active_safety", k)},
                      {"monitoring": {REQ: "intervening"}, "intervening": {DONE: "monitoring"}}, label=label)
    # Chapter 3 (3.2.4, 3.2.6): manual driving until an evasion; then automation on, then a
    # take-over request after the return to the lane centre; the button hands control back.
    # The button answers the take-over request only: 3.2.6 describes no way to switch the
    # automation off during its manoeuvre (and Decoupled drivers could not avoid the adversarial
    # manoeuvre, 8/8 hits, which a working off-switch would have allowed). A new obstacle during
    # the take-over request starts a new evasion: the automation still holds the wheel then.
    stiffness = table_3_1_gains(name).automation_stiffness if k is None else k
    on = Coupling(automation_stiffness=stiffness, decoupled=(name == "decoupled"), automation_engaged=True, message="AUTOMATION IS ON")
    tor = Coupling(automation_stiffness=stiffness, decoupled=(name == "decoupled"), automation_engaged=True, message="TAKE OVER CONTROL")
    return Scheme(name, "driver", {"driver": Coupling(), "evasion": on, "take_over_request": tor},
                  {"driver": {REQ: "evasion"}, "evasion": {DONE: "take_over_request"},
                   "take_over_request": {B: "driver", REQ: "evasion"}},
                  label=label, take_over_state="take_over_request")
