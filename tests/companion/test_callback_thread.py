"""MAVSDK's callback thread keeps one Python thread state once ``keep_thread_state`` ran on it.

Real MAVSDK against `skyscout sitl`: GLOBAL_POSITION_INT arrives through MavlinkDirect's callback
on MAVSDK's own C++ thread. A ``threading.local`` lives in the thread state, so a value set in one
callback is still there in the next only if the state survived between them.
"""

from __future__ import annotations

import threading

import pytest
from mavsdk.mavsdk import Configuration, Mavsdk
from mavsdk.plugins.mavlink_direct import MavlinkDirect

from companion.callback_thread import keep_thread_state
from companion.vehicle_link import COMPANION_SYSTEM_ID, MAV_COMP_ID_ONBOARD_COMPUTER

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]

CALLBACKS = 20  # per phase; positions come at 10 Hz sim, 100 Hz wall at speed-up 10


def test_a_callback_thread_keeps_its_state_between_callbacks_once_kept(port_block, sitl_on_small):
    companion_port, gcs_port = port_block(1), port_block(1)
    sitl_on_small(companion_port, gcs_port, 10.0)
    local = threading.local()
    seen = {"default": [], "kept": [], "over": []}
    phase = ["default"]
    done = threading.Event()

    def on_position(_message, _user_data=None):
        if phase[0] == "kept":
            keep_thread_state()
        seen[phase[0]].append(getattr(local, "mark", None) == "set")
        local.mark = "set"
        if len(seen[phase[0]]) >= CALLBACKS:
            phase[0] = "kept" if phase[0] == "default" else "over"
            if phase[0] == "over":
                done.set()

    mavsdk = Mavsdk(Configuration.create_manual(COMPANION_SYSTEM_ID, MAV_COMP_ID_ONBOARD_COMPUTER, True))
    try:
        mavsdk.add_any_connection(f"udpin://127.0.0.1:{companion_port}")
        system = mavsdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "the SITL's vehicle was discovered"
        direct = MavlinkDirect(system)
        handle = direct.subscribe_message("GLOBAL_POSITION_INT", on_position)
        assert done.wait(30), "positions arrived"
        direct.unsubscribe_message(handle)
    finally:
        mavsdk.destroy()
    assert not any(seen["default"]), "without it, each callback ran on a new thread state"
    assert all(seen["kept"][1:]), "once kept, every later callback found the state of the one before"
