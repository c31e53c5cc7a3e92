"""The world: where the obstacles are, who can see them, and whether the vehicle hit them.

Visibility is decided here, from the scenario's data, never by the agents: the human sees an
obstacle that exists (appeared), is not hidden from the human (a human fault) and lies ahead
within ``visibility_distance``; the automation sees one that is not hidden from it (a missed
obstacle, idle automation) within ``automation_range``.
Each agent receives only its own list. An obstacle that enters the road (Chapter 3) is visible
while it moves in; each agent sees where it is now and how fast it moves across.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sharedsteer.road.obstacles import circumscribed, clearance, place_circle, place_ellipse
from sharedsteer.scenarios.scenario import ObstacleSpec, Scenario
from sharedsteer.sim.component import Component


@dataclass(frozen=True)
class PlacedObstacle:
    """An obstacle of a run with its geometry on the road."""

    index: int
    spec: ObstacleSpec
    shape: object           # road.obstacles CircleObstacle or EllipseObstacle
    half_width: float       # half its extent across the road (m)
    half_length: float      # half its extent along the road (m)
    lateral_offset: float   # where it is now across the road, positive left (m)
    lateral_speed: float = 0.0  # how fast it moves across the road now, positive left (m/s)


def _shape(o, centerline, lateral_offset: float):
    if o.radius > 0:
        return place_circle(centerline, o.station, lateral_offset, o.radius)
    return place_ellipse(centerline, o.station, lateral_offset, o.semi_axis_along, o.semi_axis_across)


def place(obstacles, centerline) -> tuple[PlacedObstacle, ...]:
    """The obstacles where they stop (an entering one starts elsewhere: :func:`entering`)."""
    out = []
    for i, o in enumerate(obstacles):
        hw, hl = (o.radius, o.radius) if o.radius > 0 else (o.semi_axis_across, o.semi_axis_along)
        out.append(PlacedObstacle(i, o, _shape(o, centerline, o.lateral_offset), hw, hl, o.lateral_offset))
    return tuple(out)


def entry_offset(spec, time_to_stop: float) -> tuple[float, float]:
    """Lateral offset (m) and lateral speed (m/s) of an entering obstacle ``time_to_stop`` (s)
    before it stops: it moves straight across at ``entry_speed`` and stands still from 0 on.

    >>> from sharedsteer.scenarios.scenario import ObstacleSpec
    >>> o = ObstacleSpec(station=50.0, lateral_offset=-2.0, radius=0.5, appear_ttc=1.0,
    ...                  entry_start_offset=-4.5, entry_speed=2.0)
    >>> entry_offset(o, 0.5), entry_offset(o, 0.0)
    ((-3.0, 2.0), (-2.0, 0.0))
    """
    if spec.entry_start_offset is None or time_to_stop <= 0.0:
        return spec.lateral_offset, 0.0
    direction = 1.0 if spec.lateral_offset >= spec.entry_start_offset else -1.0
    remaining = min(spec.entry_speed * time_to_stop, abs(spec.lateral_offset - spec.entry_start_offset))
    return spec.lateral_offset - direction * remaining, direction * spec.entry_speed


def hit_boundaries(scenario: Scenario, shapes) -> tuple[list, str]:
    """The boundaries and the expansion the Obstacle Hits metric uses (``scenario.hit_test``).

    A function of the world, not a method of :class:`~sharedsteer.scenarios.scenario.Scenario`:
    the scenario stays data and imports no road geometry (nor, through it, numba).

    Parameters
    ----------
    scenario : Scenario
        The run's scenario; its ``hit_test`` is read (``footprint`` or ``circumscribed_ellipse``,
        3.2.7 and Fig. 3.6).
    shapes : sequence of CircleObstacle or EllipseObstacle
        The placed obstacles.

    Returns
    -------
    tuple
        ``(boundaries, expansion)`` for :func:`sharedsteer.analysis.metrics.obstacle_metrics`:
        the shapes and ``"footprint"``, or their circumscribed ellipses and ``"semi_axes"``.

    Examples
    --------
    >>> from sharedsteer.road.obstacles import EllipseObstacle
    >>> (e,), how = hit_boundaries(Scenario(hit_test="circumscribed_ellipse"), [EllipseObstacle(0.0, 0.0, 0.25, 0.15)])
    >>> round(e.semi_axis_along, 4), how
    (0.3536, 'semi_axes')
    >>> hit_boundaries(Scenario(), [])
    ([], 'footprint')
    """
    if scenario.hit_test == "circumscribed_ellipse":
        return [circumscribed(s) for s in shapes], "semi_axes"
    return list(shapes), "footprint"


class World(Component):
    """Obstacles, per-agent visibility and hit detection, at the control rate.

    Outputs
    -------
    human_obstacles, automation_obstacles : tuple of PlacedObstacle
        What each agent perceives now.
    hit : 0/1
        1 on the sample at which the footprint first touches a (physical) obstacle.
    hits : int
        Obstacles hit so far.
    event : str
        ``hit:<index>`` / ``appear:<index>`` on the sample where it happens.
    """

    inputs = ("x", "y", "heading", "station", "speed")
    outputs = ("human_obstacles", "automation_obstacles", "hit", "hits", "event")

    def __init__(self, obstacles, centerline, *, vehicle_length: float, vehicle_width: float,
                 visibility_distance: float, automation_range: float, period: float = 0.01, name: str = "world"):
        self.name, self.period = name, period
        self.centerline = centerline
        self.obstacles = place(obstacles, centerline)
        self.length, self.width = vehicle_length, vehicle_width
        self.visibility, self.automation_range = visibility_distance, automation_range
        # what update reads of each obstacle at 100 Hz, looked up once
        self._rows = tuple((o, o.index, o.spec.station, o.half_length, o.spec.appear_ttc,
                            o.spec.hidden_from_human, o.spec.hidden_from_automation) for o in self.obstacles)
        self.reset(None)

    def reset(self, rng):
        self.now = {o.index: o for o in self.obstacles}  # where each obstacle is now
        self.appeared = {o.index: o.spec.appear_ttc == 0.0 for o in self.obstacles}
        self.hit_set: set[int] = set()
        self.min_clearance = {o.index: math.inf for o in self.obstacles}

    def initial_outputs(self):
        return {"human_obstacles": (), "automation_obstacles": (), "hit": 0, "hits": 0, "event": ""}

    def update(self, time, u):
        s, speed = u["station"], max(u["speed"], 0.1)
        human, auto, events, hit = [], [], [], 0
        length, appeared = self.length, self.appeared
        for o, index, station, half_length, appear_ttc, hidden_from_human, hidden_from_automation in self._rows:
            ahead = station - s
            # time to collision: the gap between the front bumper and the obstacle's near edge
            # over the speed (the CG's distance would leave ~0.2 s less than 3.2.6's 1 s)
            ttc = (ahead - half_length - 0.5 * length) / speed
            if not appeared[index]:
                # an entering obstacle appears its entry time before it stops at appear_ttc
                if -half_length <= ahead and ttc <= appear_ttc + o.spec.entry_time:
                    appeared[index] = True
                    events.append(f"appear:{index}")
                else:
                    continue
            now = self.now[index]
            if o.spec.entry_start_offset is not None and (now is o or now.lateral_speed != 0.0):
                # still moving in (or not placed on its way yet): where it is at this ttc
                offset, lateral_speed = entry_offset(o.spec, ttc - appear_ttc)
                now = self.now[index] = PlacedObstacle(index, o.spec, _shape(o.spec, self.centerline, offset),
                                                       o.half_width, o.half_length, offset, lateral_speed)
            o = now
            if -half_length - length <= ahead <= length + half_length + 5.0:
                c = float(clearance(o.shape, u["x"], u["y"], u["heading"], length, self.width))
                self.min_clearance[index] = min(self.min_clearance[index], c)
                if c <= 0.0 and index not in self.hit_set:
                    self.hit_set.add(index)
                    hit = 1
                    events.append(f"hit:{index}")
            if not hidden_from_human and -half_length <= ahead <= self.visibility \
                    and (o.lateral_speed == 0.0 or o.spec.visible_while_entering):
                human.append(o)
            if not hidden_from_automation and -half_length <= ahead <= self.automation_range:
                auto.append(o)
        return {"human_obstacles": tuple(human), "automation_obstacles": tuple(auto), "hit": hit,
                "hits": len(self.hit_set), "event": ";".join(events)}
