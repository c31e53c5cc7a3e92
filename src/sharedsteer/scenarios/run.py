"""Assembling one run: scenario + scheme + agents -> a diagram the engine runs.

This is the one visible place where the components of a run are composed (STYLE.md habit 3):
the plant (wheel + road wheels + vehicle), the road observer (station and lateral offset), the
driver or an open-loop steering input, the automation where the scheme has one, and the
recorder. Every component and every connection is listed in :func:`build_run`; the helpers
beside it build one component each from the scenario. A run returns a
:class:`~sharedsteer.scenarios.result.RunResult`.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sharedsteer import __version__
from sharedsteer.automation.active_safety import ActiveSafetySupervisor
from sharedsteer.automation.faults import AutomationFaults
from sharedsteer.automation.nmpc import NMPCPlanner
from sharedsteer.automation.ocp import scheme_settings
from sharedsteer.automation.pure_pursuit import EvasionController, PurePursuitParams
from sharedsteer.automation.vehicle_model import ocp_model
from sharedsteer.datafile import read_csv
from sharedsteer.driver.synthetic import DriverParams, SyntheticDriver
from sharedsteer.errors import InputError
from sharedsteer.driver.two_point import TwoPointParams, TwoPointState, two_point_step, visual_angle
from sharedsteer.models.steering import TABLE_3_1, rig_steering_params
from sharedsteer.models.vehicle_dynamics import understeer_gradient
from sharedsteer.models.vehicle_catalog import get_vehicle
from sharedsteer.params import values
from sharedsteer.road.tracks import chapter2_track, chapter3_road, load_track
from sharedsteer.scenarios.components import (AdaptiveImpedance, DriverComponent, NmpcAutomationComponent,
                                              PurePursuitAutomation, SchemeComponent)
from sharedsteer.scenarios.result import RunResult, run_result
from sharedsteer.scenarios.scenario import Scenario, load_scenario
from sharedsteer.scenarios.world import World
from sharedsteer.schemes import SCHEME_IDS, make_scheme
from sharedsteer.sim import Component, DiagramBuilder, Simulator
from sharedsteer.sim.blocks import TimeTable, UnitDelay
from sharedsteer.sim.engine import SimulationResult
from sharedsteer.sim.plant import PlantConfig, VehiclePlant
from sharedsteer.sim.recorder import Recorder, documented_channels


# Arm impedance that makes the wheel follow an open-loop steering input closely (a position
# source): chosen so that w = sqrt(K/J) ~ 84 rad/s stays well inside the 1 kHz step's stability.
OPEN_LOOP_ARM_STIFFNESS = 1000.0  # N m/rad
OPEN_LOOP_ARM_DAMPING = 10.0      # N m s/rad
VIRTUAL_SOLVE_TIMEOUT = 60.0      # s of wall time an NMPC replan may take in a virtual run


def road_of(scenario: Scenario):
    """The road of a scenario's ``track`` field."""
    if scenario.track == "chapter2":
        return chapter2_track()
    if scenario.track == "chapter3":
        return chapter3_road()
    return load_track(scenario.track)


class RoadObserver(Component):
    """Station and lateral offset of the vehicle on the road; ends the run at the end of the road."""

    inputs = ("x", "y")
    outputs = ("station", "lateral_offset")

    def __init__(self, centerline, *, period: float = 0.01, end_margin: float = 5.0, name: str = "road"):
        self.name, self.period = name, period
        self.centerline = centerline
        self.end_station = centerline.length - end_margin
        self._hint = -1
        self._station = 0.0

    def reset(self, rng):
        self._hint, self._station = -1, 0.0

    def update(self, time, u):
        s, n, self._hint = self.centerline.to_frenet_scalar(u["x"], u["y"], self._hint)
        self._station = s
        return {"station": s, "lateral_offset": n}

    def done(self):
        if not self.centerline.closed and self._station >= self.end_station:
            return "end of the road reached"
        return None


class TwoPointDriver(Component):
    """A driver steering with the two-point law along its intended path, through its arm.

    It perceives its position on the road (station), the road ahead (near and far points of the
    path ``lane_offset`` from the centerline) and its own vehicle pose; it acts with a constant
    relaxed arm impedance here (the full synthetic driver with reactions, grip and trust lives in
    ``sharedsteer.driver`` and is issue-4 work).
    """

    inputs = ("x", "y", "heading", "station", "speed")
    outputs = ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping")

    def __init__(self, centerline, *, lane_offset: float = 0.0, params: TwoPointParams = TwoPointParams(),
                 arm_stiffness: float = TABLE_3_1["manual"].arm_stiffness,
                 arm_damping: float = TABLE_3_1["manual"].arm_damping, period: float = 0.01, name: str = "driver"):
        # arm impedance default: Table 3.1 Manual Driving (no load torque)
        self.name, self.period = name, period
        self.centerline, self.lane_offset, self.params = centerline, lane_offset, params
        self.arm = (float(arm_stiffness), float(arm_damping))
        self.state = TwoPointState()

    def reset(self, rng):
        self.state = TwoPointState()

    def initial_outputs(self):
        return {"driver_setpoint": 0.0, "driver_setpoint_rate": 0.0, "arm_stiffness": self.arm[0],
                "arm_damping": self.arm[1]}

    def update(self, time, u):
        p = self.params
        s = u["station"]
        far = max(p.far_distance_min, p.far_time * u["speed"])
        near_x, near_y = self.centerline.to_cartesian_point(s + p.near_distance, self.lane_offset)
        far_x, far_y = self.centerline.to_cartesian_point(s + far, self.lane_offset)
        near_angle = visual_angle(near_x, near_y, u["x"], u["y"], u["heading"])
        far_angle = visual_angle(far_x, far_y, u["x"], u["y"], u["heading"])
        sp, rate = two_point_step(self.state, near_angle, far_angle, self.period, p)
        return {"driver_setpoint": sp, "driver_setpoint_rate": rate, "arm_stiffness": self.arm[0],
                "arm_damping": self.arm[1]}

    def get_state(self):
        return dataclasses.replace(self.state)

    def set_state(self, s):
        self.state = dataclasses.replace(s)

    def describe(self):
        return {"kind": "TwoPointDriver", "params": values(self.params), "arm_stiffness": self.arm[0],
                "arm_damping": self.arm[1], "lane_offset": self.lane_offset}


RECORDED = ("x", "y", "heading", "speed", "lateral_speed", "yaw_rate", "road_wheel_angle", "steering_angle",
            "steering_rate", "automation_torque", "driver_torque", "centering_torque", "station",
            "lateral_offset")
SCHEME_CHANNELS = ("scheme_state", "automation_engaged", "automation_stiffness", "take_over_request", "hmi_message", "event")
AUTOMATION_CHANNELS = ("automation_setpoint", "planner_status", "planner_solve_time")
DRIVER_CHANNELS = ("driver_setpoint", "arm_stiffness", "arm_damping", "button")


@dataclass
class Run:
    """An assembled run: the simulator, its recorder and the metadata written to the log.

    :meth:`run` runs it and returns a :class:`~sharedsteer.scenarios.result.RunResult`: read
    hits, clearances, the driver's carried state and the planner's statistics there.
    ``components`` (the diagram's, by name) is for code that composed components into the run
    through ``extend`` (the real-time runner); ``planner`` is the NMPC planner the run uses, to
    reuse in a later run (building one costs seconds).
    """

    simulator: Simulator
    recorder: Recorder | None
    metadata: dict[str, Any]
    scenario: Scenario
    duration: float
    obstacles: tuple = ()
    components: dict = dataclasses.field(default_factory=dict)
    centerline: Any = None
    planner: Any = None
    # where the result is read (hits, clearances; the driver's state): RunResult, not here
    _world_component: World | None = dataclasses.field(default=None, repr=False)
    _driver_component: Component | None = dataclasses.field(default=None, repr=False)

    def run(self) -> RunResult:
        """Run to the end (the road's end or ``duration``).

        Returns
        -------
        RunResult
        """
        return self.result(self.simulator.run(self.duration))

    def result(self, simulation: SimulationResult) -> RunResult:
        """The :class:`~sharedsteer.scenarios.result.RunResult` of this run's finished simulation
        (also of another simulator of the same diagram, the real-time runner's).

        Parameters
        ----------
        simulation : SimulationResult
            What the simulator's ``run`` returned.

        Returns
        -------
        RunResult
        """
        synthetic = getattr(self._driver_component, "driver", None)
        return run_result(simulation, world=self._world_component, driver_state=getattr(synthetic, "state", None),
                          planner=self.planner, log=None if self.recorder is None else self.recorder.path)


def _read_steering_input(path: str):
    df = read_csv(path, ["time", "steering_angle"])
    return df["time"].to_numpy(), df["steering_angle"].to_numpy()


class _Events(Component):
    """Joins the event strings of several components into the log's one ``event`` channel."""

    def __init__(self, names, period):
        self.name, self.period = "events", period
        self.inputs = tuple(names)
        self.input_defaults = {n: "" for n in names}
        self.outputs = ("event",)

    def update(self, time, u):
        return {"event": ";".join(v for v in u.values() if v)}


def automation_kind(scheme: str, scenario: Scenario) -> str | None:
    """Which automation system runs in a run of ``scheme`` in ``scenario``, if any.

    The scenario's system (``Scenario.automation``), except under Manual control, where the
    automation runs (silently, its setpoint logged for 3.3.2) only if
    ``Scenario.automation_in_manual`` asks for it. The virtual run (:func:`build_run`) and the
    real-time run and session (``hil``) decide with this one rule.

    Parameters
    ----------
    scheme : str
        Control-sharing scheme identifier (:data:`sharedsteer.schemes.SCHEME_IDS`).
    scenario : Scenario
        The scenario of the run.

    Returns
    -------
    str or None
        ``"nmpc"`` or ``"pure_pursuit"``; None when no automation runs.

    Examples
    --------
    >>> from sharedsteer.scenarios.scenario import Scenario
    >>> automation_kind("hsc", Scenario()), automation_kind("manual", Scenario())
    ('nmpc', None)
    >>> automation_kind("manual", Scenario(automation="pure_pursuit", automation_in_manual=True))
    'pure_pursuit'
    """
    if scheme == "manual" and not scenario.automation_in_manual:
        return None
    return scenario.automation


@dataclass(frozen=True)
class _Setting:
    """What the components of a run are built from: the scenario resolved for one seed."""

    scenario: Scenario
    scheme: str
    road: Any
    vehicle: Any
    steering: Any
    obstacles: tuple
    pose: tuple[float, float, float]

    @property
    def centerline(self):
        return self.road.centerline

    @property
    def period(self) -> float:
        return self.scenario.control_period


def _check_arguments(seed, duration, driver: str, scheme: str) -> None:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if driver not in ("synthetic", "two_point", "none"):
        raise InputError(f"unknown driver {driver!r}; choose one of: synthetic, two_point, none")
    if scheme not in SCHEME_IDS:
        raise InputError(f"unknown scheme {scheme!r}; available: {', '.join(SCHEME_IDS)}")


def _setting(scenario: Scenario, scheme: str, seed: int) -> _Setting:
    """Road, vehicle, steering, the obstacles drawn with ``seed`` and the start pose."""
    road = road_of(scenario)
    cl = road.centerline
    vehicle = get_vehicle(scenario.vehicle)
    overrides = {} if scenario.wheel_damping is None else {"wheel_damping": scenario.wheel_damping}
    steering = rig_steering_params(vehicle.steering_ratio, motor_torque_limit=scenario.motor_torque_limit,
                                   **overrides)
    obstacles = scenario.resolve_obstacles(np.random.default_rng(np.random.SeedSequence([seed, 0])))
    s0 = scenario.start_station
    if not cl.closed and not 0.0 <= s0 < cl.length:
        raise InputError(f"{scenario.source or 'scenario'}: start_station {s0:g} m is off the road, whose "
                         f"centerline runs from 0 to {cl.length:g} m; start within it")
    x0, y0 = cl.to_cartesian(s0, scenario.lane_offset)
    return _Setting(scenario, scheme, road, vehicle, steering, tuple(obstacles),
                    (float(x0), float(y0), float(cl.heading(s0))))


# -- one component each, from the setting ----------------------------------------------------------

def _plant(s: _Setting, plant_factory) -> Component:
    """The wheel, road wheels and vehicle: simulated, or the ``plant_factory``'s (a device wheel)."""
    config = PlantConfig(speed=s.scenario.speed, physics_period=s.scenario.physics_period)
    if plant_factory is None:
        return VehiclePlant(s.vehicle.body, s.steering, config, initial_pose=s.pose, period=s.period)
    return plant_factory(vehicle=s.vehicle, steering=s.steering, config=config, initial_pose=s.pose, period=s.period)


def _world(s: _Setting) -> World:
    """The obstacles, each agent's view of them and hit detection."""
    sc = s.scenario
    return World(s.obstacles, s.centerline, vehicle_length=s.vehicle.length, vehicle_width=s.vehicle.width,
                 visibility_distance=sc.visibility_distance, automation_range=sc.automation_range, period=s.period)


def _scheme(s: _Setting, automation_stiffness: float | None) -> SchemeComponent:
    """The scheme's state machine, built with the run's K_A, and the dashboard."""
    sch = make_scheme(s.scheme, automation_stiffness=automation_stiffness)
    return SchemeComponent(sch, lane_offset=s.scenario.lane_offset,
                           lane_departure_threshold=0.6 if sch.take_over_state else None, period=s.period)


def _nmpc_automation(s: _Setting, planner, clock: str) -> NmpcAutomationComponent:
    """The Chapter 2 automation: the NMPC (``planner``, or a new one) and the active-safety check."""
    model = ocp_model(s.scenario.vehicle, s.scenario.speed)
    if planner is None:
        # every scheme predicts the delivery state with the active plan, also when a driver
        # shares the wheel: holding the measured (oscillating) wheel rate over t_s instead
        # made the shared closed loop diverge (docs/automation.md)
        # on the virtual clock a slow solve costs no simulated time: no wall-clock timeout, so
        # the same seed gives the same run however loaded the machine is
        timing = {} if clock == "wall" else {"timeout": VIRTUAL_SOLVE_TIMEOUT}
        planner = NMPCPlanner(s.centerline, model, scheme_settings(s.scheme, **timing),
                              steering_ratio=s.vehicle.steering_ratio)
    return NmpcAutomationComponent(planner, ActiveSafetySupervisor(s.centerline, model),
                                   steering_ratio=s.vehicle.steering_ratio, intervene=(s.scheme == "active_safety"),
                                   period=s.period)


def _pure_pursuit_automation(s: _Setting) -> PurePursuitAutomation:
    """The Chapter 3 automation: the pure-pursuit evasion with the scenario's fault setting."""
    faults = AutomationFaults(adversarial_station=s.scenario.adversarial_station)
    controller = EvasionController(s.road, PurePursuitParams.for_vehicle(s.scenario.vehicle), faults=faults)
    return PurePursuitAutomation(controller, period=s.period)


def _steering_input(s: _Setting, path: str) -> TimeTable:
    """An open-loop steering input: the file's angle through a stiff arm (a position source)."""
    t, angle = _read_steering_input(path)
    rate = np.gradient(angle, t) if len(t) > 1 else np.zeros_like(angle)
    arm = {"arm_stiffness": np.full_like(angle, OPEN_LOOP_ARM_STIFFNESS, dtype=float),
           "arm_damping": np.full_like(angle, OPEN_LOOP_ARM_DAMPING, dtype=float)}
    return TimeTable("steering_input", t, {"driver_setpoint": angle, "driver_setpoint_rate": rate, **arm},
                     period=s.period)


def _two_point_driver(s: _Setting) -> TwoPointDriver:
    """The plain two-point path follower."""
    return TwoPointDriver(s.centerline, lane_offset=s.scenario.lane_offset, period=s.period)


def _synthetic_driver(s: _Setting, params, state) -> DriverComponent:
    """The synthetic driver with ``params``, starting from a copy of ``state`` at every reset."""
    lo, hi = s.road.edge_offsets
    vehicle, steering = s.vehicle, s.steering

    def make_driver(rng):
        return SyntheticDriver(params, lane_offset=s.scenario.lane_offset, centerline=s.centerline,
                               vehicle_half_width=0.5 * vehicle.width, vehicle_half_length=0.5 * vehicle.length,
                               road_half_width=max(abs(lo), abs(hi)), drivable_edges=s.road.outer_edge_offsets,
                               rng=rng, period=s.period,
                               state=copy.deepcopy(state),
                               wheel_feel=(steering.centering_stiffness, steering.wheel_damping,
                                           steering.wheel_friction, steering.inertia),
                               steering_response=(vehicle.steering_ratio, vehicle.bicycle.wheelbase,
                                                  understeer_gradient(vehicle.bicycle)))

    return DriverComponent(make_driver, period=s.period)


# -- what is logged ----------------------------------------------------------------------------------

def _channels(kind: str | None, driver: str, has_driver: bool, extra) -> list[str]:
    """The recorded channels: plant, road and scheme always; automation and driver where present."""
    channels = list(RECORDED) + list(SCHEME_CHANNELS)
    if kind:
        channels += ["automation_setpoint"] + (["planner_status", "planner_solve_time"] if kind == "nmpc" else [])
    if has_driver:
        channels += [c for c in DRIVER_CHANNELS if c != "button" or driver == "synthetic"]
    return channels + [c for c in extra if c not in channels]


def _channel_sources(open_loop: bool, extra) -> dict[str, str]:
    """Channel -> the component whose output of that name is recorded (default: the plant)."""
    return {"station": "road", "lateral_offset": "road", "event": "events",
            **{c: "scheme" for c in SCHEME_CHANNELS if c != "event"},
            **{c: "automation" for c in AUTOMATION_CHANNELS},
            **{c: "steering_input" if open_loop else "driver" for c in DRIVER_CHANNELS},
            **extra}


def _metadata(s: _Setting, *, seed: int, clock: str, label: str, agents: dict, channels: list[str]) -> dict:
    """The log's metadata (JSON-able): scenario, scheme, agents and their parameters, vehicle, channels."""
    sc, vehicle = s.scenario, s.vehicle
    metadata = {
        "package_version": __version__,
        "scenario": sc.to_dict(),
        "scheme": s.scheme,
        "scheme_label": label,
        "seed": int(seed),
        "clock": clock,
        "agents": agents,
        "vehicle": vehicle.describe() if hasattr(vehicle, "describe") else sc.vehicle,
        "vehicle_length": vehicle.length,
        "vehicle_width": vehicle.width,
        "steering": values(s.steering),
        "obstacles": [dataclasses.asdict(o) for o in s.obstacles],
        "physics_period": sc.physics_period,
        "record_period": sc.record_period,
        "channels": documented_channels(["time"] + channels),
    }
    return json.loads(json.dumps(metadata, default=str))


def build_run(scenario: Scenario | str, *, scheme: str = "manual", seed: int = 0, out: str | Path | None = None,
              duration: float | None = None, steering_input: str | None = None, driver: str = "synthetic",
              driver_params=None, driver_state=None, planner=None, automation_stiffness: float | None = None,
              plant_factory=None, extend=None, clock: str = "virtual", metadata_extra: dict | None = None,
              recorder_offset: float = 0.0) -> Run:
    """Compose the diagram of one run.

    Every component of the run and every connection is listed here, in the order the
    components are added (their execution order among equals); the helpers above build one
    component each from the scenario.

    Parameters
    ----------
    scenario
        A :class:`Scenario` or the name/path accepted by :func:`load_scenario`.
    scheme
        Control-sharing scheme identifier (:data:`sharedsteer.schemes.SCHEME_IDS`).
    seed
        Run seed (obstacle draw, agents' random streams).
    out
        Parquet log path; None records nothing.
    duration
        Override of the scenario's duration (s).
    steering_input
        CSV (``time``, ``steering_angle`` in rad) imposed on the wheel instead of a driver.
    driver
        ``synthetic`` (the full driver model), ``two_point`` (the plain path follower) or
        ``none`` (hands off the wheel). The Automatic scheme always runs without a driver.
    driver_params
        :class:`~sharedsteer.driver.synthetic.DriverParams` of this participant (default values
        when None).
    driver_state
        :class:`~sharedsteer.driver.synthetic.DriverState` carried from an earlier trial (it is
        copied, never changed).
    planner
        A prebuilt NMPC planner to reuse (building one costs seconds); None builds one.
    automation_stiffness
        Override of the proportional automation stiffness K_A (N m/rad) in every state where the
        automation acts (the sweep of Fig. 3.1); None keeps the scheme's Table 3.1 value.
    plant_factory
        Hook for another wheel (the real-time runner's device wheel, ``sharedsteer.hil.runtime``):
        ``plant_factory(vehicle=, steering=, config=, initial_pose=, period=)`` returns a component
        named ``plant`` with the inputs and outputs of :class:`VehiclePlant`; None builds the
        simulated wheel. A plant output ``button`` drives the scheme's button when no driver
        model does.
    extend
        Hook ``extend(builder) -> {channel: source component}`` called after the agents are
        added: it may add components and connections; the channels it returns are recorded.
    clock
        Clock kind written to the metadata (``virtual`` or ``wall``).
    metadata_extra
        More entries for the run's metadata and the log's (the real-time runner's device scale).
    recorder_offset
        Phase (s) of the recorder's ticks within its period (0: with the agents).

    Returns
    -------
    Run
        The assembled run; :meth:`Run.run` returns its
        :class:`~sharedsteer.scenarios.result.RunResult`.

    Raises
    ------
    InputError
        For a bad seed, duration, driver, scheme, K_A or start station.
    """
    _check_arguments(seed, duration, driver, scheme)
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    steering_input = steering_input or scenario.steering_input
    if scheme == "automatic":
        driver = "none"  # 2.2.4.2: the automation drove the course without any human intervention
    s = _setting(scenario, scheme, seed)
    period = s.period
    b = DiagramBuilder(base_tick=scenario.physics_period)

    plant = b.add(_plant(s, plant_factory))
    b.add(RoadObserver(s.centerline, period=period))
    b.connect("plant.x", "road.x")
    b.connect("plant.y", "road.y")
    world = b.add(_world(s))
    for port in ("x", "y", "heading", "speed"):
        b.connect(f"plant.{port}", f"world.{port}")
    b.connect("road.station", "world.station")

    sch = b.add(_scheme(s, automation_stiffness))
    b.connect("road.lateral_offset", "scheme.lateral_offset")
    for port in ("automation_stiffness", "automation_integral_gain", "decoupled"):
        b.connect(f"scheme.{port}", f"plant.{port}")

    kind = automation_kind(scheme, scenario)
    auto = None
    if kind == "nmpc":
        auto = b.add(_nmpc_automation(s, planner, clock))
        for port in ("x", "y", "heading", "lateral_speed", "yaw_rate", "road_wheel_angle", "steering_rate"):
            b.connect(f"plant.{port}", f"automation.{port}")
    elif kind == "pure_pursuit":
        auto = b.add(_pure_pursuit_automation(s))
        for port in ("x", "y", "heading"):
            b.connect(f"plant.{port}", f"automation.{port}")
    if auto is not None:
        b.connect("world.automation_obstacles", "automation.automation_obstacles")
        # whether the scheme gives the automation authority (the NMPC's bumpless engagement,
        # the pure pursuit's hand-back) reaches it one sample later: this breaks the loop
        # scheme -> automation -> scheme (request/done) that the builder would report
        b.add(UnitDelay("engaged_delay", ("automation_engaged",), period=period))
        b.connect("scheme.automation_engaged", "engaged_delay.automation_engaged")
        b.connect("engaged_delay.automation_engaged", "automation.engaged")
        for port in ("automation_setpoint", "automation_setpoint_rate", "road_wheel_command"):
            b.connect(f"automation.{port}", f"plant.{port}")
        b.connect("automation.automation_request", "scheme.automation_request")
        b.connect("automation.automation_done", "scheme.automation_done")
    if scheme == "adaptive_hsc":
        b.add(AdaptiveImpedance(period=period))
        b.connect("automation.confidence", "adaptive.confidence")
        b.connect("plant.driver_torque", "adaptive.driver_torque")
        b.connect("adaptive.gain_scale", "scheme.gain_scale")

    drv = None
    if steering_input:
        b.add(_steering_input(s, steering_input))
        for port in ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping"):
            b.connect(f"steering_input.{port}", f"plant.{port}")
        driver_desc = {"kind": "open_loop", "file": str(steering_input), "arm_stiffness": OPEN_LOOP_ARM_STIFFNESS,
                       "arm_damping": OPEN_LOOP_ARM_DAMPING}
    elif driver == "two_point":
        drv = b.add(_two_point_driver(s))
        for port in ("x", "y", "heading", "speed"):
            b.connect(f"plant.{port}", f"driver.{port}")
        b.connect("road.station", "driver.station")
        driver_desc = drv.describe()
    elif driver == "synthetic":
        params = driver_params if driver_params is not None else DriverParams()
        drv = b.add(_synthetic_driver(s, params, driver_state))
        for port in ("x", "y", "heading", "speed", "steering_angle", "steering_rate", "driver_torque", "yaw_rate"):
            b.connect(f"plant.{port}", f"driver.{port}")
        if "steering_acceleration" in plant.outputs:  # the virtual plant's; a device wheel has none
            b.connect("plant.steering_acceleration", "driver.steering_acceleration")
        b.connect("road.station", "driver.station")
        b.connect("road.lateral_offset", "driver.lateral_offset")
        b.connect("world.human_obstacles", "driver.human_obstacles")
        b.connect("world.hit", "driver.hit")
        for port in ("take_over_request", "beep", "engaged_symbol"):
            b.connect(f"scheme.{port}", f"driver.{port}")
        b.connect("driver.button", "scheme.button")
        driver_desc = {"kind": "SyntheticDriver", "params": values(params)}
    else:
        driver_desc = {"kind": "none"}  # hands off: zero arm impedance (plant defaults)
    if drv is not None:
        for port in ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping"):
            b.connect(f"driver.{port}", f"plant.{port}")
    elif not steering_input and "button" in plant.outputs:
        b.connect("plant.button", "scheme.button")
    extra_channels = dict(extend(b) or {}) if extend is not None else {}

    event_sources = ["world", "scheme"] + (["automation"] if kind else [])
    b.add(_Events(event_sources, period))
    for n in event_sources:
        b.connect(f"{n}.event", f"events.{n}")

    channels = _channels(kind, driver, drv is not None, extra_channels)
    agents = {"driver": driver_desc, "automation": None if auto is None else auto.describe()}
    metadata = {**_metadata(s, seed=seed, clock=clock, label=sch.scheme.label, agents=agents, channels=channels),
                **(metadata_extra or {})}
    recorder = None
    if out is not None:
        recorder = b.add(Recorder(out, channels, metadata=metadata, period=scenario.record_period,
                                  offset=recorder_offset))
        sources = _channel_sources(bool(steering_input), extra_channels)
        for ch in channels:
            b.connect(f"{sources.get(ch, 'plant')}.{ch}", f"recorder.{ch}")
    sim = Simulator(b.build(), seed=seed)
    return Run(simulator=sim, recorder=recorder, metadata=metadata, scenario=scenario,
               duration=float(duration or scenario.duration), obstacles=world.obstacles,
               components=dict(sim.diagram.components), centerline=s.centerline,
               planner=getattr(auto, "planner", None), _world_component=world, _driver_component=drv)
