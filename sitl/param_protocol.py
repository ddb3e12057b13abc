"""The MAVLink parameter protocol on the vehicle side, over one vehicle's ``ParamSet``.

PARAM_REQUEST_LIST sends every parameter at once (a couple of dozen fit easily in the
socket buffers); PARAM_REQUEST_READ answers by index and by name (MAVProxy re-asks missing
ones by index); PARAM_SET answers with PARAM_VALUE whatever happens — the new value when
set, the old one when refused, plus a STATUSTEXT saying why — because a client waits for
that PARAM_VALUE and would otherwise retry until it times out. Integer parameters travel
bytewise in the float (PX4's encoding, advertised in AUTOPILOT_VERSION).

A successful set is announced to every link (PX4 does, so every ground station stays in
step) and reported to the world process through ``on_change`` (sensor range and rate).
Unknown names get no PARAM_VALUE, as on PX4; a client then times out on its own.
"""

from __future__ import annotations

from collections.abc import Callable

from sitl.mav_enums import MavParamType
from sitl.mavlink_convert import mavlink, param_id, param_set_value, param_value
from sitl.params import ParamError, ParamSet, UnknownParam

Send = Callable[[mavlink.MAVLink_message], None]


class ParamProtocol:
    """Answers PARAM_* messages for one vehicle."""

    def __init__(
        self,
        mav: mavlink.MAVLink,
        params: ParamSet,
        broadcast: Send,
        statustext: Callable[[int, str], None],
        on_change: Callable[[str, float], None],
    ) -> None:
        self._mav = mav
        self._params = params
        self._broadcast = broadcast
        self._statustext = statustext
        self._on_change = on_change
        self.handlers: dict[str, Callable[[mavlink.MAVLink_message, Send], bool]] = {
            "PARAM_REQUEST_LIST": self.handle_param_request_list,
            "PARAM_REQUEST_READ": self.handle_param_request_read,
            "PARAM_SET": self.handle_param_set,
        }

    def handle_param_request_list(self, msg, send: Send) -> bool:
        for index in range(len(self._params)):
            send(self._value(index))
        return True

    def handle_param_request_read(self, msg, send: Send) -> bool:
        key: str | int = int(msg.param_index) if msg.param_index >= 0 else param_id(msg.param_id)
        try:
            index = key if isinstance(key, int) else self._params.index_of(key)
            self._params.spec(index)
        except UnknownParam:
            return False
        send(self._value(index))
        return True

    def handle_param_set(self, msg, send: Send) -> bool:
        name = param_id(msg.param_id)
        try:
            index = self._params.index_of(name)
        except UnknownParam:
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Param {name[:30]}: unknown")
            return False
        value = param_set_value(msg.param_value, msg.param_type)
        try:
            stored = self._params.set(index, value)
        except ParamError:
            send(self._value(index))
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Param {name}: rejected {value:g}")
            return False
        self._broadcast(self._value(index))
        self._on_change(name, stored)
        return True

    def _value(self, index: int) -> mavlink.MAVLink_message:
        spec = self._params.spec(index)
        return param_value(
            self._mav,
            spec.name,
            self._params.get(index),
            spec.type == MavParamType.INT32,
            len(self._params),
            index,
        )
