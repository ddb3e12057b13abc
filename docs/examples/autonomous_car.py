"""The autonomous car of [GPG00] as a CxBR mission: the thesis' example of CxBR in practice (2.3.3.7).

Four major contexts — rural road, T-intersection, traffic light, 4-way intersection — and a few
sub-contexts drive a car along a one-dimensional road. The road and the car's kinematics are a
toy world written out below; the agent only sees facts and only returns commands
(``SetSpeed``, ``Turn``), which the world applies. Nothing here is about UAVs: the same framework
runs the mapping mission in ``companion/missions/mapping.yaml``.

It shows the three ways of writing a sentinel — a Python predicate (``RuralRoad``), a safe
expression (most of them) and a rule the CLIPS engine infers (``must_stop`` at the traffic
light) — and a sub-context switch on the agent's own reserved facts (``sub_context_elapsed_s``
at the stop sign). Run it: ``.venv/bin/python docs/examples/autonomous_car.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.cxbr.agent import Agent, AgentState
from companion.cxbr.commands import Command
from companion.cxbr.context import Context, ContextSet, Step, View
from companion.cxbr.mission import Mission, Objective
from companion.cxbr.sentinel import Sentinel
from companion.cxbr.trace import EventKind, TraceEvent

# --- commands: what the driving contexts ask of the car ---------------------------------------


@dataclass(frozen=True)
class SetSpeed(Command):
    """Drive at this speed along the road [m/s]."""

    speed_m_s: float


@dataclass(frozen=True)
class Turn(Command):
    """Take the turn at the intersection being crossed ("left" or "right")."""

    direction: str


# --- the mission ------------------------------------------------------------------------------

PARAMETERS = {
    "cruise_m_s": 15.0,  # rural road speed
    "turn_m_s": 5.0,  # speed through a turn or an intersection
    "approach_m": 100.0,  # distance at which an intersection becomes the situation
    "stop_wait_s": 2.0,  # full stop at a 4-way stop sign
}

FACTS = {
    "position_m": 0.0,  # along the road
    "speed_m_s": 0.0,
    "next_feature": "none",  # t_intersection | traffic_light | four_way | none
    "feature_distance_m": 1.0e9,  # to the next feature's stop line
    "light": "none",  # red | green | none (no light ahead)
    "cross_traffic": False,  # a car is crossing the 4-way intersection
    "destination_reached": False,
}

RULES = """
(defrule stop-for-light "a light that is not green means stop at the line"
    (next_feature traffic_light) (light ?colour) (test (neq ?colour green))
    =>
    (assert (must_stop TRUE)))
"""


def near(feature: str) -> str:
    return f"next_feature == '{feature}' and feature_distance_m <= approach_m"


def expression(name: str, text: str) -> Sentinel:
    return Sentinel.expression(name, text, PARAMETERS, FACTS.keys() | {"must_stop", "sub_context_elapsed_s"})


class Cruise(Context):
    """Keep a constant speed (the rural road, passing a green light, crossing)."""

    def __init__(self, name: str, speed_m_s: float, sentinels=(), sub_contexts=None) -> None:
        super().__init__(name, sentinels, sub_contexts)
        self.speed_m_s = speed_m_s

    def step(self, view: View) -> Step:
        return Step(commands=(SetSpeed(self.speed_m_s),))


class TIntersection(Cruise):
    """Slow down for the junction and turn right when leaving it."""

    def on_exit(self, view: View) -> tuple[Command, ...]:
        return (Turn("right"),)


class StopAtLine(Context):
    """Brake so as to stop a few metres before the stop line (at a red light or a stop sign)."""

    def step(self, view: View) -> Step:
        distance_m = view.facts["feature_distance_m"]
        return Step(
            commands=(SetSpeed(max(0.0, min(view.parameters["cruise_m_s"], 0.4 * (distance_m - 3.0)))),)
        )


class Hold(Context):
    """Stay stopped."""

    def step(self, view: View) -> Step:
        return Step(commands=(SetSpeed(0.0),))


def build_mission() -> Mission:
    """A fresh car mission (contexts keep per-activation state, so one per agent)."""
    p = PARAMETERS
    rural = Cruise(
        "RuralRoad",
        p["cruise_m_s"],
        [
            Sentinel(
                "open_road",
                lambda f: f["feature_distance_m"] > p["approach_m"] or f["next_feature"] == "none",
            )
        ],
    )
    t_junction = TIntersection(
        "TIntersection", p["turn_m_s"], [expression("junction_ahead", near("t_intersection"))]
    )
    light = Context(
        "TrafficLight",
        [expression("light_ahead", near("traffic_light"))],
        ContextSet.of(
            [
                Cruise("PassLight", p["turn_m_s"], [expression("green", "light == 'green'")]),
                StopAtLine("StopAtLight", [Sentinel.inferred("must_stop", "must_stop")]),
            ],
            {"PassLight": ["StopAtLight"], "StopAtLight": ["PassLight"]},
            default="StopAtLight",
        ),
    )
    four_way = Context(
        "FourWayIntersection",
        [expression("stop_sign_ahead", near("four_way"))],
        ContextSet.of(
            [
                StopAtLine("StopAtSign"),
                Hold("Yield", [expression("stopped", "speed_m_s < 0.1")]),
                Cruise(
                    "Cross",
                    p["turn_m_s"],
                    [expression("clear", "sub_context_elapsed_s >= stop_wait_s and not cross_traffic")],
                ),
            ],
            {"StopAtSign": ["Yield"], "Yield": ["Cross"]},
        ),
    )
    return Mission(
        name="autonomous_car",
        contexts=ContextSet.of(
            [rural, t_junction, light, four_way],
            {
                "RuralRoad": ["TIntersection", "TrafficLight", "FourWayIntersection"],
                "TIntersection": ["RuralRoad"],
                "TrafficLight": ["RuralRoad"],
                "FourWayIntersection": ["RuralRoad"],
            },
        ),
        objective=Objective(done=expression("arrived", "destination_reached")),
        facts=FACTS,
        parameters=PARAMETERS,
        rules=RULES,
    )


# --- the toy world: a straight road, one car, a light on a timer, one crossing car -----------

ROAD = (  # (position of the stop line [m], feature)
    (250.0, "t_intersection"),
    (600.0, "traffic_light"),
    (950.0, "four_way"),
)
DESTINATION_M = 1200.0
LIGHT_GREEN_AT_S = 60.0  # red before, green after
CROSS_TRAFFIC_UNTIL_S = 95.0
ACCEL_M_S2, BRAKE_M_S2 = 2.0, 4.0


@dataclass(frozen=True)
class CarRun:
    """The outcome of one drive: its sim duration, the trace, and the major contexts in order."""

    duration_s: float
    events: tuple[TraceEvent, ...]
    major_contexts: tuple[str, ...]
    turns: int


def drive(dt_s: float = 0.1, max_time_s: float = 400.0) -> CarRun:
    """Drive the road with a CxBR agent at ``1/dt_s`` Hz; deterministic."""
    clock = {"now_s": 0.0}
    agent = Agent("car", build_mission(), clock=lambda: clock["now_s"])
    agent.setup()
    agent.start()
    position_m, speed_m_s, target_m_s, turns = 0.0, 0.0, 0.0, 0
    while agent.state is AgentState.RUNNING and clock["now_s"] < max_time_s:
        now_s = clock["now_s"]
        ahead = [(at, kind) for at, kind in ROAD if at > position_m]
        at_m, kind = ahead[0] if ahead else (DESTINATION_M, "none")
        agent.update_facts(
            {
                "position_m": position_m,
                "speed_m_s": speed_m_s,
                "next_feature": kind,
                "feature_distance_m": at_m - position_m,
                "light": ("green" if now_s >= LIGHT_GREEN_AT_S else "red")
                if kind == "traffic_light"
                else "none",
                "cross_traffic": kind == "four_way" and now_s < CROSS_TRAFFIC_UNTIL_S,
                "destination_reached": position_m >= DESTINATION_M,
            }
        )
        for command in agent.tick():
            if isinstance(command, SetSpeed):
                target_m_s = command.speed_m_s
            elif isinstance(command, Turn):
                turns += 1
        change = target_m_s - speed_m_s
        speed_m_s += max(-BRAKE_M_S2 * dt_s, min(ACCEL_M_S2 * dt_s, change))
        position_m += speed_m_s * dt_s
        clock["now_s"] = round(now_s + dt_s, 9)
    events = agent.trace.events()
    majors = tuple(e.detail["to"] for e in events if e.kind is EventKind.SWITCH and e.detail["level"] == 0)
    return CarRun(clock["now_s"], events, majors, turns)


def main() -> int:
    run = drive()
    for event in run.events:
        if event.kind is not EventKind.COMMAND:
            print(event.log_line())
    print(f"arrived after {run.duration_s:.1f} s through {' -> '.join(run.major_contexts)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
