"""Engine components that wrap the agents and the scheme (the adapters of layer 6).

Each adapter turns the engine's named signals into the agent's own observation and its action
back into signals; the agents themselves (``driver``, ``automation``, ``schemes``) know nothing of
the engine. The signal flow of one control period (10 ms):

    plant --(pose, wheel, torques)--> road, world --(obstacles per agent)--> automation
    automation --(theta_A, request/done)--> scheme <--(button)-- driver
    scheme --(gains, coupling, dashboard)--> plant, driver

The driver is a non-feedthrough component: it decides on what it perceived at the previous
sample (10 ms earlier), which breaks the loop driver -> button -> scheme -> dashboard -> driver
and is far below human latency.
"""

from __future__ import annotations

import warnings

from sharedsteer.automation.nmpc import NMPCAutomation, PerceivedObstacle
from sharedsteer.automation.pure_pursuit import EvasionMode
from sharedsteer.driver.synthetic import DriverObservation, SeenObstacle, SyntheticDriver
from sharedsteer.models.steering import TABLE_3_1
from sharedsteer.params import values
from sharedsteer.schemes.base import Scheme, SchemeEvent
from sharedsteer.sim.component import Component


class SchemeComponent(Component):
    """Runs a :class:`~sharedsteer.schemes.base.Scheme` and the dashboard (HMI) of 3.2.6.

    HMI rules: the state's message ("AUTOMATION IS ON", "TAKE OVER CONTROL", the Autopilot
    engaged symbol); otherwise a lane-departure warning when ``|lateral offset - lane centre|``
    exceeds ``lane_departure_threshold`` (3.2.6: 0.6 m; enabled for Chapter 3); beeps four seconds
    after the first take-over request and every two seconds after, until the button.
    """

    inputs = ("button", "automation_request", "automation_done", "lateral_offset", "gain_scale")
    input_defaults = {"button": 0, "automation_request": 0, "automation_done": 0, "lateral_offset": 0.0,
                      "gain_scale": 1.0}
    outputs = ("automation_stiffness", "automation_integral_gain", "decoupled", "automation_engaged", "engaged_symbol",
               "take_over_request", "hmi_message", "beep", "scheme_state", "event")

    def __init__(self, scheme: Scheme, *, lane_offset: float, lane_departure_threshold: float | None,
                 beep_delay: float = 4.0, beep_interval: float = 2.0, period: float = 0.01, name: str = "scheme"):
        self.name, self.period = name, period
        self.scheme = scheme
        self.lane_offset = lane_offset
        self.ldw = lane_departure_threshold
        self.beep_delay, self.beep_interval = beep_delay, beep_interval
        self.reset(None)

    def reset(self, rng):
        self.scheme.reset()
        self._button_was = False
        self._cancelled_request = False
        self._tor_since = None
        self._next_beep = None

    def _out(self, event=""):
        c = self.scheme.coupling
        return {"automation_stiffness": c.automation_stiffness, "automation_integral_gain": c.automation_integral_gain, "decoupled": float(c.decoupled),
                "automation_engaged": int(c.automation_engaged), "engaged_symbol": int(bool(c.message)),
                "take_over_request": int(self.scheme.take_over_request), "hmi_message": c.message,
                "beep": 0, "scheme_state": self.scheme.state, "event": event}

    def initial_outputs(self):
        return self._out()

    def update(self, time, u):
        events = []
        pressed = bool(u["button"]) and not self._button_was
        self._button_was = bool(u["button"])
        request = bool(u["automation_request"])
        if pressed:
            events.append("button")
            if self.scheme.offer(SchemeEvent.BUTTON, time):
                events.append(f"state:{self.scheme.state}")
                # the button cancels the request standing when it was pressed: the automation
                # learns of the hand-back one sample later, and its old request must not
                # re-engage it; only a new request (the signal low, then high) does
                self._cancelled_request = request
        if not request:
            self._cancelled_request = False
        if request and not self._cancelled_request and self.scheme.offer(SchemeEvent.AUTOMATION_REQUEST, time):
            events.append(f"state:{self.scheme.state}")
        if u["automation_done"] and self.scheme.offer(SchemeEvent.AUTOMATION_DONE, time):
            events.append(f"state:{self.scheme.state}")
        out = self._out(";".join(events))
        g = float(u["gain_scale"])
        out["automation_stiffness"] *= g
        out["automation_integral_gain"] *= g
        # take-over request timing and beeps
        beep = 0
        if self.scheme.take_over_request:
            if self._tor_since is None:
                self._tor_since, self._next_beep = time, time + self.beep_delay
            if time >= self._next_beep - 1e-9:
                beep, self._next_beep = 1, self._next_beep + self.beep_interval
        else:
            self._tor_since = self._next_beep = None
        out["beep"] = beep
        if not out["hmi_message"] and self.ldw is not None and abs(u["lateral_offset"] - self.lane_offset) > self.ldw:
            out["hmi_message"] = "LANE DEPARTURE"
        return out

    def describe(self):
        return {"kind": "Scheme", "name": self.scheme.name, "label": self.scheme.label}


class DriverComponent(Component):
    """Adapter of :class:`~sharedsteer.driver.synthetic.SyntheticDriver` (non-feedthrough)."""

    direct_feedthrough = False
    inputs = ("x", "y", "heading", "speed", "station", "lateral_offset", "steering_angle", "steering_rate",
              "driver_torque", "human_obstacles", "take_over_request", "beep", "engaged_symbol", "hit",
              "yaw_rate", "steering_acceleration")
    # steering_acceleration None: the plant reports none (a device wheel), the driver differences the rate
    input_defaults = {"human_obstacles": (), "take_over_request": 0, "beep": 0, "engaged_symbol": 0, "hit": 0,
                      "driver_torque": 0.0, "yaw_rate": 0.0, "steering_acceleration": None}
    outputs = ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping", "button")

    def __init__(self, make_driver, *, period: float = 0.01, name: str = "driver"):
        # make_driver(rng) -> SyntheticDriver: the driver is built at reset from its own stream
        self.name, self.period = name, period
        self.make_driver = make_driver
        self.driver: SyntheticDriver | None = None
        self._action = None

    def reset(self, rng):
        self.driver = self.make_driver(rng)
        relaxed = TABLE_3_1["manual"]  # the arm before the driver's first action: Manual Driving's
        self._action = {"driver_setpoint": 0.0, "driver_setpoint_rate": 0.0, "arm_stiffness": relaxed.arm_stiffness,
                        "arm_damping": relaxed.arm_damping, "button": 0}

    def initial_outputs(self):
        return dict(self._action)

    def output(self, time):
        return self._action

    def advance(self, time, u):
        seen = tuple(SeenObstacle(o.index, o.spec.station, o.lateral_offset, o.half_width)
                     for o in u["human_obstacles"])
        obs = DriverObservation(
            time=time, x=u["x"], y=u["y"], heading=u["heading"], speed=u["speed"], station=u["station"],
            lateral_offset=u["lateral_offset"], steering_angle=u["steering_angle"],
            steering_rate=u["steering_rate"], felt_torque=0.0, hand_torque=-u["driver_torque"], obstacles=seen,
            take_over_request=bool(u["take_over_request"]), beep=bool(u["beep"]),
            engaged_symbol=bool(u["engaged_symbol"]), hit=bool(u["hit"]), yaw_rate=u["yaw_rate"],
            steering_acceleration=u["steering_acceleration"])
        a = self.driver.act(obs)
        self._action = {"driver_setpoint": a.driver_setpoint, "driver_setpoint_rate": a.driver_setpoint_rate,
                        "arm_stiffness": a.arm_stiffness, "arm_damping": a.arm_damping, "button": int(a.button)}

    def describe(self):
        d = self.driver
        return {"kind": "SyntheticDriver", "params": values(d.p) if d else None}


def _perceived(obstacles):
    """The world's obstacles as the automation perceives them (``automation.nmpc.PerceivedObstacle``)."""
    out = []
    for o in obstacles:
        sh = o.shape
        if hasattr(sh, "radius"):
            out.append(PerceivedObstacle(sh.x, sh.y, sh.radius, sh.radius, 0.0, o.index))
        else:
            out.append(PerceivedObstacle(sh.x, sh.y, sh.semi_axis_along, sh.semi_axis_across, sh.heading, o.index))
    return out


class NmpcAutomationComponent(Component):
    """The Chapter 2 automation: the NMPC planner with the 2.2.3 timing, and the active-safety check.

    Every ``replan_period`` (t_s = 0.3 s) it samples the vehicle state and its perceived obstacles
    and computes a plan that becomes the setpoint theta_A at the next replan instant (the
    hand-over ``automation.nmpc.NMPCAutomation``, the first plan of a run included). With a ``supervisor``
    (``automation.active_safety.ActiveSafetySupervisor``, Active Safety) it raises a request
    when holding the driver's current road-wheel angle leads into a perceived obstacle (the
    feasibility check of 2.2.4.3) and signals done once every such obstacle is passed.
    ``engaged`` says whether the scheme gives its torque authority (plans made without it start
    from the wheel's measured motion, so an engagement is bumpless; ``NMPCPlanner.plan``).
    ``confidence`` (0..1) is its belief that an intervention is needed now: 1 when the current
    course leads into a perceived obstacle, 0.5 when obstacles are perceived but cleared, 0.25
    on a clear road (used by adaptive HSC).
    """

    inputs = ("x", "y", "heading", "lateral_speed", "yaw_rate", "road_wheel_angle", "steering_rate",
              "automation_obstacles", "engaged")
    input_defaults = {"automation_obstacles": (), "engaged": 1}
    outputs = ("automation_setpoint", "automation_setpoint_rate", "road_wheel_command", "automation_request",
               "automation_done", "confidence", "planner_status", "planner_solve_time", "event")

    def __init__(self, planner, supervisor, *, steering_ratio: float, intervene: bool = False,
                 replan_period: float = 0.3, period: float = 0.01, name: str = "automation"):
        self.name, self.period = name, period
        self.planner, self.supervisor = planner, supervisor
        self.handover = NMPCAutomation(planner, first_plan_at_once=False)
        self.ratio = steering_ratio
        self.intervene = intervene
        self.replan_ticks = int(round(replan_period / period))
        self.reset(None)

    def reset(self, rng):
        self.handover.reset()
        self.supervisor.reset()
        self._tick = 0
        self._engaged = False
        self._confidence = 0.25
        self._status, self._solve = "", 0.0

    def initial_outputs(self):
        return {"automation_setpoint": 0.0, "automation_setpoint_rate": 0.0, "road_wheel_command": 0.0,
                "automation_request": 0, "automation_done": 0, "confidence": 0.25, "planner_status": "",
                "planner_solve_time": 0.0, "event": ""}

    def update(self, time, u):
        events, done = [], 0
        if self._tick % self.replan_ticks == 0:
            perceived = _perceived(u["automation_obstacles"])
            state = (u["x"], u["y"], u["lateral_speed"], u["yaw_rate"], u["heading"], u["road_wheel_angle"])
            plan = self.handover.replan(time, state, perceived, u["steering_rate"] / self.ratio,
                                        has_authority=bool(u["engaged"]))
            self._status, self._solve = plan.status, plan.solve_time
            if not plan.ok:
                events.append(f"replan:{plan.status}")
            threats = self.supervisor.threats(state, perceived) if perceived else []
            self._confidence = 1.0 if threats else (0.5 if perceived else 0.25)
            if self.intervene:
                decision = self.supervisor.update(time, state, perceived)
                if decision.event:
                    events.append(f"active_safety:{decision.event}")
                if self._engaged and not decision.engaged:
                    done = 1
                self._engaged = decision.engaged
        self._tick += 1
        theta_a, rate, sa = self.handover.setpoint(time)
        return {"automation_setpoint": theta_a, "automation_setpoint_rate": rate, "road_wheel_command": sa,
                "automation_request": int(self._engaged), "automation_done": done,
                "confidence": self._confidence, "planner_status": self._status, "planner_solve_time": self._solve,
                "event": ";".join(events)}

    def describe(self):
        return {"kind": "NMPC", "intervene": self.intervene, "settings": values(self.planner.settings),
                "active_safety": values(self.supervisor.params)}


class PurePursuitAutomation(Component):
    """The Chapter 3 automation: ``automation.pure_pursuit.EvasionController`` at the control rate.

    It requests authority when its controller starts an evasion, signals done when the controller
    is back at the lane centre (the take-over request), and hands control back (``take_over``)
    when the scheme reports that the automation is no longer engaged (the driver's button).

    An evasion the scheme never granted authority to (Manual Driving, where the setpoint is
    computed for the Driver Lag of 3.2.7 but drives nothing) ends when its path is done: with
    nobody to hand the wheel back to there is no take-over request to wait on. (Before, such a
    controller kept the lane centre for the rest of the trial, and its lane-keeping setpoint,
    about 200 deg of wheel per metre of offset at the 3 m look-ahead, crossed the Driver Lag's
    5 deg before the next obstacle's evasion began.)
    """

    inputs = ("x", "y", "heading", "automation_obstacles", "engaged")
    input_defaults = {"automation_obstacles": (), "engaged": 0}
    outputs = ("automation_setpoint", "automation_setpoint_rate", "road_wheel_command", "automation_request",
               "automation_done", "confidence", "event")

    def __init__(self, controller, *, period: float = 0.01, name: str = "automation"):
        self.name, self.period = name, period
        self.controller = controller
        self.reset(None)

    def reset(self, rng):
        self.controller.reset()
        self._was_engaged = False
        self._granted = False  # the scheme engaged the automation during the present evasion
        self._last = 0.0
        self._mode = "off"

    def initial_outputs(self):
        return {"automation_setpoint": 0.0, "automation_setpoint_rate": 0.0, "road_wheel_command": 0.0,
                "automation_request": 0, "automation_done": 0, "confidence": 0.25, "event": ""}

    def update(self, time, u):
        events = []
        engaged = bool(u["engaged"])
        if self._was_engaged and not engaged:
            self.controller.take_over(time)
        self._was_engaged = engaged
        # 3.2.6: "as soon as the obstacle stopped, the automation system performed an evasive
        # steering maneuver": one still moving in does not trigger it
        out = self.controller.step(time, u["x"], u["y"], u["heading"],
                                   [o.shape for o in u["automation_obstacles"] if o.lateral_speed == 0.0])
        if out.mode is EvasionMode.OFF:
            self._granted = False
        else:
            self._granted = self._granted or engaged
        if out.mode is EvasionMode.TAKE_OVER_REQUEST and not self._granted:
            self.controller.take_over(time)
            out = self.controller.step(time, u["x"], u["y"], u["heading"], ())
        mode = out.mode.value
        if mode != self._mode:
            events.append(f"automation:{mode}")
            self._mode = mode
        theta = out.steering_wheel_angle if out.steering_wheel_angle is not None else 0.0
        delta = out.road_wheel_angle if out.road_wheel_angle is not None else 0.0
        rate = (theta - self._last) / self.period
        self._last = theta
        evading = out.mode is EvasionMode.EVADING
        # request while evading, done while requesting the take-over: a new evasion from the
        # take-over request is a new request the scheme sees
        return {"automation_setpoint": theta, "automation_setpoint_rate": rate, "road_wheel_command": delta,
                "automation_request": int(evading), "automation_done": int(out.take_over_request),
                "confidence": 1.0 if out.mode is not EvasionMode.OFF else 0.25, "event": ";".join(events)}

    def describe(self):
        return {"kind": "PurePursuit", "params": values(self.controller.params),
                "faults": repr(self.controller.faults)}


class AdaptiveImpedance(Component):
    """Adaptive-impedance haptic shared control (6.3.1): the automation's gains scale with its
    confidence and yield to the driver's measured torque.

    ``gain_scale = min_scale + (1 - min_scale) * confidence * (1 - min(|tau_H| / yield_torque, 1))``,
    low-passed with ``time_constant``. High confidence in an emergency (the current course leads
    into a perceived obstacle) raises the impedance to the full Table 2.1 gains; a driver pushing
    with ``yield_torque`` or more, or low confidence on a clear road, lowers it towards
    ``min_scale``. All values chosen (docs/schemes.md).
    """

    inputs = ("confidence", "driver_torque")
    outputs = ("gain_scale",)

    def __init__(self, *, min_scale: float = 0.25, yield_torque: float = 3.0, time_constant: float = 0.2,
                 period: float = 0.01, name: str = "adaptive"):
        self.name, self.period = name, period
        self.min_scale, self.yield_torque, self.tc = min_scale, yield_torque, time_constant
        self.scale = 1.0

    def reset(self, rng):
        self.scale = 1.0

    def update(self, time, u):
        target = self.min_scale + (1 - self.min_scale) * u["confidence"] * (
            1 - min(abs(u["driver_torque"]) / self.yield_torque, 1.0))
        self.scale += (target - self.scale) * min(self.period / self.tc, 1.0)
        return {"gain_scale": self.scale}


_RENAMED = {"NmpcAutomation": "NmpcAutomationComponent"}  # old name -> new (issue 17), removed in 0.3


def __getattr__(name: str):
    if name not in _RENAMED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(f"sharedsteer.scenarios.components.{name} is now {_RENAMED[name]} (the component beside "
                  "automation.nmpc.NMPCAutomation); the old name is removed in 0.3", DeprecationWarning, stacklevel=2)
    return globals()[_RENAMED[name]]
