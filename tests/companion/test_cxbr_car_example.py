"""The autonomous-car example of docs/examples runs and drives through all four major contexts."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from companion.cxbr.trace import EventKind

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "autonomous_car.py"


def load_example():
    name = "autonomous_car_example"
    if name not in sys.modules:  # dataclasses need their module registered while the file runs
        spec = importlib.util.spec_from_file_location(name, EXAMPLE)
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]


def test_car_visits_every_major_context_in_road_order_and_arrives():
    car = load_example()
    run = car.drive()
    assert run.major_contexts == (
        "RuralRoad",
        "TIntersection",
        "RuralRoad",
        "TrafficLight",
        "RuralRoad",
        "FourWayIntersection",
        "RuralRoad",
    )
    assert run.turns == 1
    ends = [e for e in run.events if e.kind is EventKind.MISSION_END]
    assert [e.detail["outcome"] for e in ends] == ["done"]
    assert run.duration_s < 400.0


def test_car_waits_for_green_and_for_cross_traffic():
    car = load_example()
    run = car.drive()
    subs = {
        e.detail["to"]: e.time_s for e in run.events if e.kind is EventKind.SWITCH and e.detail["level"] == 1
    }
    assert subs["PassLight"] >= car.LIGHT_GREEN_AT_S
    assert subs["Cross"] >= car.CROSS_TRAFFIC_UNTIL_S
    rules = [e.detail["rule"] for e in run.events if e.kind is EventKind.RULE_FIRED]
    assert rules == ["stop-for-light"]


def test_car_drive_is_deterministic():
    car = load_example()
    first, second = car.drive(), car.drive()
    assert [e.as_dict() for e in first.events] == [e.as_dict() for e in second.events]
