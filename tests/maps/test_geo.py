import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.geo import GeoFrame, ned_from_world_xy, world_xy_from_ned

FRAME = GeoFrame(28.6024, -81.2001, 30.0)


def test_one_degree_of_latitude_is_about_111_km():
    assert 110_000 < FRAME.metres_per_deg_lat < 111_500
    assert math.isclose(FRAME.metres_per_deg_lon, FRAME.metres_per_deg_lat * math.cos(math.radians(28.6)),
                        rel_tol=1e-2)


@settings(deadline=None, derandomize=True)
@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-500, 500))
def test_ned_geodetic_round_trip_is_exact_to_a_millimetre(n, e, d):
    lat, lon, alt = FRAME.geodetic_from_ned(n, e, d)
    back = FRAME.ned_from_geodetic(lat, lon, alt)
    assert np.allclose(back, (n, e, d), atol=1e-3)


def test_arrays_convert_elementwise():
    north, east, down = FRAME.ned_from_geodetic(np.array([28.6024, 28.6124]), np.array([-81.2001] * 2), 30.0)
    assert north[0] == 0 and north[1] > 1000 and np.all(east == 0) and down == 0


def test_world_frame_is_x_east_y_south():
    assert ned_from_world_xy(10.0, 20.0, 5.0) == (-20.0, 10.0, -5.0)
    assert world_xy_from_ned(-20.0, 10.0, -5.0) == (10.0, 20.0, 5.0)
