"""The world: where the obstacles are, who can see them, and whether the vehicle hit them.

Visibility is decided here, from the scenario's data, never by the agents: the human sees an
obstacle that exists (appeared), is not hidden from the human (a human fault) and lies ahead
within ``visibility_distance``; the automation sees one that is not hidden from it (a missed
obstacle, idle automation) within ``automation_range``.
Each agent receives only its own list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sharedsteer.road.obstacles import clearance, place_circle, place_ellipse
from sharedsteer.scenarios.scenario import ObstacleSpec
from sharedsteer.sim.component import Component


@dataclass(frozen=True)
class PlacedObstacle:
    """An obstacle of a run with its geometry on the road."""

    index: int
    spec: ObstacleSpec
    shape: object           # road.obstacles CircleObstacle or EllipseObstacle
    half_width: float       # half its extent across the road (m)
    half_length: float      # half its extent along the road (m)


def place(obstacles, centerline) -> tuple[PlacedObstacle, ...]:
    out = []
    for i, o in enumerate(obstacles):
        if o.radius > 0:
            shape = place_circle(centerline, o.station, o.lateral_offset, o.radius)
            hw = hl = o.radius
        else:
            shape = place_ellipse(centerline, o.station, o.lateral_offset, o.semi_axis_along, o.semi_axis_across)
            hw, hl = o.semi_axis_across, o.semi_axis_along
        out.append(PlacedObstacle(i, o, shape, hw, hl))
    return tuple(out)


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
        self.obstacles = place(obstacles, centerline)
        self.length, self.width = vehicle_length, vehicle_width
        self.visibility, self.automation_range = visibility_distance, automation_range
        # what update reads of each obstacle at 100 Hz, looked up once
        self._rows = tuple((o, o.index, o.spec.station, o.half_length, o.spec.appear_ttc,
                            o.spec.hidden_from_human, o.spec.hidden_from_automation) for o in self.obstacles)
        self.reset(None)

    def reset(self, rng):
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
            if not appeared[index]:
                # time to collision: the gap between the front bumper and the obstacle's near
                # edge over the speed (the CG's distance would leave ~0.2 s less than 3.2.6's 1 s)
                if -half_length <= ahead and ahead - half_length - 0.5 * length <= appear_ttc * speed:
                    appeared[index] = True
                    events.append(f"appear:{index}")
                else:
                    continue
            if -half_length - length <= ahead <= length + half_length + 5.0:
                c = float(clearance(o.shape, u["x"], u["y"], u["heading"], length, self.width))
                self.min_clearance[index] = min(self.min_clearance[index], c)
                if c <= 0.0 and index not in self.hit_set:
                    self.hit_set.add(index)
                    hit = 1
                    events.append(f"hit:{index}")
            if not hidden_from_human and -half_length <= ahead <= self.visibility:
                human.append(o)
            if not hidden_from_automation and -half_length <= ahead <= self.automation_range:
                auto.append(o)
        return {"human_obstacles": tuple(human), "automation_obstacles": tuple(auto), "hit": hit,
                "hits": len(self.hit_set), "event": ";".join(events)}
