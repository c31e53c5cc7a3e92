"""Study protocols as data (spec 2.2.1, 2.2.4, 3.2.6) and their expansion into trials.

A study definition is a TOML file (format in ``docs/studies.md``; built-ins ``ch2`` and ``ch3``
in ``sharedsteer/data/studies``). :func:`expand` turns it into the list of :class:`Trial` that
the runner executes: who drives, which scheme, which obstacles, which automation behavior and
which seed. The expansion is a pure function of the definition, the number of participants and
the study seed, so every executor sees the same trials.

Example
-------
>>> from collections import Counter
>>> trials = expand(load_study("ch3"), seed=0)
>>> Counter(t.kind for t in trials)
Counter({'formal': 576, 'fault': 48})
>>> trials[0].run_id, trials[0].kind
('P01-T03', 'formal')
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sharedsteer.datafile import check_fields, read_text
from sharedsteer.errors import InputError, require_in, require_known_keys, require_positive, require_type
from sharedsteer.scenarios.scenario import ObstacleSchedule, ObstacleSpec, load_scenario
from sharedsteer.scenarios.obstacle_kinds import obstacle_kind

BUILTIN_STUDIES = {"ch2": "ch2.toml", "ch3": "ch3.toml"}

from sharedsteer.schemes.ids import SCHEME_IDS as SCHEMES  # noqa: E402  (one list of schemes)

SCHEMES_WITHOUT_AUTOMATION = ("manual",)
SCHEMES_WITHOUT_HUMAN = ("automatic",)

AUTOMATION_BEHAVIORS = ("intended", "idle", "adversarial", "manual")
"""Automation behavior of a Chapter 3 trial (spec 3.2.6, Fig. 3.5); ``manual`` for the Manual
Driving group, which has no automation. The same levels as ``analysis.metrics.AUTOMATION_BEHAVIORS``
(written out here: that module imports scipy, 3 s; tests/studies/test_protocol.py checks they agree)."""

TRIAL_KINDS = ("training", "formal", "fault")
DESIGNS = ("within", "between")
ORDERS = ("randomized", "fixed")
ASSIGNMENTS = ("balanced",)

# Independent random streams of one study seed (numpy SeedSequence entropy words). Every random
# choice of the protocol draws from its own stream keyed by what it is about, so one choice never
# shifts another and participant k's trials do not depend on how many participants there are.
_STREAM_PARTICIPANT = 1
_STREAM_ORDER = 2
_STREAM_TRIAL = 3
_STREAM_ASSIGNMENT = 4
_STREAM_PLACEMENT = 5
_STREAM_FAULT = 6


@dataclass(frozen=True)
class Condition:
    """A condition of the study: a scheme and how often each participant meets it.

    Attributes
    ----------
    scheme : str
        One of :data:`SCHEMES`.
    repetitions : int
        Runs per participant (within design) or per study (baseline); 1 for a between group.
    """

    scheme: str
    repetitions: int = 1

    def __post_init__(self):
        require_in("scheme", self.scheme, SCHEMES)
        if not isinstance(self.repetitions, int) or self.repetitions < 1:
            raise InputError(f"condition {self.scheme}: repetitions must be an integer >= 1, got {self.repetitions!r}")


@dataclass(frozen=True)
class ObstacleTemplate:
    """Shape, lane position and appearance rule of a Chapter 3 obstacle.

    Attributes
    ----------
    lateral_offset : float
        Where the obstacle stops, offset from the road centerline, positive left (m).
    radius : float
        Circle radius (m); 0 for an ellipse.
    semi_axis_along, semi_axis_across : float
        Ellipse semi-axes (m); 0 for a circle.
    trigger : dict
        Appearance rule passed to the trial function, e.g. ``{"rule": "time_to_collision",
        "time_to_collision": 1.0, "enter_from": "right"}`` (time in s).
    kinds : tuple of str
        Empty: every obstacle has the size above and appears at its place. Otherwise each
        obstacle is one of these kinds (:data:`sharedsteer.scenarios.obstacle_kinds.OBSTACLE_KINDS`),
        drawn with equal chances from the trial's seed, with that kind's size, and it enters the
        road across from ``entry_start_offset`` at that kind's speed.
    entry_start_offset : float or None
        The road edge the obstacles enter from (m, offset from the centerline, positive left): an
        obstacle starts just beyond it (its near side on the edge) and moves to ``lateral_offset``.
    visible_while_entering : bool
        Whether the driver sees an entering obstacle before it stops
        (:class:`~sharedsteer.scenarios.scenario.ObstacleSpec`).
    """

    lateral_offset: float = -2.0
    radius: float = 1.0
    semi_axis_along: float = 0.0
    semi_axis_across: float = 0.0
    trigger: dict = field(default_factory=dict)
    kinds: tuple = ()
    entry_start_offset: float | None = None
    visible_while_entering: bool = True

    def __post_init__(self):
        object.__setattr__(self, "kinds", tuple(self.kinds))
        for k in self.kinds:
            obstacle_kind(k)
        if self.kinds and self.entry_start_offset is None:
            raise InputError("an obstacle template with kinds needs entry_start_offset: the road edge (m) "
                             "they enter from, e.g. -4.0 for the right edge of the 8 m Chapter 3 road")
        if self.radius <= 0 and (self.semi_axis_along <= 0 or self.semi_axis_across <= 0):
            raise InputError("an obstacle template needs radius > 0 or both semi_axis_along and "
                             "semi_axis_across > 0 (m)")
        ttc = self.trigger.get("time_to_collision")
        if ttc is not None:
            require_positive("trigger.time_to_collision", ttc, "s")


@dataclass(frozen=True)
class Placement:
    """Random start and obstacle stations of a Chapter 3 trial (m, s).

    Attributes
    ----------
    start_station : (float, float)
        Uniform range of the start station (m).
    first_obstacle_distance : (float, float)
        Uniform range of the first obstacle's distance after the start (m).
    obstacle_gap : (float, float)
        Uniform range of the distance between consecutive obstacles (m).
    time_after_last_obstacle : float
        Driving time after the last obstacle before the trial ends (s).
    no_obstacle_duration : float
        Duration of a trial without an obstacle (s).
    """

    start_station: tuple[float, float] = (0.0, 5000.0)
    first_obstacle_distance: tuple[float, float] = (150.0, 300.0)
    obstacle_gap: tuple[float, float] = (250.0, 400.0)
    time_after_last_obstacle: float = 15.0
    no_obstacle_duration: float = 20.0

    def __post_init__(self):
        for name in ("start_station", "first_obstacle_distance", "obstacle_gap"):
            lo_hi = getattr(self, name)
            if len(lo_hi) != 2 or not (0 <= lo_hi[0] <= lo_hi[1]):
                raise InputError(f"placement.{name} must be [low, high] with 0 <= low <= high (m), got {list(lo_hi)}")
        require_positive("placement.time_after_last_obstacle", self.time_after_last_obstacle, "s")
        require_positive("placement.no_obstacle_duration", self.no_obstacle_duration, "s")


@dataclass(frozen=True)
class StudyDefinition:
    """A study protocol (spec 2.2.4, 3.2.6) as data.

    Attributes
    ----------
    name : str
    chapter : int
        2 or 3: selects the summary cells (fault types or automation behaviors).
    design : str
        ``within``: every participant drives every condition ``repetitions`` times (Chapter 2);
        ``between``: every participant is assigned one condition, the group (Chapter 3).
    participants : int
        Default number of participants.
    scenario : str
        Built-in scenario name or the path of a scenario TOML.
    conditions : tuple of Condition
        The conditions (within) or the groups (between).
    baseline : tuple of Condition
        Runs without a participant, once per study (Chapter 2 Automatic Control).
    order : str
        ``randomized`` (per participant, from its seed) or ``fixed`` (as listed).
    assignment : str
        Between design: ``balanced``, groups whose sizes differ by at most one.
    run_obstacle_schedule : dict or None
        Within design: fields merged over the scenario's obstacle schedule for every run.
    training_trials, training_obstacles : int
        Between design: training trials per participant and obstacles in each.
    include_training : bool
        Whether training trials are run by default.
    formal_obstacles : tuple of int
        Between design: obstacles in each formal trial (their order is randomized).
    fault_schemes : tuple of str
        Groups that get the automation-fault trial after the formal trials.
    fault_behaviors : tuple of str
        Automation faults, split into equal parts of each such group.
    placement : Placement or None
    obstacle : ObstacleTemplate or None
        The obstacle of training and formal trials.
    fault_obstacles : dict of str to ObstacleTemplate
        The obstacle of each automation fault.
    carry_state : bool
        Run each participant's trials as one session in order, carrying the participant's
        state (trust, expectancy) from trial to trial.
    description, source : str
    """

    name: str
    chapter: int
    design: str
    participants: int
    scenario: str
    conditions: tuple[Condition, ...]
    baseline: tuple[Condition, ...] = ()
    order: str = "randomized"
    assignment: str = "balanced"
    run_obstacle_schedule: dict | None = None
    training_trials: int = 0
    training_obstacles: int = 1
    include_training: bool = False
    formal_obstacles: tuple[int, ...] = ()
    fault_schemes: tuple[str, ...] = ()
    fault_behaviors: tuple[str, ...] = ()
    placement: Placement | None = None
    obstacle: ObstacleTemplate | None = None
    fault_obstacles: dict = field(default_factory=dict)
    carry_state: bool = False
    description: str = ""
    source: str = ""

    def __post_init__(self):
        where = f"study {self.name!r}"
        require_in(f"{where} chapter", self.chapter, (2, 3))
        require_in(f"{where} design", self.design, DESIGNS)
        require_in(f"{where} randomization.order", self.order, ORDERS)
        require_in(f"{where} randomization.assignment", self.assignment, ASSIGNMENTS)
        _require_count(f"{where} participants", self.participants, minimum=1)
        if not self.conditions:
            raise InputError(f"{where} has no [[conditions]]; give at least one")
        schemes = [c.scheme for c in self.conditions]
        if len(set(schemes)) != len(schemes):
            raise InputError(f"{where}: a scheme is listed twice in [[conditions]]: {schemes}")
        if self.design == "between":
            if not self.formal_obstacles:
                raise InputError(f"{where}: a between design needs [formal] obstacles_per_trial")
            if self.placement is None or self.obstacle is None:
                raise InputError(f"{where}: a between design needs [placement] and [obstacle] tables")
            for s in self.fault_schemes:
                if s not in schemes:
                    raise InputError(f"{where}: fault scheme {s!r} is not a condition; conditions: {', '.join(schemes)}")
            for b in self.fault_behaviors:
                require_in(f"{where} fault behavior", b, ("idle", "adversarial"))
                if b not in self.fault_obstacles:
                    raise InputError(f"{where}: fault behavior {b!r} has no [fault_obstacle.{b}] table")
            if self.fault_schemes and not self.fault_behaviors:
                raise InputError(f"{where}: [fault] lists schemes but no behaviors")
            if any(int(k) < 0 for k in self.formal_obstacles):
                raise InputError(f"{where}: obstacles_per_trial must be >= 0, got {list(self.formal_obstacles)}")

    def to_dict(self) -> dict[str, Any]:
        """The definition as JSON-compatible data (stored in the catalog)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))


@dataclass(frozen=True)
class Trial:
    """One run of a study: everything a trial function needs, JSON-serialisable.

    Attributes
    ----------
    study : str
    run_id : str
        Stable identifier ``P03-T07`` (participant 3, trial 7), ``AUTO-T01`` for a baseline
        run without a participant; sweeps use their own prefix. Trial numbers count training
        trials whether or not they are run, so including them later renumbers nothing.
    participant : str or None
        ``P03``; None for a run without a human.
    participant_index : int or None
        0-based participant number.
    participant_seed : int or None
        Seed of the synthetic participant (its drawn parameters), the same for all its trials.
    group : str or None
        Between design: the participant's scheme.
    trial_index : int
        1-based position in the participant's session (the order driven).
    kind : str
        ``training``, ``formal`` or ``fault``.
    scheme : str
    repetition : int
        Within design: the k-th run of this condition by this participant; else 1.
    scenario : str
        Built-in scenario name or path.
    scenario_overrides : dict
        Changes to the scenario: ``obstacle_schedule`` (full schedule, drawn by the trial with
        its seed), ``obstacles`` (explicit ObstacleSpec dicts), ``start_station`` (m),
        ``duration`` (s), and ``obstacle_trigger`` (appearance rule, not a Scenario field).
    automation_behavior : str or None
        Chapter 3: intended, idle, adversarial or manual; Chapter 2: None.
    seed : int
        The run seed (non-negative, < 2**32).
    parameter_overrides : dict
        Scheme or agent parameters changed by a sweep, e.g. ``{"automation_stiffness": 6.0}``.
    """

    study: str
    run_id: str
    participant: str | None
    participant_index: int | None
    participant_seed: int | None
    group: str | None
    trial_index: int
    kind: str
    scheme: str
    repetition: int
    scenario: str
    scenario_overrides: dict
    automation_behavior: str | None
    seed: int
    parameter_overrides: dict = field(default_factory=dict)

    def __post_init__(self):
        require_in("trial kind", self.kind, TRIAL_KINDS)
        if self.automation_behavior is not None:
            require_in("automation_behavior", self.automation_behavior, AUTOMATION_BEHAVIORS)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-serialisable dict passed to the trial function."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Trial":
        require_known_keys("trial", data, sorted(f.name for f in dataclasses.fields(cls)))
        return cls(**dict(data))


# --------------------------------------------------------------------------------------------
# loading


def _require_count(name: str, value: Any, *, minimum: int = 0) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _pair(where: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(f"{where} must be a [low, high] pair, got {value!r}")
    return float(value[0]), float(value[1])


def _take(table: dict, known: tuple[str, ...], where: str) -> dict:
    require_known_keys(where, table, known)
    return table


def _template(table: dict, where: str) -> ObstacleTemplate:
    known = tuple(f.name for f in dataclasses.fields(ObstacleTemplate))
    _take(table, known, where)
    try:
        return ObstacleTemplate(**table)
    except TypeError as exc:
        raise InputError(f"{where}: {exc}") from None


_TOP_TYPES = {"name": (str, "a string"), "chapter": (int, "an integer"), "design": (str, "a string"),
              "participants": (int, "an integer"), "scenario": (str, "a string"),
              "description": (str, "a string"), "randomization": (dict, "a table"), "run": (dict, "a table"),
              "conditions": (list, "an array of tables"), "baseline": (list, "an array of tables"),
              "training": (dict, "a table"), "formal": (dict, "a table"), "fault": (dict, "a table"),
              "placement": (dict, "a table"), "obstacle": (dict, "a table"),
              "fault_obstacle": (dict, "a table of tables"), "session": (dict, "a table")}


def _check_study_types(data: Mapping[str, Any], where: str) -> None:
    """The TOML types of a study definition (before any value is used): one-line errors."""
    for key, (kind, words) in _TOP_TYPES.items():
        if key in data:
            require_type(f"{where} {key}", data[key], kind, words)
    for key in ("conditions", "baseline"):
        for i, c in enumerate(data.get(key, [])):
            require_type(f"{where} [[{key}]] #{i + 1}", c, dict, "a table such as {scheme = 'manual'}")
            for name, kind, words in (("scheme", str, "a string"), ("repetitions", int, "an integer")):
                if name in c:
                    require_type(f"{where} [[{key}]] #{i + 1} {name}", c[name], kind, words)
    for key, value in data.get("fault_obstacle", {}).items():
        require_type(f"{where} [fault_obstacle.{key}]", value, dict, "a table")
    sched = data.get("run", {}).get("obstacle_schedule")
    if sched is not None:
        check_fields(ObstacleSchedule, sched, f"{where} run.obstacle_schedule")
    for table, key, kind, words in (("training", "trials", int, "an integer"),
                                    ("training", "obstacles", int, "an integer"),
                                    ("training", "include", bool, "true or false"),
                                    ("formal", "obstacles_per_trial", list, "an array of integers"),
                                    ("fault", "schemes", list, "an array of strings"),
                                    ("fault", "behaviors", list, "an array of strings"),
                                    ("randomization", "order", str, "a string"),
                                    ("randomization", "assignment", str, "a string")):
        if key in data.get(table, {}):
            value = data[table][key]
            require_type(f"{where} {table}.{key}", value, kind, words)
            if kind is list:
                inner, word = (int, "an integer") if "integers" in words else (str, "a string")
                for i, v in enumerate(value):
                    require_type(f"{where} {table}.{key}[{i}]", v, inner, word)
    if "placement" in data:
        check_fields(Placement, data["placement"], f"{where} [placement]")
    for name, table in [("[obstacle]", data.get("obstacle"))] + [
            (f"[fault_obstacle.{k}]", v) for k, v in data.get("fault_obstacle", {}).items()]:
        if table is not None:
            check_fields(ObstacleTemplate, table, f"{where} {name}")


def study_from_dict(data: Mapping[str, Any], source: str = "", base_dir: Path | None = None) -> StudyDefinition:
    """Build a :class:`StudyDefinition` from parsed TOML; every key is checked."""
    where = source or "study"
    data = dict(data)
    top = ("name", "chapter", "design", "participants", "scenario", "description", "randomization", "run",
           "conditions", "baseline", "training", "formal", "fault", "placement", "obstacle", "fault_obstacle",
           "session")
    _take(data, top, where)
    for key in ("name", "chapter", "design", "participants", "scenario"):
        if key not in data:
            raise InputError(f"{where}: missing key {key!r}")
    _check_study_types(data, where)
    scenario = str(data["scenario"])
    if base_dir is not None and scenario not in ("ch2", "ch3") and not Path(scenario).is_absolute():
        scenario = str((base_dir / scenario).resolve())  # relative to the study file, not the cwd

    def conditions(key: str) -> tuple[Condition, ...]:
        out = []
        for i, c in enumerate(data.get(key, [])):
            _take(c, ("scheme", "repetitions"), f"{where} [[{key}]] #{i + 1}")
            if "scheme" not in c:
                raise InputError(f"{where} [[{key}]] #{i + 1}: missing key 'scheme'")
            out.append(Condition(**c))
        return tuple(out)

    rnd = _take(dict(data.get("randomization", {})), ("order", "assignment"), f"{where} [randomization]")
    run = _take(dict(data.get("run", {})), ("obstacle_schedule",), f"{where} [run]")
    training = _take(dict(data.get("training", {})), ("trials", "obstacles", "include"), f"{where} [training]")
    formal = _take(dict(data.get("formal", {})), ("obstacles_per_trial",), f"{where} [formal]")
    fault = _take(dict(data.get("fault", {})), ("schemes", "behaviors"), f"{where} [fault]")
    session = _take(dict(data.get("session", {})), ("carry_state",), f"{where} [session]")
    if not isinstance(session.get("carry_state", False), bool):
        raise InputError(f"{where} session.carry_state must be true or false, got {session['carry_state']!r}")
    placement = None
    if "placement" in data:
        p = _take(dict(data["placement"]), tuple(f.name for f in dataclasses.fields(Placement)),
                  f"{where} [placement]")
        for k in ("start_station", "first_obstacle_distance", "obstacle_gap"):
            if k in p:
                p[k] = _pair(f"{where} placement.{k}", p[k])
        placement = Placement(**p)
    obstacle = _template(dict(data["obstacle"]), f"{where} [obstacle]") if "obstacle" in data else None
    fault_obstacles = {str(k): _template(dict(v), f"{where} [fault_obstacle.{k}]")
                       for k, v in dict(data.get("fault_obstacle", {})).items()}
    for name, value in (("training.trials", training.get("trials", 0)),
                        ("training.obstacles", training.get("obstacles", 1))):
        _require_count(f"{where} {name}", value)
    return StudyDefinition(
        name=str(data["name"]), chapter=data["chapter"], design=str(data["design"]),
        participants=data["participants"], scenario=scenario, conditions=conditions("conditions"),
        baseline=conditions("baseline"), order=str(rnd.get("order", "randomized")),
        assignment=str(rnd.get("assignment", "balanced")),
        run_obstacle_schedule=dict(run["obstacle_schedule"]) if "obstacle_schedule" in run else None,
        training_trials=int(training.get("trials", 0)), training_obstacles=int(training.get("obstacles", 1)),
        include_training=bool(training.get("include", False)),
        formal_obstacles=tuple(int(k) for k in formal.get("obstacles_per_trial", ())),
        fault_schemes=tuple(fault.get("schemes", ())), fault_behaviors=tuple(fault.get("behaviors", ())),
        placement=placement, obstacle=obstacle, fault_obstacles=fault_obstacles,
        carry_state=session.get("carry_state", False), description=str(data.get("description", "")), source=source)


def load_study(name_or_path: str | Path | StudyDefinition) -> StudyDefinition:
    """Load a built-in study (``ch2``, ``ch3``) or a study TOML file."""
    if isinstance(name_or_path, StudyDefinition):
        return name_or_path
    key = str(name_or_path)
    if key in BUILTIN_STUDIES:
        text = resources.files("sharedsteer.data.studies").joinpath(BUILTIN_STUDIES[key]).read_text()
        source, base = f"builtin:{key}", None
    else:
        p = Path(key)
        if not p.is_file():
            raise InputError(f"study {key!r} is neither a built-in ({', '.join(BUILTIN_STUDIES)}) "
                             f"nor an existing study TOML file")
        text, source, base = read_text(p, "study file"), str(p), p.parent
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source} is not valid TOML: {str(exc).splitlines()[0]}") from None
    return study_from_dict(data, source, base)


# --------------------------------------------------------------------------------------------
# expansion


def derive_seed(seed: int, *keys: int) -> int:
    """A seed in [0, 2**32) for the random stream ``keys`` of study seed ``seed``."""
    return int(np.random.SeedSequence([int(seed), *map(int, keys)]).generate_state(1, dtype=np.uint32)[0])


def _rng(seed: int, *keys: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), *map(int, keys)]))


def participant_seed(seed: int, index: int) -> int:
    """The seed of participant ``index`` (0-based) of a study with seed ``seed``."""
    return derive_seed(seed, _STREAM_PARTICIPANT, index + 1)


def participant_id(index: int) -> str:
    """``P01`` for participant index 0."""
    return f"P{index + 1:02d}"


def balanced_groups(n: int, groups: tuple[str, ...], rng: np.random.Generator) -> list[str]:
    """Assign ``n`` participants to ``groups`` with sizes differing by at most one.

    The sizes are ``n // len(groups)`` plus one for ``n % len(groups)`` groups chosen at random;
    the labels are then a random permutation, so a participant's group depends only on the seed.
    """
    k = len(groups)
    extra = set(rng.permutation(k)[: n % k].tolist())
    labels = [g for i, g in enumerate(groups) for _ in range(n // k + (i in extra))]
    return [labels[i] for i in rng.permutation(n)]


def _schedule_overrides(definition: StudyDefinition, scenario) -> dict:
    base = scenario.obstacle_schedule
    fields = dataclasses.asdict(base) if base is not None else {}
    fields.update(definition.run_obstacle_schedule or {})
    require_known_keys(f"study {definition.name}: [run.obstacle_schedule]", fields,
                       sorted(f.name for f in dataclasses.fields(ObstacleSchedule)))
    return dataclasses.asdict(ObstacleSchedule(**fields))  # validates the merged schedule


def _expand_within(d: StudyDefinition, n: int, seed: int, scenario) -> list[Trial]:
    overrides = {"obstacle_schedule": _schedule_overrides(d, scenario)} if d.run_obstacle_schedule else {}
    trials = []
    plan = [c.scheme for c in d.conditions for _ in range(c.repetitions)]
    for p in range(n):
        order = _rng(seed, _STREAM_ORDER, p + 1).permutation(len(plan)) if d.order == "randomized" \
            else np.arange(len(plan))
        seen: Counter = Counter()
        for t, k in enumerate(order, start=1):
            scheme = plan[int(k)]
            seen[scheme] += 1  # the k-th time this participant drives the condition
            trials.append(Trial(
                study=d.name, run_id=f"{participant_id(p)}-T{t:02d}", participant=participant_id(p),
                participant_index=p, participant_seed=participant_seed(seed, p),
                group=None, trial_index=t, kind="formal", scheme=scheme, repetition=seen[scheme],
                scenario=d.scenario, scenario_overrides=json.loads(json.dumps(overrides)),
                automation_behavior=None, seed=derive_seed(seed, _STREAM_TRIAL, p + 1, t)))
    t = 0
    for c in d.baseline:
        for r in range(1, c.repetitions + 1):
            t += 1
            trials.append(Trial(
                study=d.name, run_id=f"AUTO-T{t:02d}", participant=None, participant_index=None,
                participant_seed=None, group=None, trial_index=t, kind="formal", scheme=c.scheme, repetition=r,
                scenario=d.scenario, scenario_overrides=json.loads(json.dumps(overrides)),
                automation_behavior=None, seed=derive_seed(seed, _STREAM_TRIAL, 0, t)))
    return trials


def template_obstacle(template: ObstacleTemplate, station: float, kind: str = ""):
    """The :class:`~sharedsteer.scenarios.scenario.ObstacleSpec` of ``template`` at ``station`` (m).

    ``kind`` "" gives the template's own size, appearing at its place (and at the trigger's time
    to collision when the trial applies it); a kind name gives that kind's size entering the road
    from ``entry_start_offset``, its near side on that edge, at that kind's speed.
    """
    if not kind:
        return ObstacleSpec(station=station, lateral_offset=template.lateral_offset, radius=template.radius,
                            semi_axis_along=template.semi_axis_along,
                            semi_axis_across=template.semi_axis_across)
    k = obstacle_kind(kind)
    towards = 1.0 if template.lateral_offset >= template.entry_start_offset else -1.0
    return ObstacleSpec(station=station, lateral_offset=template.lateral_offset, radius=0.0,
                        semi_axis_along=k.semi_axis_along, semi_axis_across=k.semi_axis_across, kind=k.name,
                        appear_ttc=float(template.trigger.get("time_to_collision", 0.0)),
                        entry_start_offset=template.entry_start_offset - towards * k.semi_axis_across,
                        entry_speed=k.entry_speed, visible_while_entering=template.visible_while_entering)


def placed_overrides(d: StudyDefinition, scenario, count: int, template: ObstacleTemplate,
                      rng: np.random.Generator) -> dict:
    """Start station, obstacles and duration of one between-design trial."""
    pl = d.placement
    start = float(rng.uniform(*pl.start_station))
    stations = []
    at = start + float(rng.uniform(*pl.first_obstacle_distance))
    for i in range(count):
        if i:
            at += float(rng.uniform(*pl.obstacle_gap))
        stations.append(at)
    if stations:
        duration = (stations[-1] - start) / scenario.speed + pl.time_after_last_obstacle
    else:
        duration = pl.no_obstacle_duration
    obstacles = []
    for s in stations:
        # the kind is drawn after the stations, so that the stations do not depend on it
        kind = template.kinds[int(rng.integers(len(template.kinds)))] if template.kinds else ""
        obstacles.append(dataclasses.asdict(template_obstacle(template, s, kind)))
    return {"start_station": start, "duration": float(duration), "obstacles": obstacles, "obstacle_schedule": None,
            "obstacle_trigger": dict(template.trigger)}


def _expand_between(d: StudyDefinition, n: int, seed: int, scenario, include_training: bool) -> list[Trial]:
    groups = tuple(c.scheme for c in d.conditions)
    assigned = balanced_groups(n, groups, _rng(seed, _STREAM_ASSIGNMENT))
    # the automation fault of each participant of a fault group: equal parts of the group
    faults: dict[int, str] = {}
    for gi, g in enumerate(groups):
        if g not in d.fault_schemes:
            continue
        members = [p for p in range(n) if assigned[p] == g]
        labels = balanced_groups(len(members), d.fault_behaviors, _rng(seed, _STREAM_FAULT, gi + 1))
        faults.update(zip(members, labels))
    trials = []
    for p in range(n):
        g = assigned[p]
        behavior = "manual" if g in SCHEMES_WITHOUT_AUTOMATION else "intended"
        plan: list[tuple[str, int, ObstacleTemplate, str]] = []
        plan += [("training", d.training_obstacles, d.obstacle, behavior)] * d.training_trials
        formal = list(d.formal_obstacles)
        if d.order == "randomized":
            formal = [formal[int(k)] for k in _rng(seed, _STREAM_ORDER, p + 1).permutation(len(formal))]
        plan += [("formal", k, d.obstacle, behavior) for k in formal]
        if p in faults:
            plan.append(("fault", 1, d.fault_obstacles[faults[p]], faults[p]))
        for t, (kind, count, template, beh) in enumerate(plan, start=1):
            if kind == "training" and not include_training:
                continue  # numbered anyway: run ids stay the same when training is included later
            overrides = placed_overrides(d, scenario, count, template, _rng(seed, _STREAM_PLACEMENT, p + 1, t))
            trials.append(Trial(
                study=d.name, run_id=f"{participant_id(p)}-T{t:02d}", participant=participant_id(p),
                participant_index=p, participant_seed=participant_seed(seed, p), group=g,
                trial_index=t, kind=kind, scheme=g, repetition=1, scenario=d.scenario,
                scenario_overrides=overrides, automation_behavior=beh,
                seed=derive_seed(seed, _STREAM_TRIAL, p + 1, t)))
    return trials


MAX_TRIALS = 100_000
"""Largest study plan :func:`expand` builds: chosen, about 160 times the Chapter 3 study (624 trials);
a plan this size already takes days of simulation, and a typo (``participants = 1000000000``) is
refused at once instead of filling memory."""


def _require_plan_size(d: StudyDefinition, participants: int) -> None:
    if d.design == "within":
        per = sum(c.repetitions for c in d.conditions)
    else:
        per = d.training_trials + len(d.formal_obstacles) + (1 if d.fault_schemes else 0)
    total = participants * per + sum(c.repetitions for c in d.baseline)
    if total > MAX_TRIALS:
        raise InputError(f"study {d.name!r} with {participants} participants plans {total} trials "
                         f"({per} per participant); the limit is {MAX_TRIALS}: give fewer participants "
                         f"or repetitions")


def expand(definition: StudyDefinition | str | Path, participants: int | None = None, seed: int = 0, *,
           include_training: bool | None = None) -> list[Trial]:
    """The trials of a study, in participant and session order.

    Parameters
    ----------
    definition
        A :class:`StudyDefinition`, a built-in name or a study TOML path.
    participants
        Number of participants; the definition's count when None.
    seed
        Study seed (non-negative integer). The same seed gives the same trials.
    include_training
        Run the training trials too; the definition's ``[training] include`` when None.

    Returns
    -------
    list of Trial
    """
    d = load_study(definition)
    _require_count("seed", seed)
    n = d.participants if participants is None else participants
    _require_count("participants", n, minimum=1)
    _require_plan_size(d, int(n))
    scenario = load_scenario(d.scenario)
    if d.design == "within":
        return _expand_within(d, int(n), int(seed), scenario)
    inc = d.include_training if include_training is None else bool(include_training)
    return _expand_between(d, int(n), int(seed), scenario, inc)


def participant_rows(trials: list[Trial]) -> list[dict[str, Any]]:
    """One row per participant of ``trials``: id, index, group, seed and drawn parameters.

    ``parameters`` holds the protocol's own draws (the automation fault of the participant);
    the synthetic driver's parameters are drawn by the trial function from ``participant_seed``.
    """
    rows: dict[str, dict[str, Any]] = {}
    for t in trials:
        if t.participant is None:
            continue
        row = rows.setdefault(t.participant, {"id": t.participant, "participant_index": t.participant_index,
                                              "group": t.group, "seed": t.participant_seed, "parameters": {}})
        if t.kind == "fault":
            row["parameters"]["automation_fault"] = t.automation_behavior
    return list(rows.values())

