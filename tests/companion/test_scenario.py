import math
from pathlib import Path

import pytest
import yaml

from companion.scenario import Allocation, ScenarioError, Selection, load_scenario, parse_scenario

GOOD = {
    "name": "small-mapping",
    "world": "small",
    "area": {"origin": {"lat": 28.6, "lon": -81.2, "alt_m": 30.0},
             "bounds_m": {"x_min": 0, "y_min": 0, "x_max": 600, "y_max": 600}},
    "cell_size_m": 5,
    "flight_altitude_m": 120,
    "sensor_range_m": 60,
    "speed_m_s": 10,
    "agents": [{"id": 0}, {"id": 1, "type": "scout"}],
    "planner": {"selection": "lowest_cost", "allocation": "thesis"},
}


def write(tmp_path: Path, data) -> Path:
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_good_scenario_loads_into_typed_values(tmp_path):
    scenario = load_scenario(write(tmp_path, GOOD))
    assert scenario.area.width_m == 600 and scenario.area.origin.alt0_m == 30.0
    assert [a.id for a in scenario.agents] == [0, 1] and scenario.agents[1].type == "scout"
    assert scenario.planner.selection is Selection.LOWEST_COST
    assert scenario.planner.allocation is Allocation.THESIS
    assert scenario.world == "small"
    assert scenario.planner.coverage_goal == 0.995, "the default: the issue asks for 0.99"


def test_agents_may_be_a_count_and_can_be_replaced():
    scenario = parse_scenario({**GOOD, "agents": 3})
    assert [a.id for a in scenario.agents] == [0, 1, 2]
    assert [a.id for a in scenario.with_agents(6).agents] == list(range(6))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"cell_size_m": -5}, "cell_size_m = -5: must be positive"),
        ({"cell_size_m": "five"}, "cell_size_m = 'five': must be a number"),
        ({"speed_m_s": math.nan}, "speed_m_s = nan: must be finite"),
        ({"flight_altitude_m": None}, "flight_altitude_m = None: must be a number"),
        ({"colour": "red"}, "colour = 'red': unknown key"),
        ({"planner": {"selection": "random"}}, "planner.selection = 'random': must be one of greedy"),
        ({"planner": {"coverage_goal": 1.5}}, "planner.coverage_goal = 1.5: must be <= 1.0"),
        ({"agents": [{"id": 1}, {"id": 1}]}, "agent ids must be unique"),
        ({"agents": 0}, "agents = 0: must be at least 1"),
        ({"agents": 10**400}, "(401 characters): must be at most 255"),  # not a 10**400-item loop
        ({"speed_m_s": 10**400}, "speed_m_s = 1000000000"),  # no OverflowError out of float()
        ({"speed_m_s": 10**400}, "(401 characters): must be finite"),
        ({"team": "a/b"}, "team = 'a/b': must be usable as one Zenoh key segment"),
        ({"schema": 2}, "schema = 2"),
    ],
)
def test_bad_values_name_file_key_and_value(tmp_path, change, message):
    path = write(tmp_path, {**GOOD, **change})
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_an_integer_past_what_python_reads_from_text_is_bad_yaml(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text(yaml.safe_dump(GOOD) + "speed_m_s: " + "9" * 5000 + "\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(path)


def test_missing_keys_and_inverted_bounds_are_named(tmp_path):
    data = {k: v for k, v in GOOD.items() if k != "flight_altitude_m"}
    with pytest.raises(ScenarioError, match="missing required key flight_altitude_m"):
        load_scenario(write(tmp_path, data))
    bounds = {"x_min": 10, "y_min": 0, "x_max": 5, "y_max": 600}
    with pytest.raises(ScenarioError, match=r"area.bounds_m.x_max = 5.0: must be greater than x_min"):
        parse_scenario({**GOOD, "area": {**GOOD["area"], "bounds_m": bounds}})


def test_unreadable_and_malformed_files_are_reported(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("area: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)


def test_agents_fly_stacked_layers_in_the_order_of_the_agent_list():
    scenario = parse_scenario({**GOOD, "agents": [{"id": 4}, {"id": 1}, {"id": 7}]})
    assert [scenario.cruise_altitude_m(i) for i in (4, 1, 7)] == [120.0, 118.5, 117.0]
    six = parse_scenario({**GOOD, "agents": 6})
    assert [six.cruise_altitude_m(i) for i in range(6)] == [120.0, 118.5, 117.0, 115.5, 120.0, 118.5]
    flat = parse_scenario({**GOOD, "altitude_separation_m": 0})
    assert flat.cruise_altitude_m(1) == flat.cruise_altitude_m(0) == 120.0
    with pytest.raises(ScenarioError, match="altitude_separation_m = -1"):
        parse_scenario({**GOOD, "altitude_separation_m": -1})
    with pytest.raises(ScenarioError, match="no agent with id 9"):
        scenario.cruise_altitude_m(9)


def test_the_climb_speed_is_the_autopilots_unless_given_within_px4s_range():
    assert parse_scenario(GOOD).climb_speed_m_s is None
    assert parse_scenario({**GOOD, "climb_speed_m_s": 6}).climb_speed_m_s == 6.0
    for bad, why in ((9, "must be <= 8.0"), (0.2, "must be >= 0.5"), ("fast", "must be a number")):
        with pytest.raises(ScenarioError, match=f"climb_speed_m_s = .*{why}"):
            parse_scenario({**GOOD, "climb_speed_m_s": bad})
