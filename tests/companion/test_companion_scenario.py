"""Scenario areas given as lat/lon: the same local rectangle as in metres, and one form only."""

from __future__ import annotations

import pytest

from companion.scenario import ScenarioError, parse_scenario
from maps.geo import GeoFrame

ORIGIN = {"lat": 28.6024, "lon": -81.2001, "alt_m": 30.0}


def scenario(area: dict):
    return parse_scenario({"area": {"origin": ORIGIN, **area}, "cell_size_m": 5, "flight_altitude_m": 120})


def test_bounds_in_degrees_span_the_same_rectangle_as_in_metres():
    frame = GeoFrame(ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt_m"])
    lat_max, lon_min, _ = frame.geodetic_from_ned(-100.0, 50.0)   # x 50 m, y 100 m
    lat_min, lon_max, _ = frame.geodetic_from_ned(-700.0, 650.0)  # x 650 m, y 700 m
    by_deg = scenario({"bounds_deg": {"lat_min": lat_min, "lon_min": lon_min, "lat_max": lat_max,
                                      "lon_max": lon_max}})
    by_m = scenario({"bounds_m": {"x_min": 50, "y_min": 100, "x_max": 650, "y_max": 700}})
    for got, want in zip((by_deg.area.x_min_m, by_deg.area.y_min_m, by_deg.area.x_max_m, by_deg.area.y_max_m),
                         (50.0, 100.0, 650.0, 700.0), strict=True):
        assert got == pytest.approx(want, abs=1e-6)
    deg_spec, m_spec = by_deg.grid_spec(), by_m.grid_spec()
    assert (deg_spec.rows, deg_spec.cols) == (m_spec.rows, m_spec.cols) == (120, 120)
    assert deg_spec.origin_xy_m == pytest.approx(m_spec.origin_xy_m)


def test_an_area_needs_exactly_one_form_of_bounds_and_ordered_degrees():
    with pytest.raises(ScenarioError, match="exactly one of bounds_m"):
        scenario({})
    with pytest.raises(ScenarioError, match="exactly one of bounds_m"):
        scenario({"bounds_m": {"x_min": 0, "y_min": 0, "x_max": 10, "y_max": 10},
                  "bounds_deg": {"lat_min": 28.0, "lon_min": -81.3, "lat_max": 28.7, "lon_max": -81.1}})
    with pytest.raises(ScenarioError, match=r"area.bounds_deg.lat_max = 28.0: must be greater than lat_min"):
        scenario({"bounds_deg": {"lat_min": 28.5, "lon_min": -81.3, "lat_max": 28.0, "lon_max": -81.1}})
