"""Seeded, lock-stepped runs of the world process are identical; other seeds are not.

Without wall pacing (speed-up inf) and with commands given at fixed sim times, nothing in the
loop depends on wall time except heartbeats, so two runs with the same seed must produce the
same trajectories and the same (noisy) range sweeps, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from maps.world import bundled_world
from sitl.mav_enums import MavCmd
from sitl.vehicle import VehicleError
from sitl.world_process import SitlConfig, WorldProcess

pytestmark = pytest.mark.sitl


def headless_world(world: str, vehicles: int, port_base: int, **config) -> WorldProcess:
    """A world process stepped as fast as it can go, its ports in the block from ``port_base``."""
    return WorldProcess(SitlConfig(world=bundled_world(world), vehicles=vehicles, speedup=math.inf,
                                   companion_port_base=port_base, gcs_port=port_base + vehicles, **config))


def fly(seed: int, port_base: int) -> tuple[np.ndarray, np.ndarray]:
    process = headless_world("small", 2, port_base, seed=seed,
                             params=(("SIM_RANGE_NOISE", 0.5), ("MIS_TAKEOFF_ALT", 6.0)))
    try:
        nan = math.nan
        for slot in process.slots:
            slot.autopilot.handle_command(MavCmd.COMPONENT_ARM_DISARM, (1.0, nan), 0.0)
            slot.autopilot.handle_command(MavCmd.NAV_TAKEOFF, (nan,) * 7, 0.0)
        track, sweeps = [], []
        for _ in range(16):
            process.run_for(0.5)
            track.append([s.position_ned_m + s.velocity_ned_m_s for s in process.truth()])
            sweeps.append([slot.sweep_m.copy() for slot in process.slots])
        return np.array(track), np.array(sweeps)
    finally:
        process.close()


def test_same_seed_same_flight_and_sweeps(port_block):
    track_a, sweeps_a = fly(3, port_block(3))
    track_b, sweeps_b = fly(3, port_block(3))
    assert track_a[-1, :, 2].max() < -4.0  # they did take off
    assert np.array_equal(track_a, track_b)
    assert np.array_equal(sweeps_a, sweeps_b, equal_nan=True)
    _, sweeps_c = fly(4, port_block(3))
    finite = np.isfinite(sweeps_a) & np.isfinite(sweeps_c)
    assert finite.any() and not np.array_equal(
        sweeps_a[finite], sweeps_c[finite]
    )  # the seed drives the noise


def test_vehicles_start_in_a_west_to_east_row_in_id_order(port_block):
    process = headless_world("valley", 6, port_block(8))
    try:
        positions = np.array([state.position_ned_m[:2] for state in process.truth()])
    finally:
        process.close()
    assert np.allclose(np.diff(positions[:, 1]), 5.0), "5 m apart, vehicle 1 westernmost"
    assert np.ptp(positions[:, 0]) < 0.1, "one row"


def test_a_vehicle_whose_physics_diverges_crashes_and_the_world_goes_on(port_block):
    """``SimVehicle.step`` raises on a diverged state; the world ends that flight, not its loop."""
    process = headless_world("small", 2, port_block(3))
    try:
        def diverge(setpoint, ground_height_m):
            raise VehicleError("diverged: 1764 m/s")

        process.slots[0].vehicle.step = diverge
        process.run_for(1.0)
        assert [slot.crashed for slot in process.slots] == [True, False]
        assert process.clock.now_s >= 1.0
    finally:
        process.close()
