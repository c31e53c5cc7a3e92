"""A synthetic driver: a model of a person at the wheel, acting only on what it perceives and feels.

What the driver perceives (:class:`DriverObservation`): its own vehicle pose, speed and position on
the road, the road ahead (its intended lane), the obstacles *shown to it* (the world decides
visibility: range, human faults, sudden appearance), the dashboard (message, take-over request,
beeps, the automation-engaged symbol), and by feel the steering-wheel angle and rate and the motor
torque it must resist or yield to. It never sees a scheme name, a fault label or the automation's
internals.

What it does (:class:`DriverAction`): a steering setpoint theta_H (rad) applied through its arm
impedance (K_H, B_H; eq. 3.2), a grip level (hands on or off), and button presses.

Mechanisms, each with its own state and parameters (:class:`DriverParams`):

* **Steering control**: the two-point law (``driver.two_point``) on an intended path: the lane
  centre, or an evasion path around an obstacle the driver has decided to avoid (side chosen from
  the free road space and from the direction it is already moving or being pushed).
* **Reaction**: a perceived event (an obstacle appearing, a take-over request, the automation not
  responding) is acted on after an onset delay drawn from a lognormal distribution with a
  physiological floor; the median moves from the *expected* to the *surprise* value as the
  driver's expectancy falls (expectancy grows with recently encountered obstacles), and grows as
  vigilance falls (REFERENCES.md s.2: 0.70-0.75 s expected, about 1.25-1.5 s surprise, floor 0.3 s).
* **Neuromuscular arm**: relaxed impedance from the load-dependent fit through Table 3.1
  (``models.arm``), raised by co-contraction when the driver opposes the torque it feels
  (stronger when it is convinced, e.g. evading an obstacle it sees, and when it trusts the
  automation less), and by a startle reflex to sudden unfamiliar torque; relaxed otherwise.
  When it yields (trusting, not convinced, pushed), its setpoint follows the wheel.
* **Monitoring**: with the automation engaged and an obstacle in view, if the vehicle has not
  started to move clear by the driver's decision time-to-collision, the driver concludes the
  automation is not responding and intervenes (presses the button if there is an engaged symbol
  to turn off, and steers).
* **Trust, vigilance, familiarity, mode belief**: trust rises with incident-free automation
  authority and successful automation evasions and falls with hits and non-responses; vigilance
  falls with time under automation authority without incident; familiarity is the recent
  fraction of time the wheel carried automation torque; the driver believes it is in control
  when the wheel responds to its effort (torque felt plus the wheel moving as it steers).

Parameters marked "chosen" in :class:`DriverParams` are modelling choices, documented in
``docs/driver.md``; per-participant values are drawn by :func:`draw_participant`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from sharedsteer.driver.two_point import TwoPointParams, TwoPointState, two_point_step, visual_angle, wrap_angle
from sharedsteer.models.arm import arm_impedance
from sharedsteer.params import param, validate

_RT = "REFERENCES.md s.2 (Green 2000; Summala 1981)"


@dataclass(frozen=True)
class DriverParams:
    """Parameters of one synthetic participant (SI units, angles at the steering wheel)."""

    # reaction
    reaction_floor: float = param(0.3, "s", _RT + ": fastest steering latency about 0.3 s", positive=True)
    reaction_expected: float = param(0.5, "s", "spec 3.3.2.4: Manual Driving drivers' setpoint passed 5 degrees 0.50 s "
                                     "after an expected-but-sudden obstacle appeared; " + _RT + " give 0.70-0.75 s for "
                                     "braking, which adds the foot's movement", positive=True)
    reaction_surprise: float = param(1.1, "s", _RT + ": 1.25 s unexpected, 1.5 s surprise for braking, less the "
                                     "0.2-0.4 s the foot needs (chosen); steering needs no such movement", positive=True)
    haptic_threshold: float = param(1.0, "N m", "chosen: a wheel torque clearly above the centering feel, "
                                    "which the driver notices as the automation acting", positive=True)
    haptic_reaction: float = param(0.18, "s", "chosen: median onset of a voluntary response to a torque on the "
                                   "hands (tactile simple reactions about 0.15 s, faster than visual ones; spec "
                                   "3.3.2.4 measured driver lags of 0.14-0.24 s behind the automation in the "
                                   "coupled schemes)", positive=True)
    relaxed_grip: float = param(0.5, "-", "chosen: a driver going along with the wheel relaxes its grip (3.2.4) to this "
                                "fraction of the unloaded impedance (Table 3.1 Manual Driving: 3.8 N m/rad, 0.56 N m s/rad)",
                                positive=True)
    haptic_quiet_time: float = param(1.0, "s", "chosen: a torque episode ends after the wheel has been "
                                     "quiet (below half the threshold) this long", positive=True)
    haptic_floor: float = param(0.1, "s", "chosen: the fastest voluntary response to a felt torque "
                                "(long-latency reflexes take 50-100 ms)", positive=True)
    reaction_sigma: float = param(0.25, "-", "chosen: lognormal log-sd of the onset delay", positive=True)
    takeover_median: float = param(1.1, "s", "chosen: button press after a take-over request (3.3.1.4 gives no value)", positive=True)
    # steering
    two_point: TwoPointParams = field(default_factory=TwoPointParams)
    evasion_margin: float = param(0.8, "m", "chosen: clearance the driver aims for beyond obstacle and half its own width", nonnegative=True)
    evasion_return_distance: float = param(25.0, "m", "chosen: distance past the obstacle over which the driver returns to its lane", positive=True)
    max_setpoint_rate: float = param(math.radians(500.0), "rad/s", "REFERENCES.md s.2: peak steering rate about 500 deg/s", positive=True)
    max_arm_torque: float = param(35.0, "N m", "chosen: the largest torque the driver's setpoint may demand through its arm impedance, K_H |theta_H - theta_S|: part of the 40-60 N m two-handed maximal voluntary steering torque of seated adults, used when fighting the wheel; the setpoint cannot wind up without bound against a torque", positive=True)
    # arm
    co_contraction_gain: float = param(1.5, "-", "chosen: K_H and B_H multiply by up to this factor at full co-contraction, on top of the load-dependent fit through Table 3.1 (3.8 to 22 N m/rad), which already stiffens with the held load", positive=True)
    co_contraction_torque: float = param(3.0, "N m", "chosen: opposing torque that drives full co-contraction", positive=True)
    co_contraction_time: float = param(0.15, "s", "chosen: rise time constant of co-contraction", positive=True)
    relax_time: float = param(0.4, "s", "chosen: decay time constant of co-contraction", positive=True)
    load_time: float = param(0.5, "s", "chosen: time constant with which the arm's impedance adapts to a held load torque", positive=True)
    startle_gain: float = param(0.03, "s/(N m)", "chosen: co-contraction per unit rate of unfamiliar torque onset", nonnegative=True)
    yield_time: float = param(0.25, "s", "chosen: time constant with which a yielding driver's setpoint follows the wheel", positive=True)
    baseline_conviction: float = param(0.25, "-", "chosen: how firmly the driver holds its lane when it sees no reason to move", nonnegative=True)
    # monitoring and buttons
    decision_ttc: float = param(2.2, "s", "chosen: time to collision by which the driver expects the automation to have started avoiding", positive=True)
    hands_off_rate: float = param(0.02, "1/s", "chosen: rate of letting go of the wheel while the automation drives and trust is high", nonnegative=True)
    regrasp_time: float = param(0.4, "s", "chosen: time to put the hands back on the wheel", positive=True)
    # trust and vigilance
    trust_initial: float = param(0.6, "-", "chosen: prior trust in the automation (participants were told what the automation detects, 2.2.4)", nonnegative=True)
    trust_gain: float = param(0.15, "-", "chosen: trust gained per automation evasion without the driver's help", nonnegative=True)
    trust_loss: float = param(0.3, "-", "chosen: trust lost per hit or automation non-response", nonnegative=True)
    vigilance_time: float = param(60.0, "s", "chosen: time of incident-free automation authority that halves vigilance", positive=True)
    vigilance_effect: float = param(0.6, "-", "chosen: reaction delay grows by this fraction at zero vigilance", nonnegative=True)
    complacency_effect: float = param(0.5, "-", "chosen: reaction delay grows by this fraction at full trust", nonnegative=True)
    expectancy_time: float = param(20.0, "s", "chosen: time constant of obstacle expectancy (obstacles every 4-5 s keep it high)", positive=True)
    instructed_expectancy: float = param(0.5, "-", "chosen: expectancy that never decays below this: participants were told that obstacles would appear (2.2.4, 3.2.6)", nonnegative=True)

    def __post_init__(self):
        validate(self)


def draw_participant(rng: np.random.Generator, base: DriverParams = DriverParams()) -> DriverParams:
    """Per-participant parameters: lognormal spreads around ``base`` (the random effects).

    Spreads (log-sd, chosen): reaction medians 0.15, take-over 0.3, decision TTC 0.15,
    co-contraction gain 0.2, initial trust +-0.15 (uniform), evasion margin 0.3.
    """
    def ln(x, s):
        return float(x * math.exp(rng.normal(0.0, s)))

    rt = math.exp(rng.normal(0.0, 0.15))  # one person is fast or slow in every situation
    return dataclasses.replace(
        base,
        reaction_expected=base.reaction_expected * rt,
        reaction_surprise=base.reaction_surprise * rt,
        takeover_median=ln(base.takeover_median, 0.3),
        decision_ttc=ln(base.decision_ttc, 0.15),
        co_contraction_gain=max(1.2, ln(base.co_contraction_gain, 0.2)),
        trust_initial=float(np.clip(base.trust_initial + rng.uniform(-0.15, 0.15), 0.05, 0.95)),
        evasion_margin=ln(base.evasion_margin, 0.3),
    )


@dataclass(frozen=True)
class SeenObstacle:
    """An obstacle as the driver sees it: identity, position in road coordinates, size."""

    key: int
    station: float
    lateral_offset: float
    half_width: float


@dataclass(frozen=True)
class DriverObservation:
    """Everything the driver perceives at one instant (SI units, wheel angles in rad)."""

    time: float
    x: float
    y: float
    heading: float
    speed: float
    station: float
    lateral_offset: float
    steering_angle: float
    steering_rate: float
    felt_torque: float                    # motor torque on the wheel (N m)
    yaw_rate: float = 0.0                 # how fast the view turns (rad/s)
    obstacles: Sequence[SeenObstacle] = ()
    take_over_request: bool = False
    beep: bool = False
    engaged_symbol: bool = False          # an "automation engaged" indicator is lit
    hit: bool = False                     # the driver felt/saw a collision since the last step


@dataclass(frozen=True)
class DriverAction:
    driver_setpoint: float
    driver_setpoint_rate: float
    arm_stiffness: float
    arm_damping: float
    button: bool


@dataclass
class _Pending:
    """An event the driver has perceived and will act on at ``due``."""

    kind: str
    due: float
    key: int = -1


@dataclass
class DriverState:
    """Mutable state of the synthetic driver (copyable; carried between trials for trust)."""

    two_point: TwoPointState = field(default_factory=TwoPointState)
    setpoint: float = 0.0
    co_contraction: float = 0.0
    hands_on: bool = True
    regrasp_due: float = -1.0
    trust: float = 0.5
    vigilance: float = 1.0
    expectancy: float = 0.0
    familiarity: float = 0.0
    believes_in_control: float = 1.0
    last_felt_torque: float = 0.0
    held_load: float = 0.0                          # sustained torque the arms hold (N m)
    effort: float = 0.0                             # torque the driver's own arms exert (N m)
    arm: tuple = (3.8, 0.56)                        # last arm stiffness and damping applied
    last_time: float | None = None
    seen: dict = field(default_factory=dict)        # key -> first time seen
    pending: list = field(default_factory=list)
    avoiding: dict = field(default_factory=dict)    # key -> (side, target offset, start station)
    monitored: set = field(default_factory=set)     # avoided obstacles left to the engaged automation
    handed_over: bool = False                       # the driver itself switched the automation on
    suspect_automation: set = field(default_factory=set)
    button_hold: float = -1.0
    reengage_key: int = -1
    last_tor_seen: bool = False
    authority_time: float = 0.0                     # incident-free time the automation has steered
    automation_experienced: bool = False            # has felt or seen an automation act
    torque_noticed: bool = False                    # a torque onset is being reacted to
    following: bool = False                         # going along with the torque the wheel carries
    torque_quiet_since: float | None = None         # when the wheel's torque last fell quiet


class SyntheticDriver:
    """The driver model. ``act(observation)`` once per driver period returns a :class:`DriverAction`.

    Parameters
    ----------
    params
        This participant's parameters.
    lane_offset
        Offset of the lane the driver is asked to keep, from the road centerline (m).
    centerline
        The road centerline (the driver sees the road ahead).
    vehicle_half_width, vehicle_half_length
        Half of its own vehicle's width and length (m): drivers know the size of what they drive.
    rng
        This driver's random stream (reaction delays, letting go).
    period
        Decision period (s).
    state
        Carried state (trust, expectancy) from earlier trials, or None for a fresh participant.
    """

    def __init__(self, params: DriverParams, *, lane_offset: float, centerline, vehicle_half_width: float,
                 road_half_width: float, rng: np.random.Generator, period: float = 0.01,
                 state: DriverState | None = None, vehicle_half_length: float = 2.4):
        self.p = params
        self.lane_offset = float(lane_offset)
        self.centerline = centerline
        self.half_width = float(vehicle_half_width)
        self.half_length = float(vehicle_half_length)
        self.road_half_width = float(road_half_width)
        self.rng = rng
        self.period = period
        self.state = state if state is not None else DriverState(trust=params.trust_initial,
                                                                  expectancy=params.instructed_expectancy)
        # a new trial: the hands are on the wheel, nothing is pending, the two-point law restarts
        s = self.state
        s.two_point, s.setpoint, s.co_contraction, s.hands_on = TwoPointState(), 0.0, 0.0, True
        s.seen, s.pending, s.avoiding, s.suspect_automation = {}, [], {}, set()
        s.monitored, s.handed_over = set(), False
        s.last_time, s.button_hold, s.reengage_key, s.last_tor_seen = None, -1.0, -1, False
        s.effort, s.arm = 0.0, (3.8, 0.56)
        s.torque_noticed, s.following, s.torque_quiet_since = False, False, None

    # -- perception helpers ---------------------------------------------------------------
    def _onset_delay(self) -> float:
        p, s = self.p, self.state
        median = p.reaction_expected + (p.reaction_surprise - p.reaction_expected) * (1.0 - s.expectancy)
        # complacency needs an automation to rely on: a driver who never felt or saw one act
        # (Manual Driving) does not wait for it
        reliance = s.trust if s.automation_experienced else 0.0
        median *= 1.0 + p.vigilance_effect * (1.0 - s.vigilance) + p.complacency_effect * reliance
        draw = median * math.exp(self.rng.normal(0.0, p.reaction_sigma))
        return max(p.reaction_floor, draw)

    @staticmethod
    def _time_to_reach(obs: DriverObservation, o: SeenObstacle) -> float:
        """Seconds until the vehicle reaches the obstacle's station at its present speed."""
        return (o.station - obs.station) / max(obs.speed, 0.1)

    def _predicted_offset_at(self, obs: DriverObservation, station: float) -> float:
        """Where the driver expects to be laterally when it reaches ``station`` if nothing changes:
        its course relative to the road extrapolated as an arc, from the heading and the turning
        it sees (yaw rate against the road's curvature)."""
        d = station - obs.station
        rel_heading = wrap_angle(obs.heading - float(self.centerline.heading(obs.station)))
        rel_curvature = obs.yaw_rate / max(obs.speed, 0.1) - float(self.centerline.curvature(obs.station))
        return obs.lateral_offset + d * math.tan(rel_heading) + 0.5 * rel_curvature * d * d

    def _choose_side(self, obs: DriverObservation, o: SeenObstacle) -> float:
        """+1 to pass on the left, -1 on the right: the side with road room, else the side the
        vehicle is already heading or being pushed to."""
        room_left = self.road_half_width - (o.lateral_offset + o.half_width)
        room_right = (o.lateral_offset - o.half_width) + self.road_half_width
        fits_left, fits_right = room_left >= 2 * self.half_width, room_right >= 2 * self.half_width
        if fits_left != fits_right:
            return 1.0 if fits_left else -1.0
        already = obs.lateral_offset - o.lateral_offset
        if abs(already) > 0.5:
            return math.copysign(1.0, already)
        drift = self._predicted_offset_at(obs, o.station) - o.lateral_offset
        if abs(drift) > 0.3:
            return math.copysign(1.0, drift)
        if abs(obs.felt_torque) > 0.5:
            return math.copysign(1.0, obs.felt_torque)
        return 1.0 if room_left >= room_right else -1.0

    def _passing_offset(self, o: SeenObstacle, side: float) -> float:
        """Lateral offset (m) at which the driver passes ``o`` on ``side`` (+1 left): clear of it by
        half its own width and its margin; an obstacle beside the lane needs no move towards it."""
        target = o.lateral_offset + side * (o.half_width + self.half_width + self.p.evasion_margin)
        return max(target, self.lane_offset) if side > 0 else min(target, self.lane_offset)

    def _intended_offset(self, station: float) -> float:
        """The driver's intended lateral offset at ``station``: its lane, bent around the obstacles
        it has decided to avoid (a smooth ramp to the passing offset before each, and back over
        ``evasion_return_distance`` after it; the largest bend wins where two overlap)."""
        best = 0.0
        for key, (side, target, start, o_station, reach, leave) in self.state.avoiding.items():
            if key in self.state.monitored:
                continue
            # full offset from ``reach`` (the vehicle's front at the obstacle's near edge) until
            # ``leave`` (its rear past the far edge)
            if station <= reach:
                w = (station - start) / max(reach - start, 1e-3)
            elif station <= leave:
                w = 1.0
            else:
                w = 1.0 - (station - leave) / self.p.evasion_return_distance
            w = min(max(w, 0.0), 1.0)
            bend = (0.5 - 0.5 * math.cos(math.pi * w)) * (target - self.lane_offset)
            if abs(bend) > abs(best):
                best = bend
        return self.lane_offset + best

    # -- the step ----------------------------------------------------------------------------
    def act(self, obs: DriverObservation) -> DriverAction:
        p, s = self.p, self.state
        dt = self.period if s.last_time is None else max(obs.time - s.last_time, 1e-6)
        s.last_time = obs.time
        automation_acting = abs(obs.felt_torque) > 0.3 or obs.engaged_symbol
        s.automation_experienced = s.automation_experienced or automation_acting

        # experience: expectancy of obstacles, familiarity with torque, vigilance, trust
        s.expectancy = p.instructed_expectancy + (s.expectancy - p.instructed_expectancy) * math.exp(-dt / p.expectancy_time)
        s.familiarity += (dt / 10.0) * ((1.0 if abs(obs.felt_torque) > 0.3 else 0.0) - s.familiarity)
        if automation_acting and not obs.hit:
            s.authority_time += dt
        s.vigilance = 0.5 ** (s.authority_time / p.vigilance_time)
        if obs.hit:
            s.trust = max(0.0, s.trust - p.trust_loss)
            s.authority_time = 0.0

        # perceive obstacles: a new one is an event to react to
        for o in obs.obstacles:
            if o.key not in s.seen:
                s.seen[o.key] = obs.time
                s.expectancy = 1.0 - (1.0 - s.expectancy) * 0.5
                s.pending.append(_Pending("obstacle", obs.time + self._onset_delay(), o.key))
        visible = {o.key: o for o in obs.obstacles}

        # a take-over request or a beep prompts the button
        if obs.take_over_request and not s.last_tor_seen:
            s.pending.append(_Pending("take_over", obs.time + max(p.reaction_floor, p.takeover_median
                                                                 * math.exp(self.rng.normal(0.0, 0.3)))))
        s.last_tor_seen = obs.take_over_request
        if obs.beep and obs.take_over_request:
            # a reminder shortens what is left of the wait to a fresh reaction
            for ev in s.pending:
                if ev.kind == "take_over":
                    ev.due = min(ev.due, obs.time + p.reaction_expected)

        # feel: the onset of a torque on the wheel is an event too, reacted to faster than a
        # sight; once it has faded the next onset is a new one
        if abs(obs.felt_torque) >= p.haptic_threshold:
            s.torque_quiet_since = None
            if not s.torque_noticed:
                s.torque_noticed = True
                delay = max(p.haptic_floor, p.haptic_reaction * math.exp(self.rng.normal(0.0, p.reaction_sigma)))
                s.pending.append(_Pending("torque", obs.time + delay))
        elif s.torque_noticed and abs(obs.felt_torque) < 0.5 * p.haptic_threshold:
            # the episode ends when the wheel has been quiet for a while, not when the wheel
            # momentarily catches up with the automation in the middle of its manoeuvre
            if s.torque_quiet_since is None:
                s.torque_quiet_since = obs.time
            elif obs.time - s.torque_quiet_since >= p.haptic_quiet_time:
                s.torque_noticed, s.following, s.torque_quiet_since = False, False, None
                s.pending = [e for e in s.pending if e.kind != "torque"]

        button = False
        # act on due events
        for ev in [e for e in s.pending if e.due <= obs.time]:
            s.pending.remove(ev)
            if ev.kind == "obstacle" and ev.key in visible:
                o = visible[ev.key]
                side = self._choose_side(obs, o)
                target = self._passing_offset(o, side)
                reach = o.station - o.half_width - self.half_length - p.evasion_margin
                leave = o.station + o.half_width + self.half_length
                s.avoiding[ev.key] = (side, target, obs.station, o.station, reach, leave)
                if obs.engaged_symbol and self._time_to_reach(obs, o) > p.decision_ttc:
                    # the indicator says the automation drives and there is time to see whether
                    # it responds: the driver watches, and takes over with the button if it does
                    # not; an obstacle already closer than that is acted on at once
                    s.monitored.add(ev.key)
            elif ev.kind == "take_over" and obs.take_over_request:
                button = True
            elif ev.kind == "torque" and s.torque_noticed:
                # the wheel is being steered: a driver who trusts the automation goes along with
                # it (relaxes and lets the wheel turn), one who does not holds its course
                # (one who has just handed the wheel over with its own button press expects
                # the automation to steer, and goes along)
                s.following = s.handed_over or bool(self.rng.random() < s.trust)
            elif ev.kind == "intervene":
                if obs.engaged_symbol:
                    button = True
                    s.reengage_key = ev.key
                s.hands_on = True
                s.monitored.discard(ev.key)
                s.handed_over = False  # taking the wheel back
                if ev.key in visible and ev.key in s.avoiding:
                    # taking over: the side is chosen again from where the vehicle is now
                    o = visible[ev.key]
                    side = self._choose_side(obs, o)
                    if side != s.avoiding[ev.key][0]:
                        s.avoiding[ev.key] = ((side, self._passing_offset(o, side), obs.station)
                                              + tuple(s.avoiding[ev.key][3:]))
        # monitoring: the automation is steering (symbol lit) but the vehicle is not moving clear
        for key, o in visible.items():
            if key in s.suspect_automation or not obs.engaged_symbol or key not in s.avoiding:
                continue
            ttc = self._time_to_reach(obs, o)
            clear = abs(self._predicted_offset_at(obs, o.station) - o.lateral_offset) > o.half_width + self.half_width
            if 0 < ttc < p.decision_ttc and not clear:
                s.suspect_automation.add(key)
                s.trust = max(0.0, s.trust - p.trust_loss)
                s.authority_time = 0.0
                s.pending.append(_Pending("intervene", obs.time + self._onset_delay() * 0.5, key))
        # re-engage the automation after passing the obstacle that made the driver intervene
        if s.reengage_key >= 0 and not obs.engaged_symbol and s.reengage_key not in visible \
                and abs(obs.lateral_offset - self.lane_offset) < 0.5:
            button, s.reengage_key, s.handed_over = True, -1, True
        if not obs.engaged_symbol:
            s.monitored.clear()  # nothing left to delegate to: the driver steers round itself
        # forget passed obstacles (success of an evasion the automation did alone raises trust)
        for key in list(s.avoiding):
            leave = s.avoiding[key][5]
            if obs.station > leave + p.evasion_return_distance:
                del s.avoiding[key]
                s.monitored.discard(key)
        for key in list(s.seen):
            if key not in visible and key not in s.avoiding and obs.station > 0:
                if automation_acting and not obs.hit and key not in s.suspect_automation:
                    s.trust = min(1.0, s.trust + p.trust_gain * (1.0 - s.believes_in_control * 0.5))
                del s.seen[key]
                s.suspect_automation.discard(key)

        # hands: may let go while the automation drives and trust is high
        if s.hands_on and obs.engaged_symbol and not s.avoiding and not visible:
            if self.rng.random() < p.hands_off_rate * s.trust * dt:
                s.hands_on = False
        if not s.hands_on and (s.avoiding or visible or not obs.engaged_symbol or obs.take_over_request):
            if s.regrasp_due < 0:
                s.regrasp_due = obs.time + p.regrasp_time
            if obs.time >= s.regrasp_due:
                s.hands_on, s.regrasp_due = True, -1.0

        # steering intention: two-point law on the intended path
        tp = p.two_point
        far = max(tp.far_distance_min, tp.far_time * obs.speed)
        stations = np.array([obs.station + tp.near_distance, obs.station + far])
        offsets = [self._intended_offset(float(st)) for st in stations]
        px, py = self.centerline.to_cartesian(stations, np.array(offsets))
        near = visual_angle(float(px[0]), float(py[0]), obs.x, obs.y, obs.heading)
        farang = visual_angle(float(px[1]), float(py[1]), obs.x, obs.y, obs.heading)
        intended, _ = two_point_step(s.two_point, near, farang, dt, tp)

        # conviction: firm when avoiding something it sees; when lane keeping, the baseline,
        # lowered while the dashboard says the automation is engaged (the driver has delegated)
        steering_round = [k for k in s.avoiding if k not in s.monitored]
        if steering_round:
            # firm while its course would not clear an obstacle it is avoiding; a course that
            # already clears it (the automation is taking the vehicle round) needs no fight
            ahead = [visible[k] for k in steering_round if k in visible and visible[k].station > obs.station]
            clear = bool(ahead) and all(
                abs(self._predicted_offset_at(obs, o.station) - o.lateral_offset)
                > o.half_width + self.half_width + 0.5 * p.evasion_margin for o in ahead)
            conviction = 1.0 if not clear else (0.0 if s.following else p.baseline_conviction)
        elif s.following:
            conviction = 0.0
        else:
            conviction = p.baseline_conviction * (0.3 if obs.engaged_symbol else 1.0)
        error = intended - obs.steering_angle
        push = min(abs(obs.felt_torque) / p.co_contraction_torque, 1.0)
        # yielding: a trusting driver with no reason of its own lets the wheel go where it is
        # pushed: it stops correcting its path and its setpoint follows the wheel
        yield_level = (1.0 if s.following else s.trust) * (1.0 - conviction) * push
        opposing = -obs.felt_torque * math.copysign(1.0, error) if abs(error) > math.radians(2.0) else 0.0
        opposing = max(opposing, 0.0)
        target = (1.0 - yield_level) * min(1.0, opposing / p.co_contraction_torque)
        # startle: a sudden onset of unfamiliar torque triggers a co-contraction reflex
        onset = abs(obs.felt_torque - s.last_felt_torque) / dt
        s.last_felt_torque = obs.felt_torque
        target = min(1.0, target + p.startle_gain * onset * (1.0 - s.familiarity))
        if s.following and not steering_round:
            target = 0.0  # going along with the wheel: the voluntary relaxation overrides
        tau = p.co_contraction_time if target > s.co_contraction else p.relax_time
        s.co_contraction += (target - s.co_contraction) * min(dt / tau, 1.0)

        correction = intended - s.setpoint                      # what the path-following law wants
        new_sp = s.setpoint + (1.0 - yield_level) * correction
        new_sp += yield_level * (obs.steering_angle - new_sp) * min(dt / p.yield_time, 1.0)
        k_now, _ = arm_impedance(s.held_load)
        lead = p.max_arm_torque / (k_now * (1.0 + s.co_contraction * (p.co_contraction_gain - 1.0)))
        wanted = new_sp
        new_sp = min(max(new_sp, obs.steering_angle - lead), obs.steering_angle + lead)
        # the hands move at most max_setpoint_rate; the steering law keeps its own target, so
        # a sudden large correction (the near-point jump of a new evasion path) is carried
        # out over the next steps instead of being clipped away. While the arm's torque bound
        # holds the hands back, the law keeps its target too (what the driver would steer once
        # the wheel gives way) but stops integrating the near-point angle into it (anti-windup):
        # re-basing it on the clipped value instead made a released driver steer back at once
        # (the law's rate terms then act from a setpoint that never reached its target)
        if wanted != new_sp and (wanted - new_sp) * near > 0.0:
            wanted -= tp.k_integral * near * dt
        s.two_point.setpoint = wanted
        rate = (new_sp - s.setpoint) / dt
        rate = min(max(rate, -p.max_setpoint_rate), p.max_setpoint_rate)
        s.setpoint = s.setpoint + rate * dt

        # belief of being in control: the wheel moves with the driver's effort
        s.believes_in_control += (dt / 2.0) * ((1.0 if abs(error) < math.radians(10) else 0.0) - s.believes_in_control)

        if not s.hands_on:
            s.arm, s.effort = (0.0, 0.0), 0.0
            return DriverAction(s.setpoint, 0.0, 0.0, 0.0, button)
        # Pick & Cole's load is a sustained offset torque: the arm adapts to the held load, not
        # to every vibration of the wheel
        s.held_load += (abs(obs.felt_torque) - s.held_load) * min(dt / p.load_time, 1.0)
        # the muscles that produce the driver's own torque stiffen the arm as a held load does
        # (the load in Pick & Cole is the torque the arms exert); the driver knows its effort
        own = s.arm[0] * (s.setpoint - obs.steering_angle) + s.arm[1] * (rate - obs.steering_rate)
        s.effort += (abs(own) - s.effort) * min(dt / p.co_contraction_time, 1.0)
        if s.following and not steering_round:
            # yielding by relaxing the grip (3.2.4): below the unloaded impedance
            k_h, b_h = arm_impedance(0.0)
            k_h, b_h = k_h * p.relaxed_grip, b_h * p.relaxed_grip
        else:
            k_h, b_h = arm_impedance(max(s.held_load, s.effort))
        gain = 1.0 + s.co_contraction * (p.co_contraction_gain - 1.0)
        s.arm = (k_h * gain, b_h * gain)
        return DriverAction(s.setpoint, rate, k_h * gain, b_h * gain, button)
