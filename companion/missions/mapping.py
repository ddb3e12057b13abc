"""The mapping mission's commands and behaviours, wired into contexts by ``mapping.yaml``.

The file holds the situation logic (which context applies when, the transition table, the
thresholds); this module holds only what each context *does*: the commands it issues. Every
behaviour acts on entry (and Explore on exit), so a context's commands are issued once per
activation; delivering them (acks, retries, mission upload) is the executor's job. Rejected:
re-issuing a command on every step until it is done, which would re-send a mission upload or a
take-off at the agent's rate and make "done" the context's business instead of the facts'.

The binding contract for the companion (documented in docs/cxbr.md):

* it feeds the input facts declared under ``facts:`` in ``mapping.yaml``, from MAVLink telemetry
  (``armed``, ``in_air``, ``altitude_m``, ``battery``, ``distance_to_base_m``, ``vehicle_lost``),
  from the team link (``team_ready``, ``link_ok``, ``link_lost_s``, ``team_done``) and from its planner
  (``frontier_available``, ``goal_selected``, ``goal_reached``, ``scan_done``);
* it executes the commands below (:data:`COMMANDS`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from companion.cxbr.commands import Command
from companion.cxbr.context import Context, ContextSet, View
from companion.cxbr.loader import MissionSpec, Registry, load_mission
from companion.cxbr.sentinel import Sentinel

MISSION_FILE = Path(__file__).with_name("mapping.yaml")

# --- commands -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Arm(Command):
    """Arm the vehicle (MAV_CMD_COMPONENT_ARM_DISARM)."""


@dataclass(frozen=True)
class Takeoff(Command):
    """Take off to ``alt_m`` above home and hold there."""

    alt_m: float


@dataclass(frozen=True)
class SelectFrontier(Command):
    """Choose and claim a frontier with the team (thesis 4.3 steps 1-5); then set ``goal_selected``."""


@dataclass(frozen=True)
class FlyToGoal(Command):
    """Plan a safe path (A*) to the claimed frontier and fly it as a mission; then set ``goal_reached``."""

    alt_m: float
    speed_m_s: float


@dataclass(frozen=True)
class ScanArea(Command):
    """Turn on the spot at the goal so the range sensor sweeps around; then set ``scan_done``."""

    yaw_rate_deg_s: float
    duration_s: float


@dataclass(frozen=True)
class ReleaseFrontier(Command):
    """Give up the current claim (the team may allocate that frontier to someone else)."""


@dataclass(frozen=True)
class HoldPosition(Command):
    """Hover where the vehicle is (PX4 Hold/Loiter)."""


@dataclass(frozen=True)
class ReturnToBase(Command):
    """Fly back over the launch point at ``alt_m`` and ``speed_m_s``."""

    alt_m: float
    speed_m_s: float


@dataclass(frozen=True)
class Land(Command):
    """Land where the vehicle is (PX4 auto-disarms after landing)."""


COMMANDS: tuple[type[Command], ...] = (
    Arm,
    Takeoff,
    SelectFrontier,
    FlyToGoal,
    ScanArea,
    ReleaseFrontier,
    HoldPosition,
    ReturnToBase,
    Land,
)
"""Every command the mapping mission can emit: the executor must handle each one."""

# --- behaviours ---------------------------------------------------------------------------------


class Preflight(Context):
    """On the ground, disarmed, until the team is up: nothing to command (the take-off waits)."""


class Launching(Context):
    """Arm and climb to the cruise altitude."""

    def __init__(
        self, name: str, sentinels: Sequence[Sentinel], sub_contexts: ContextSet | None, alt_m: float
    ) -> None:
        super().__init__(name, sentinels, sub_contexts)
        self.alt_m = alt_m

    def on_enter(self, view: View) -> Sequence[Command]:
        return (Arm(), Takeoff(self.alt_m))


class Exploring(Context):
    """The major context of mapping; its sub-contexts do the work, it releases the claim on exit."""

    def on_exit(self, view: View) -> Sequence[Command]:
        return (ReleaseFrontier(),)


class Cruising(Context):
    """Base of the behaviours that fly somewhere at the cruise altitude and speed the file gives them."""

    def __init__(
        self,
        name: str,
        sentinels: Sequence[Sentinel],
        sub_contexts: ContextSet | None,
        alt_m: float,
        speed_m_s: float,
    ) -> None:
        super().__init__(name, sentinels, sub_contexts)
        self.alt_m = alt_m
        self.speed_m_s = speed_m_s


class Selecting(Context):
    """Ask the planner and the team for the next frontier."""

    def on_enter(self, view: View) -> Sequence[Command]:
        return (SelectFrontier(),)


class Transiting(Cruising):
    """Fly to the claimed frontier."""

    def on_enter(self, view: View) -> Sequence[Command]:
        return (FlyToGoal(self.alt_m, self.speed_m_s),)


class Scanning(Context):
    """Sweep the range sensor around at the frontier."""

    def __init__(
        self,
        name: str,
        sentinels: Sequence[Sentinel],
        sub_contexts: ContextSet | None,
        yaw_rate_deg_s: float,
        duration_s: float,
    ) -> None:
        super().__init__(name, sentinels, sub_contexts)
        self.yaw_rate_deg_s = yaw_rate_deg_s
        self.duration_s = duration_s

    def on_enter(self, view: View) -> Sequence[Command]:
        return (ScanArea(self.yaw_rate_deg_s, self.duration_s),)


class Holding(Context):
    """Hover in place (no frontier free for us, or the team link is down)."""

    def on_enter(self, view: View) -> Sequence[Command]:
        return (HoldPosition(),)


class Returning(Cruising):
    """Fly home (the map is done, the battery is low, or the team link stayed down)."""

    def on_enter(self, view: View) -> Sequence[Command]:
        return (ReturnToBase(self.alt_m, self.speed_m_s),)


class Landing(Context):
    """Land over the base."""

    def on_enter(self, view: View) -> Sequence[Command]:
        return (Land(),)


class Finished(Context):
    """On the ground, disarmed: the objective rule ends the mission here."""


REGISTRY = Registry(
    {
        "preflight": Preflight,
        "launch": Launching,
        "explore": Exploring,
        "select_frontier": Selecting,
        "transit": Transiting,
        "scan": Scanning,
        "hold": Holding,
        "return_to_base": Returning,
        "land": Landing,
        "done": Finished,
    }
)


def load_mapping_mission(path: Path = MISSION_FILE) -> MissionSpec:
    """The mapping mission file, validated; ``.build()`` gives one agent its mission."""
    return load_mission(path, REGISTRY)
