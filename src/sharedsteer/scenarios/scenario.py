"""Scenarios as editable TOML files (see ``docs/scenarios.md``).

A scenario says where and how a run happens: the track, the vehicle and its constant speed, the
duration, the steering hardware, the obstacles (explicit, or drawn from a schedule with the
run's seed) and which agent each obstacle is hidden from. It says nothing about who drives:
the scheme and the agents are chosen separately, so one scenario serves every condition.

Example
-------
>>> s = load_scenario("ch2")
>>> s.track, s.speed, s.duration
('chapter2', 10.0, 90.0)
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sharedsteer.datafile import check_fields, read_text
from sharedsteer.errors import InputError, require_finite, require_in, require_known_keys, require_positive
from sharedsteer.models.rig_params import RIG

BUILTIN = {"ch2": "ch2.toml", "ch3": "ch3.toml"}


@dataclass(frozen=True)
class ObstacleSpec:
    """An obstacle placed along the road.

    Attributes
    ----------
    station : float
        Arc length of the obstacle center along the centerline (m).
    lateral_offset : float
        Offset of the center from the centerline, positive left (m).
    radius : float
        Circle radius (m); 0 for an ellipse.
    semi_axis_along, semi_axis_across : float
        Ellipse semi-axes along and across the road (m); 0 for a circle.
    hidden_from_human, hidden_from_automation : bool
        Fault flags: the obstacle is not shown to that agent.
    appear_ttc : float
        0: present from the start. > 0: it appears (enters the road and stops at this position)
        when the vehicle's time to collision - the gap from its front bumper to the obstacle's
        near edge over its speed - falls to ``appear_ttc`` (s) (3.2.6: 1 s; 1.5 s in
        automation-fault trials).
    kind : str
        What it is (``pedestrian``, ``deer``, ``vehicle``: 3.2.6; :mod:`sharedsteer.scenarios.obstacle_kinds`),
        for the log and the report; "" when unnamed. Its size is in the semi-axes.
    entry_start_offset : float or None
        None: it appears at its place. A float: it appears at this lateral offset (m, positive
        left) and moves straight across the road at ``entry_speed`` to ``lateral_offset``, where it
        stops when the time to collision reaches ``appear_ttc``; it is visible while it moves in
        (3.2.2: obstacles "entered the road from the right side of the driving lane").
    entry_speed : float
        Lateral speed of the entry (m/s); > 0 when ``entry_start_offset`` is given.
    visible_while_entering : bool
        True: the human sees it while it moves in (the issue's reading); False: only once it has
        stopped, at ``appear_ttc`` (3.2.6: "not visible to the drivers until one second
        time-to-collision"; docs/scenarios.md).
    """

    station: float
    lateral_offset: float = 0.0
    radius: float = 1.0
    semi_axis_along: float = 0.0
    semi_axis_across: float = 0.0
    hidden_from_human: bool = False
    hidden_from_automation: bool = False
    appear_ttc: float = 0.0
    kind: str = ""
    entry_start_offset: float | None = None
    entry_speed: float = 0.0
    visible_while_entering: bool = True

    def __post_init__(self):
        require_positive("obstacle station", self.station, "m", allow_zero=True)
        require_positive("appear_ttc", self.appear_ttc, "s", allow_zero=True)
        if self.radius <= 0 and (self.semi_axis_along <= 0 or self.semi_axis_across <= 0):
            raise InputError("an obstacle needs radius > 0 or both semi_axis_along and semi_axis_across > 0 (m)")
        if self.entry_start_offset is not None:
            require_finite("entry_start_offset", self.entry_start_offset)
            require_positive("entry_speed", self.entry_speed, "m/s")
            if self.appear_ttc <= 0.0:
                raise InputError("an obstacle that enters the road (entry_start_offset) needs appear_ttc > 0 s: "
                                 "the time to collision at which it stops; give appear_ttc")

    @property
    def entry_time(self) -> float:
        """Duration of the entry (s): the lateral distance over ``entry_speed``; 0 without one."""
        if self.entry_start_offset is None:
            return 0.0
        return abs(self.lateral_offset - self.entry_start_offset) / self.entry_speed


MAX_SCHEDULED_OBSTACLES = 10_000
"""Largest obstacle schedule: chosen, 1000 times the Chapter 2 run's ten obstacles (a schedule of
10 000 spans about 450 km of road at the 2.2.2 gaps)."""

MIN_PHYSICS_PERIOD = 1e-5

HIT_TESTS = ("footprint", "circumscribed_ellipse")
"""The Obstacle Hits definitions a scenario can name (:attr:`Scenario.hit_test`)."""
"""Shortest physics step (s): chosen, 100 times faster than the package's 1 kHz; a 90 s run then
takes about a minute instead of the half second at 1 kHz."""


@dataclass(frozen=True)
class ObstacleSchedule:
    """Obstacles drawn per run from the seed: ``count`` circles at random gaps on the centerline.

    Attributes
    ----------
    count : int
        Number of obstacles.
    first_station : float
        Station of the first obstacle (m).
    min_gap, max_gap : float
        Uniform range of the gaps between consecutive obstacles (m) (2.2.2: 40 to 50 m).
    radius : float
        Obstacle radius (m) (2.2.2: 2 m diameter).
    hidden_from_human, hidden_from_automation : int
        How many of them, chosen at random without overlap, are hidden from each agent
        (2.2.4: two of each in every run).
    """

    count: int = 10
    first_station: float = 60.0
    min_gap: float = 40.0
    max_gap: float = 50.0
    radius: float = 1.0
    hidden_from_human: int = 0
    hidden_from_automation: int = 0

    def __post_init__(self):
        if self.count > MAX_SCHEDULED_OBSTACLES:
            raise InputError(f"obstacle_schedule: count {self.count} is more than {MAX_SCHEDULED_OBSTACLES} obstacles; "
                             f"give fewer")
        for name in ("first_station", "min_gap", "max_gap"):
            require_positive(f"obstacle_schedule.{name}", getattr(self, name), "m", allow_zero=True)
        if self.count < 0 or self.hidden_from_human + self.hidden_from_automation > self.count:
            raise InputError("obstacle_schedule: need count >= hidden_from_human + hidden_from_automation >= 0")
        if not (0 < self.min_gap <= self.max_gap):
            raise InputError(f"obstacle_schedule: need 0 < min_gap <= max_gap, got {self.min_gap}, {self.max_gap}")
        require_positive("obstacle_schedule.radius", self.radius, "m")

    def draw(self, rng: np.random.Generator) -> tuple[ObstacleSpec, ...]:
        gaps = rng.uniform(self.min_gap, self.max_gap, size=max(self.count - 1, 0))
        stations = self.first_station + np.concatenate([[0.0], np.cumsum(gaps)])
        order = rng.permutation(self.count)
        human = set(order[: self.hidden_from_human].tolist())
        auto = set(order[self.hidden_from_human: self.hidden_from_human + self.hidden_from_automation].tolist())
        return tuple(ObstacleSpec(station=float(s), radius=self.radius, hidden_from_human=i in human,
                                  hidden_from_automation=i in auto) for i, s in enumerate(stations))


@dataclass(frozen=True)
class Scenario:
    """Where and how a run happens (units: m, s, m/s, rad).

    Attributes
    ----------
    name : str
    track : str
        ``chapter2``, ``chapter3``, the path of a track file, or an OpenDRIVE ``.xodr`` (one road;
        imported by :func:`sharedsteer.road.opendrive.read_xodr`).
    vehicle : str
        A vehicle parameter set name (``sharedsteer.models.vehicle_catalog``).
    speed : float
        Constant longitudinal speed (m/s).
    duration : float
        Longest run (s); a run also ends at the end of the track.
    start_station : float
        Where the run starts along the centerline (m).
    lane_offset : float
        Offset of the intended path from the centerline (m): 0 on the Chapter 2 track (driving on
        the dashed centerline), -2 in the right lane of the Chapter 3 road.
    visibility_distance : float
        Distance ahead within which the human can see an obstacle (m) (2.2.2: 40 m).
    motor_torque_limit : float
        Steering motor limit (N m); default the rig's, ``models.rig.RIG.torque_limit`` (2.2.2: 66 N m).
    physics_period, control_period, record_period : float
        Physics step inside the compiled plant, agent/plant exchange period and log period (s).
    obstacles : tuple of ObstacleSpec
    obstacle_schedule : ObstacleSchedule or None
    steering_input : str or None
        CSV with ``time`` and ``steering_angle`` (rad) to drive open loop instead of a driver.
    wheel_damping : float or None
        Viscous damping of the steering column (N m s/rad). None (default): the simulator rig's,
        the motor's back-EMF through the belt (``models.rig``, 0.54 N m s/rad), the same in
        both chapters; a number overrides it (for a different wheel).
    automation_range : float
        Distance ahead within which the automation perceives obstacles (m); chosen equal to the
        human's 40 m (2.2.2 gives the display range only).
    automation : str
        The automation system of this setting: ``nmpc`` (Chapter 2) or ``pure_pursuit``
        (Chapter 3). Which torque law and gains act is the scheme's business.
    automation_in_manual : bool
        Run the automation silently (no torque) under Manual control too, so that its setpoint
        is logged (3.3.2 reports the Manual drivers' lag behind the automation setpoint).
    adversarial_station : float or None
        Adversarial automation fault (3.2.6): the station (m) at which the automation starts an
        evasion into the oncoming lane with no obstacle in its lane.
    hit_test : str
        How the Obstacle Hits metric of a study trial is decided: ``footprint`` (default) when
        the vehicle's rectangle overlaps the obstacle; ``circumscribed_ellipse``, the Chapter 3
        definition (3.2.7, Fig. 3.6), when the reference point's trajectory crosses the ellipse
        that circumscribes the obstacle (:func:`sharedsteer.road.obstacles.circumscribed`,
        :func:`sharedsteer.scenarios.world.hit_boundaries`)
        expanded by half the vehicle's length and width. The world's own collision check (a car
        physically touching) is the footprint in both cases.
    """

    name: str = "custom"
    track: str = "chapter2"
    vehicle: str = "hmmwv"
    speed: float = 10.0
    duration: float = 90.0
    start_station: float = 0.0
    lane_offset: float = 0.0
    visibility_distance: float = 40.0
    motor_torque_limit: float = RIG.torque_limit
    physics_period: float = 0.001
    control_period: float = 0.01
    record_period: float = 0.01
    obstacles: tuple[ObstacleSpec, ...] = ()
    obstacle_schedule: ObstacleSchedule | None = None
    steering_input: str | None = None
    wheel_damping: float | None = None
    automation_range: float = 40.0
    automation: str = "nmpc"
    automation_in_manual: bool = False
    adversarial_station: float | None = None
    hit_test: str = "footprint"
    source: str = ""

    def __post_init__(self):
        if self.wheel_damping is not None:
            require_positive("wheel_damping", self.wheel_damping, "N m s/rad", allow_zero=True)
        for name, unit in (("speed", "m/s"), ("duration", "s"), ("visibility_distance", "m"), ("automation_range", "m"),
                           ("motor_torque_limit", "N m"), ("physics_period", "s"),
                           ("control_period", "s"), ("record_period", "s")):
            require_positive(name, getattr(self, name), unit)
        require_in("hit_test", self.hit_test, HIT_TESTS)
        if self.automation not in ("nmpc", "pure_pursuit"):
            raise InputError(f"automation must be 'nmpc' or 'pure_pursuit', got {self.automation!r}")
        if self.physics_period < MIN_PHYSICS_PERIOD:
            raise InputError(f"physics_period {self.physics_period} s is shorter than {MIN_PHYSICS_PERIOD} s: a "
                             f"{self.duration:g} s run would take {self.duration / self.physics_period:.3g} steps; "
                             f"use 0.001 s (1 kHz) or a few times faster")
        for name in ("start_station", "lane_offset"):
            require_finite(name, float(getattr(self, name)))
        ratio = self.control_period / self.physics_period
        if abs(ratio - round(ratio)) > 1e-9:
            raise InputError(f"control_period {self.control_period} s must be a whole multiple of "
                             f"physics_period {self.physics_period} s")

    def resolve_obstacles(self, rng: np.random.Generator) -> tuple[ObstacleSpec, ...]:
        """The obstacles of one run: the explicit ones plus a draw from the schedule."""
        drawn = self.obstacle_schedule.draw(rng) if self.obstacle_schedule else ()
        return tuple(sorted(self.obstacles + drawn, key=lambda o: o.station))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _build(cls, table: dict, where: str):
    require_known_keys(where, table, sorted(f.name for f in dataclasses.fields(cls)))
    try:
        return cls(**table)
    except TypeError as exc:
        raise InputError(f"{where}: {exc}") from None


def scenario_from_dict(data: dict, source: str = "") -> Scenario:
    """A :class:`Scenario` from parsed TOML; every key and value type is checked first."""
    check_fields(Scenario, data, source or "scenario")
    data = dict(data)
    obstacles = tuple(_build(ObstacleSpec, o, f"{source} [[obstacles]] #{i + 1}")
                      for i, o in enumerate(data.pop("obstacles", [])))
    sched = data.pop("obstacle_schedule", None)
    schedule = _build(ObstacleSchedule, sched, f"{source} [obstacle_schedule]") if sched else None
    data.setdefault("source", source)
    s = _build(Scenario, data, source or "scenario")
    return dataclasses.replace(s, obstacles=obstacles, obstacle_schedule=schedule)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario (``ch2``, ``ch3``) or a TOML file."""
    key = str(name_or_path)
    if key in BUILTIN:
        text = resources.files("sharedsteer.data.scenarios").joinpath(BUILTIN[key]).read_text()
        source = f"builtin:{key}"
    else:
        p = Path(key)
        if not p.exists():
            raise InputError(f"scenario {key!r} is neither a built-in ({', '.join(BUILTIN)}) nor an existing file")
        text, source = read_text(p, "scenario file"), str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source} is not valid TOML: {str(exc).splitlines()[0]}") from None
    return scenario_from_dict(data, source)
