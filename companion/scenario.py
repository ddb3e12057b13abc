"""Scenario files: what a mapping mission is, validated once at start-up.

A scenario says *where* to map and *how*: the mission area (a rectangle in the local
frame of a geodetic origin, x east and y south as in ``maps.geo``, given in those metres as
``bounds_m`` or as the lat/lon rectangle ``bounds_deg`` it spans), the grid's cell size,
the flight altitude, the sensor range and cruise speed the agents plan with, the agents
and their types, the planner's options and a sim-time limit. It never contains ground
truth: the companion reads the scenario and nothing of the world. The launcher also reads
``world`` (which world the SITL flies in), a key the companion ignores.

Validation is strict and happens here only (STYLE.md, habit 8): unknown keys, wrong types,
NaN, non-positive sizes and unknown option values fail with ``ScenarioError`` naming the
file, the key path and the bad value, so a typo never silently falls back to a default.
The rejected alternative, a dict passed around and checked where used, fails late and far
from the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum, StrEnum
from pathlib import Path
from typing import Any, NoReturn

import yaml

from maps.allocation import AllocationMode as Allocation
from maps.geo import GeoFrame
from maps.grid import GridSpec
from maps.team_mapping import MISSION_COVERAGE_GOAL, MISSION_SAFETY_RADIUS_M, Selection, Strategy
from maps.world import float_or_inf, shown_value

SCHEMA_VERSION = 1
MAX_AGENT_ID = 254  # agent I flies MAVLink system id I + 1, at most 255
ALTITUDE_LAYERS = 4  # agents cruise in at most this many layers below the flight altitude
CLIMB_SPEED_RANGE_M_S = (0.5, 8.0)  # PX4's range of MPC_Z_V_AUTO_UP and MPC_Z_VEL_MAX_UP


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file, key and value."""


class AgentType(StrEnum):
    """The thesis' UAV types (section 3.1.8); types beyond NORMAL matter for seek missions."""

    NORMAL = "normal"
    SCOUT = "scout"
    BOMBER = "bomber"


@dataclass(frozen=True)
class MissionArea:
    """The rectangle to map: ``[x_min, x_max) × [y_min, y_max)`` metres in ``origin``'s local frame."""

    origin: GeoFrame
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float

    @property
    def width_m(self) -> float:
        return self.x_max_m - self.x_min_m

    @property
    def height_m(self) -> float:
        return self.y_max_m - self.y_min_m


@dataclass(frozen=True)
class AgentSpec:
    """One team member: its id (0-based, = MAVLink system id − 1) and type."""

    id: int
    type: AgentType = AgentType.NORMAL


@dataclass(frozen=True)
class PlannerOptions:
    """How an agent picks and reaches frontiers (see docs/planning.md)."""

    # coverage mapped small faster (3 agents: 253 s vs 299 s) but a random hills world less well
    # (accuracy 0.972 < 0.98), so frontier stays the default until the lanes are tuned
    strategy: Strategy = Strategy.FRONTIER
    selection: Selection = Selection.UTILITY
    allocation: Allocation = Allocation.OURS
    safety_radius_m: float = MISSION_SAFETY_RADIUS_M
    sensitivity: float = 100.0
    convolve: int = 3
    utility_lambda: float = 50.0  # m² per m; measured on small (docs/companion.md): 1 -> 1535 s, 50 -> 771 s
    vicinity_factor: float = 1.0
    lease_s: float = 60.0
    min_gain_cells: float = 3.0  # a frontier that would show fewer unknown cells is not worth a flight
    coverage_goal: float = MISSION_COVERAGE_GOAL  # the share of the area to know before the map is done


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file."""

    name: str
    path: Path | None
    area: MissionArea
    cell_size_m: float
    flight_altitude_m: float
    sensor_range_m: float
    speed_m_s: float
    agents: tuple[AgentSpec, ...]
    planner: PlannerOptions = field(default_factory=PlannerOptions)
    time_limit_s: float = 7200.0
    team: str = "team"
    world: str | None = None
    altitude_separation_m: float = 1.5
    climb_speed_m_s: float | None = None  # None: the autopilot's own (PX4: 3 m/s)

    def grid_spec(self) -> GridSpec:
        """The team's grid over the area: whole cells, the top-left corner at the area's.

        Every member of a team (companions, ground station, launcher) must build the same grid,
        or the merge rejects each other's tiles, so the rule lives here, once.
        """
        area, cell = self.area, self.cell_size_m
        rows, cols = (math.ceil(size_m / cell - 1e-9) for size_m in (area.height_m, area.width_m))
        return GridSpec(rows=rows, cols=cols, resolution_m=cell, origin_xy_m=(area.x_min_m, area.y_min_m))

    def cruise_altitude_m(self, agent_id: int) -> float:
        """Agent ``agent_id``'s cruise altitude above the origin: its own layer of the team's stack.

        Agents fly ``altitude_separation_m`` apart, in the order of ``agents``, from
        ``flight_altitude_m`` down, so two paths that cross in the plane pass each other vertically
        (the SITL's collision rule is 1 m, 3-D). Down, not up: a lower layer can only see more
        obstacles than the flight level (a terrain top inside the band reads as occupied: safe),
        where a higher one would read the lowest mountain slopes as free and fly its teammates
        into them; on a random hills world the upward stack cost 1.4 % accuracy. There are at most
        ``ALTITUDE_LAYERS`` layers (agents share them in turn), so the stack is never deeper than
        4.5 m at the default, whatever the team size. The rejected alternative,
        deconflicting in the plane from the teammates' 2 Hz states, reacts a second late: 20 m at
        two 10 m/s closing speeds.
        """
        rank = [spec.id for spec in self.agents].index(self.agent(agent_id).id)
        return self.flight_altitude_m - (rank % ALTITUDE_LAYERS) * self.altitude_separation_m

    def agent(self, agent_id: int) -> AgentSpec:
        for spec in self.agents:
            if spec.id == agent_id:
                return spec
        raise ScenarioError(f"{self._where()}: no agent with id {agent_id} (agents: "
                            f"{[a.id for a in self.agents]})")

    def with_agents(self, count: int) -> Scenario:
        """The same mission flown by ``count`` normal agents with ids 0..count-1."""
        if count < 1:
            raise ScenarioError(f"{self._where()}: agents must be >= 1, got {count}")
        return replace(self, agents=tuple(AgentSpec(i) for i in range(count)))

    def _where(self) -> str:
        return str(self.path) if self.path else f"scenario {self.name!r}"


_TOP_KEYS = {"schema", "name", "world", "team", "area", "cell_size_m", "flight_altitude_m", "sensor_range_m",
             "speed_m_s", "agents", "planner", "time_limit_s", "altitude_separation_m", "climb_speed_m_s"}
_AREA_KEYS = {"origin", "bounds_m", "bounds_deg"}
_BOUNDS_DEG_KEYS = {"lat_min", "lon_min", "lat_max", "lon_max"}
_ORIGIN_KEYS = {"lat", "lon", "alt_m"}
_BOUNDS_KEYS = {"x_min", "y_min", "x_max", "y_max"}
_AGENT_KEYS = {"id", "type"}


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file; raises ``ScenarioError`` naming what is wrong."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read scenario file: {err.strerror}") from err
    try:
        data = yaml.safe_load(text)
    except (yaml.YAMLError, ValueError) as err:  # ValueError: an integer of more than 4,300 digits
        raise ScenarioError(f"{path}: not valid YAML: {err}") from err
    return parse_scenario(data, source=path)


def parse_scenario(data: Any, source: Path | None = None) -> Scenario:
    """Validate an already-parsed scenario mapping (``source`` names it in errors)."""
    check = _Checker(str(source) if source else "<scenario>")
    top = check.mapping(data, "", _TOP_KEYS)
    schema = top.get("schema", SCHEMA_VERSION)
    if schema != SCHEMA_VERSION:
        check.fail("schema", schema, f"this skyscout reads schema {SCHEMA_VERSION}")

    area_map = check.mapping(check.required(top, "area"), "area", _AREA_KEYS)
    origin_map = check.mapping(check.required(area_map, "origin", "area."), "area.origin", _ORIGIN_KEYS)
    origin = GeoFrame(
        check.number(check.required(origin_map, "lat", "area.origin."), "area.origin.lat", -90, 90),
        check.number(check.required(origin_map, "lon", "area.origin."), "area.origin.lon", -180, 180),
        check.number(origin_map.get("alt_m", 0.0), "area.origin.alt_m"),
    )
    x_min, y_min, x_max, y_max = _bounds(check, area_map, origin)

    cell = check.positive(check.required(top, "cell_size_m"), "cell_size_m")
    if min(x_max - x_min, y_max - y_min) < cell:
        check.fail("cell_size_m", cell, "is larger than the mission area")

    return Scenario(
        name=check.string(top.get("name", source.stem if source else "scenario"), "name"),
        path=source,
        area=MissionArea(origin, x_min, y_min, x_max, y_max),
        cell_size_m=cell,
        flight_altitude_m=check.positive(check.required(top, "flight_altitude_m"), "flight_altitude_m"),
        sensor_range_m=check.positive(top.get("sensor_range_m", 60.0), "sensor_range_m"),
        speed_m_s=check.positive(top.get("speed_m_s", 10.0), "speed_m_s"),
        agents=_agents(check, top.get("agents", 1)),
        planner=_planner(check, top.get("planner", {})),
        time_limit_s=check.positive(top.get("time_limit_s", 7200.0), "time_limit_s"),
        team=check.key_segment(top.get("team", "team"), "team"),
        world=None if top.get("world") is None else check.string(top["world"], "world"),
        altitude_separation_m=check.number(
            top.get("altitude_separation_m", 1.5), "altitude_separation_m", 0.0, 50.0
        ),
        climb_speed_m_s=None if top.get("climb_speed_m_s") is None else check.number(
            top["climb_speed_m_s"], "climb_speed_m_s", *CLIMB_SPEED_RANGE_M_S
        ),
    )


def _bounds(check: _Checker, area: dict, origin: GeoFrame) -> tuple[float, float, float, float]:
    """``area.bounds_m`` (x east, y south of the origin [m]) or ``area.bounds_deg`` (lat/lon), exactly one.

    Geodetic bounds become the local rectangle they span: north edge ``lat_max`` is ``y_min``.
    """
    if ("bounds_m" in area) == ("bounds_deg" in area):
        check.fail("area", sorted(area),
                   "needs exactly one of bounds_m (local metres) or bounds_deg (lat/lon)")
    if "bounds_m" in area:
        bounds = check.mapping(area["bounds_m"], "area.bounds_m", _BOUNDS_KEYS)
        x_min, y_min, x_max, y_max = (
            check.number(check.required(bounds, k, "area.bounds_m."), f"area.bounds_m.{k}")
            for k in ("x_min", "y_min", "x_max", "y_max")
        )
    else:
        deg = check.mapping(area["bounds_deg"], "area.bounds_deg", _BOUNDS_DEG_KEYS)
        lat_min, lat_max = (check.number(check.required(deg, k, "area.bounds_deg."), f"area.bounds_deg.{k}",
                                         -90, 90) for k in ("lat_min", "lat_max"))
        lon_min, lon_max = (check.number(check.required(deg, k, "area.bounds_deg."), f"area.bounds_deg.{k}",
                                         -180, 180) for k in ("lon_min", "lon_max"))
        if lat_max <= lat_min:
            check.fail("area.bounds_deg.lat_max", lat_max, f"must be greater than lat_min ({lat_min})")
        if lon_max <= lon_min:
            check.fail("area.bounds_deg.lon_max", lon_max, f"must be greater than lon_min ({lon_min})")
        north_max, east_min, _ = origin.ned_from_geodetic(lat_max, lon_min, origin.alt0_m)
        north_min, east_max, _ = origin.ned_from_geodetic(lat_min, lon_max, origin.alt0_m)
        return east_min, -north_max, east_max, -north_min
    if x_max <= x_min:
        check.fail("area.bounds_m.x_max", x_max, f"must be greater than x_min ({x_min})")
    if y_max <= y_min:
        check.fail("area.bounds_m.y_max", y_max, f"must be greater than y_min ({y_min})")
    return x_min, y_min, x_max, y_max


def _agents(check: _Checker, value: Any) -> tuple[AgentSpec, ...]:
    """``agents`` is a count (that many normal agents) or a list of ``{id, type}``."""
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            check.fail("agents", value, "must be at least 1")
        if value > MAX_AGENT_ID + 1:
            check.fail("agents", value, f"must be at most {MAX_AGENT_ID + 1} (ids 0..{MAX_AGENT_ID})")
        return tuple(AgentSpec(i) for i in range(value))
    if not isinstance(value, list) or not value:
        check.fail("agents", value, "must be a count or a non-empty list of {id, type}")
    specs = []
    for index, item in enumerate(value):
        key = f"agents[{index}]"
        entry = check.mapping(item, key, _AGENT_KEYS)
        agent_id = check.integer(entry.get("id", index), f"{key}.id", 0, MAX_AGENT_ID)
        agent_type = check.choice(entry.get("type", "normal"), f"{key}.type", AgentType)
        specs.append(AgentSpec(agent_id, agent_type))
    ids = [s.id for s in specs]
    if len(set(ids)) != len(ids):
        check.fail("agents", ids, "agent ids must be unique")
    return tuple(specs)


def _planner(check: _Checker, value: Any) -> PlannerOptions:
    defaults = PlannerOptions()
    keys = set(PlannerOptions.__dataclass_fields__)
    entry = check.mapping(value, "planner", keys)
    return PlannerOptions(
        strategy=check.choice(entry.get("strategy", defaults.strategy), "planner.strategy", Strategy),
        selection=check.choice(entry.get("selection", defaults.selection), "planner.selection", Selection),
        allocation=check.choice(
            entry.get("allocation", defaults.allocation), "planner.allocation", Allocation
        ),
        safety_radius_m=check.number(entry.get("safety_radius_m", defaults.safety_radius_m),
                                     "planner.safety_radius_m", 0.0),
        sensitivity=check.number(entry.get("sensitivity", defaults.sensitivity), "planner.sensitivity", 0.0),
        convolve=check.integer(entry.get("convolve", defaults.convolve), "planner.convolve", 0, 50),
        utility_lambda=check.number(entry.get("utility_lambda", defaults.utility_lambda),
                                    "planner.utility_lambda", 0.0),
        vicinity_factor=check.positive(entry.get("vicinity_factor", defaults.vicinity_factor),
                                       "planner.vicinity_factor"),
        lease_s=check.positive(entry.get("lease_s", defaults.lease_s), "planner.lease_s"),
        min_gain_cells=check.number(entry.get("min_gain_cells", defaults.min_gain_cells),
                                    "planner.min_gain_cells", 0.0),
        coverage_goal=check.number(entry.get("coverage_goal", defaults.coverage_goal),
                                   "planner.coverage_goal", 0.5, 1.0),
    )


class _Checker:
    """Type and range checks that fail with ``file: key = value: reason``."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, value: Any, reason: str) -> NoReturn:
        raise ScenarioError(f"{self.source}: {key} = {shown_value(value)}: {reason}")

    def required(self, mapping: dict, key: str, prefix: str = "") -> Any:
        if key not in mapping:
            raise ScenarioError(f"{self.source}: missing required key {prefix}{key}")
        return mapping[key]

    def mapping(self, value: Any, key: str, allowed: set[str]) -> dict:
        if not isinstance(value, dict):
            self.fail(key or "<top level>", value, "must be a mapping")
        unknown = sorted(set(value) - allowed)
        if unknown:
            where = f"{key}." if key else ""
            self.fail(f"{where}{unknown[0]}", value[unknown[0]],
                      f"unknown key (known: {', '.join(sorted(allowed))})")
        return value

    def number(self, value: Any, key: str, low: float | None = None, high: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, value, "must be a number")
        number = float_or_inf(value)
        if not math.isfinite(number):
            self.fail(key, value, "must be finite")
        value = number
        if low is not None and value < low:
            self.fail(key, value, f"must be >= {low}")
        if high is not None and value > high:
            self.fail(key, value, f"must be <= {high}")
        return value

    def positive(self, value: Any, key: str) -> float:
        number = self.number(value, key)
        if number <= 0:
            self.fail(key, value, "must be positive")
        return number

    def integer(self, value: Any, key: str, low: int, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, value, "must be an integer")
        if not low <= value <= high:
            self.fail(key, value, f"must be in [{low}, {high}]")
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value:
            self.fail(key, value, "must be a non-empty string")
        return value

    def key_segment(self, value: Any, key: str) -> str:
        text = self.string(value, key)
        if any(c in text for c in "/*$?#") or text.strip() != text:
            self.fail(key, value, "must be usable as one Zenoh key segment (no / * $ ? # or spaces)")
        return text

    def choice(self, value: Any, key: str, enum: type[Enum]):
        try:
            return enum(value)
        except ValueError:
            self.fail(key, value, f"must be one of {', '.join(e.value for e in enum)}")
