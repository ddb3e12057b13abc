import json
import math

import numpy as np
import pytest

from companion.mavlink_convert import (
    TelemetryError,
    parse_fields,
    pose_from_global_position_int,
    sweep_from_obstacle_distance,
)

POSITION = {"time_boot_ms": 12345, "lat": 286024000, "lon": -812001000, "alt": 150500, "relative_alt": 120250,
            "vx": 1000, "vy": -250, "vz": 10, "hdg": 9000}


def sweep_fields(**change):
    fields = {"time_usec": 5_000_000, "sensor_type": 0, "distances": [3000] * 36 + [6001] * 35 + [65535],
              "increment": 5, "min_distance": 20, "max_distance": 6000, "increment_f": 0.0,
              "angle_offset": 0.0, "frame": 1}
    fields.update(change)
    return fields


def test_global_position_int_converts_to_si():
    pose = pose_from_global_position_int(POSITION)
    assert pose.time_ms == 12345
    assert math.isclose(pose.lat_deg, 28.6024) and math.isclose(pose.lon_deg, -81.2001)
    assert pose.alt_amsl_m == 150.5 and pose.relative_alt_m == 120.25
    assert pose.velocity_ned_m_s == (10.0, -2.5, 0.1) and pose.heading_deg == 90.0
    assert pose_from_global_position_int({**POSITION, "hdg": 65535}).heading_deg is None


@pytest.mark.parametrize("change", [{"lat": None}, {"lat": 91 * 10**7}, {"vx": float("nan")}, {"alt": "1"},
                                    {"vy": True}, {"vz": 10**400}, {"alt": -10**400}])
def test_bad_positions_are_rejected_by_name(change):
    with pytest.raises(TelemetryError, match="GLOBAL_POSITION_INT"):
        pose_from_global_position_int({**POSITION, **change})


def test_obstacle_distance_marks_hits_free_sectors_and_unknowns():
    sweep = sweep_from_obstacle_distance(sweep_fields())
    assert sweep.time_ms == 5000 and sweep.increment_deg == 5 and sweep.max_m == 60.0
    assert np.all(sweep.distances_m[:36] == 30.0)
    assert np.all(np.isinf(sweep.distances_m[36:71]))
    assert np.isnan(sweep.distances_m[71])


@pytest.mark.parametrize(
    ("change", "message"),
    [({"distances": []}, "distances"), ({"frame": 12}, "not north-aligned"),
     ({"min_distance": 7000}, "inconsistent"), ({"time_usec": None}, "time_usec")],
)
def test_bad_sweeps_are_rejected(change, message):
    with pytest.raises(TelemetryError, match=message):
        sweep_from_obstacle_distance(sweep_fields(**change))


def test_fields_must_be_a_json_object():
    assert parse_fields(json.dumps({"a": 1}), "X") == {"a": 1}
    with pytest.raises(TelemetryError, match="X: fields are not JSON"):
        parse_fields("{", "X")
    with pytest.raises(TelemetryError, match="not a JSON object"):
        parse_fields("[1]", "X")
