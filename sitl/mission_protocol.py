"""The MAVLink mission protocol on the vehicle side: upload, download, clear, set current.

Only uploads are stateful on our side (the vehicle drives them with MISSION_REQUEST_INT), so
each peer — (address, system id, component id) — has at most one upload in flight, with its
own wall-time retry timer: clients time out in wall seconds (MAVSDK 5 × 0.5 s), whatever
the sim's speed-up. Downloads are driven by the client and need no state. Items travel as
MISSION_ITEM_INT only; a legacy MISSION_REQUEST is answered with MISSION_ITEM_INT too (PX4
does the same) and a legacy float MISSION_ITEM during an upload is converted and accepted.

Validation is the autopilot's: the whole plan goes to ``Autopilot.set_mission`` once the last
item is in, and its result is the MISSION_ACK. Fence and rally plans are not flown: their
download is empty, an upload of a non-empty one is refused with MAV_MISSION_UNSUPPORTED,
clearing them succeeds. The rejected alternative, PX4's per-item checks during the upload,
would split validation between two modules.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from sitl.autopilot import Autopilot
from sitl.mav_enums import MavMissionResult, MavMissionType
from sitl.mavlink_convert import WireValueError, mavlink, mission_item_from_wire, mission_item_int
from sitl.mission import MAX_MISSION_ITEMS, MissionItem

UPLOAD_RETRY_WALL_S = 0.5
UPLOAD_MAX_RETRIES = 5

Send = Callable[[mavlink.MAVLink_message], None]
PeerKey = tuple[tuple[str, int], int, int]  # (address, system id, component id)


@dataclass
class _Upload:
    """One plan coming in from one peer."""

    count: int
    send: Send
    target: tuple[int, int]
    items: list[MissionItem] = field(default_factory=list)
    deadline_wall_s: float = 0.0
    retries: int = 0


class MissionProtocol:
    """Answers MISSION_* messages for one vehicle's autopilot."""

    def __init__(
        self, mav: mavlink.MAVLink, autopilot: Autopilot, statustext: Callable[[int, str], None]
    ) -> None:
        self._mav = mav
        self._autopilot = autopilot
        self._statustext = statustext
        self._uploads: dict[PeerKey, _Upload] = {}
        self.handlers: dict[str, Callable[[mavlink.MAVLink_message, PeerKey, Send, float], None]] = {
            "MISSION_COUNT": self.handle_mission_count,
            "MISSION_ITEM_INT": self.handle_mission_item,
            "MISSION_ITEM": self.handle_mission_item,
            "MISSION_REQUEST_LIST": self.handle_mission_request_list,
            "MISSION_REQUEST_INT": self.handle_mission_request,
            "MISSION_REQUEST": self.handle_mission_request,
            "MISSION_ACK": self.handle_mission_ack,
            "MISSION_CLEAR_ALL": self.handle_mission_clear_all,
            "MISSION_SET_CURRENT": self.handle_mission_set_current,
        }

    @property
    def uploads_in_flight(self) -> int:
        return len(self._uploads)

    def tick(self, wall_s: float) -> None:
        """Re-request the awaited item of each stalled upload; give up after the last retry."""
        for peer, upload in list(self._uploads.items()):
            if wall_s < upload.deadline_wall_s:
                continue
            if upload.retries >= UPLOAD_MAX_RETRIES:
                del self._uploads[peer]
                self._ack(
                    upload.send, upload.target, MavMissionResult.OPERATION_CANCELLED, MavMissionType.MISSION
                )
                continue
            upload.retries += 1
            self._request_next(upload, wall_s)

    def handle_mission_count(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        target = (peer[1], peer[2])
        mission_type = int(getattr(msg, "mission_type", 0))
        count = int(msg.count)
        if mission_type != MavMissionType.MISSION:
            result = MavMissionResult.ACCEPTED if count == 0 else MavMissionResult.UNSUPPORTED
            self._ack(send, target, result, mission_type)
            return
        self._uploads.pop(peer, None)
        if count == 0:
            self._autopilot.clear_mission()
            self._ack(send, target, MavMissionResult.ACCEPTED, mission_type)
            return
        if count > MAX_MISSION_ITEMS:
            self._ack(send, target, MavMissionResult.NO_SPACE, mission_type)
            return
        upload = _Upload(count, send, target)
        self._uploads[peer] = upload
        self._request_next(upload, wall_s)

    def handle_mission_item(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        upload = self._uploads.get(peer)
        if upload is None or int(getattr(msg, "mission_type", 0)) != MavMissionType.MISSION:
            return  # a stray or duplicate item: PX4 ignores those too
        expected = len(upload.items)
        if msg.seq != expected:
            if msg.seq > expected:
                self._request_next(upload, wall_s)
            return
        try:
            item = mission_item_from_wire(msg)
        except WireValueError:
            del self._uploads[peer]
            self._ack(send, upload.target, MavMissionResult.INVALID_PARAM5_X, MavMissionType.MISSION)
            return
        upload.items.append(item)
        upload.retries = 0
        if len(upload.items) < upload.count:
            self._request_next(upload, wall_s)
            return
        del self._uploads[peer]
        result = self._autopilot.set_mission(upload.items)
        self._ack(send, upload.target, result, MavMissionType.MISSION)  # the autopilot says why

    def handle_mission_request_list(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        mission_type = int(getattr(msg, "mission_type", 0))
        count = len(self._autopilot.mission) if mission_type == MavMissionType.MISSION else 0
        send(self._mav.mission_count_encode(peer[1], peer[2], count, mission_type))

    def handle_mission_request(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        mission_type = int(getattr(msg, "mission_type", 0))
        mission = self._autopilot.mission
        if mission_type != MavMissionType.MISSION or not 0 <= msg.seq < len(mission):
            self._ack(send, (peer[1], peer[2]), MavMissionResult.INVALID_SEQUENCE, mission_type)
            return
        send(mission_item_int(self._mav, mission[msg.seq], peer[1], peer[2]))

    def handle_mission_ack(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        """A client's ACK ends a download (nothing to do) or cancels its upload."""
        self._uploads.pop(peer, None)

    def handle_mission_clear_all(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        mission_type = int(getattr(msg, "mission_type", 0))
        if mission_type in (MavMissionType.MISSION, MavMissionType.ALL):
            self._uploads.pop(peer, None)
            self._autopilot.clear_mission()
        self._ack(send, (peer[1], peer[2]), MavMissionResult.ACCEPTED, mission_type)

    def handle_mission_set_current(self, msg, peer: PeerKey, send: Send, wall_s: float) -> None:
        if not self._autopilot.set_mission_current(int(msg.seq)):
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Mission: no item {msg.seq} to set current")

    def _request_next(self, upload: _Upload, wall_s: float) -> None:
        seq = len(upload.items)
        upload.send(self._mav.mission_request_int_encode(*upload.target, seq, MavMissionType.MISSION))
        upload.deadline_wall_s = wall_s + UPLOAD_RETRY_WALL_S

    def _ack(self, send: Send, target: tuple[int, int], result: int, mission_type: int) -> None:
        send(self._mav.mission_ack_encode(target[0], target[1], int(result), int(mission_type)))
