"""Replaying a mission directory (``groundstation.recorder``) through the ground station's own inputs.

A replay re-publishes the recording instead of feeding the model by another path: the team
samples are put, at their recorded pace times ``speed``, on a private Zenoh router on a free
loopback port (liveliness tokens declared and withdrawn as they were recorded), and the
``.tlog`` packets are sent by UDP to the monitor's port. The ground station then runs exactly
as it does live — the same observer link, validation, merge, monitor and views — so a replay
shows what the operator saw, malformed messages and all, and reproduces the final map. The
rejected alternative, decoding the recording straight into the picture, would be a second
implementation of the team link's ordering, lease and merge rules, free to drift from it.
"""

from __future__ import annotations

import base64
import heapq
import json
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from companion import protocol
from companion.zenoh_config import ZenohSettings
from groundstation.recorder import (
    FINAL_MAP,
    MAPS_DIR,
    META_FILE,
    TEAM_FILE,
    TLOG_FILE,
    TLOG_STAMP,
    RecordKind,
)
from maps.grid import GridSpec
from sitl.mavlink_convert import packet_size

LISTENER_TIMEOUT_S = 10.0  # longest wait for the ground station's subscriber before playing anyway


class RecordingError(ValueError):
    """A mission directory that cannot be replayed; the message names the file and what is wrong."""


@dataclass(frozen=True)
class TeamRecord:
    """One ``team.jsonl`` line: unix µs, what happened, on which key, the raw payload."""

    t_us: int
    kind: RecordKind
    key: str
    payload: bytes


@dataclass(frozen=True)
class Recording:
    """A loaded mission directory: team records and tlog packets, each in time order."""

    directory: Path
    team: str
    spec: GridSpec
    team_records: tuple[TeamRecord, ...]
    packets: tuple[tuple[int, bytes], ...]

    @property
    def final_map(self) -> Path:
        return self.directory / MAPS_DIR / FINAL_MAP

    @property
    def duration_s(self) -> float:
        stamps = [r.t_us for r in self.team_records] + [t for t, _ in self.packets]
        return (max(stamps) - min(stamps)) / 1e6 if stamps else 0.0


def read_tlog(path: Path) -> list[tuple[int, bytes]]:
    """A MAVProxy ``.tlog``: (unix µs, raw packet) pairs; raises RecordingError on a broken frame."""
    data = path.read_bytes()
    packets, offset = [], 0
    while offset < len(data):
        if offset + TLOG_STAMP.size + 3 > len(data):
            raise RecordingError(f"{path}: truncated record at byte {offset}")
        (stamp_us,) = TLOG_STAMP.unpack_from(data, offset)
        start = offset + TLOG_STAMP.size
        length = packet_size(data, start)
        if length is None:
            raise RecordingError(f"{path}: byte {start} is not a MAVLink start byte ({data[start]:#x})")
        if start + length > len(data):
            raise RecordingError(f"{path}: truncated packet at byte {start}")
        packets.append((stamp_us, data[start : start + length]))
        offset = start + length
    return packets


def load_recording(directory: Path) -> Recording:
    directory = Path(directory)
    try:
        meta = json.loads((directory / META_FILE).read_text())
        grid = meta["grid"]
        spec = GridSpec(
            int(grid["rows"]),
            int(grid["cols"]),
            float(grid["resolution_m"]),
            tuple(float(v) for v in grid["origin_xy_m"]),
        )
        team = str(meta["team"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise RecordingError(f"{directory / META_FILE}: not a skyscout recording ({error})") from None
    records = []
    team_path = directory / TEAM_FILE
    try:
        lines = team_path.read_text(encoding="utf-8").splitlines()
    except OSError as error:
        raise RecordingError(f"{team_path}: {error.strerror}") from None
    for number, line in enumerate(lines, start=1):
        try:
            obj = json.loads(line)
            records.append(
                TeamRecord(
                    int(obj["t_us"]),
                    RecordKind(obj["kind"]),
                    str(obj["key"]),
                    base64.b64decode(obj["payload"], validate=True),
                )
            )
        except (ValueError, KeyError, TypeError) as error:
            if number == len(lines):  # a crash can cut the last line short; everything before it stands
                break
            raise RecordingError(f"{team_path}:{number}: bad record ({error})") from None
    tlog = directory / TLOG_FILE
    packets = read_tlog(tlog) if tlog.exists() else []
    records.sort(key=lambda r: r.t_us)
    packets.sort(key=lambda p: p[0])
    return Recording(directory, team, spec, tuple(records), tuple(packets))


class Replayer:
    """Plays a recording onto ``zenoh_settings``' network and ``mavlink_target``, ``speed``× its pace."""

    def __init__(
        self,
        recording: Recording,
        speed: float,
        zenoh_settings: ZenohSettings,
        mavlink_target: tuple[str, int] | None,
        listener_timeout_s: float = LISTENER_TIMEOUT_S,
    ) -> None:
        if not speed > 0:
            raise ValueError(f"replay speed must be > 0, got {speed}")
        self.recording = recording
        self.speed = speed
        self.zenoh_settings = zenoh_settings
        self.mavlink_target = mavlink_target
        self.listener_timeout_s = listener_timeout_s
        self.finished = threading.Event()
        self.sent_team = 0
        self.sent_packets = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> Replayer:
        self._thread = threading.Thread(target=self._run, name="gcs-replay", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _timeline(self):
        team = ((r.t_us, 0, i, r) for i, r in enumerate(self.recording.team_records))
        mav = ((t, 1, i, packet) for i, (t, packet) in enumerate(self.recording.packets))
        return heapq.merge(team, mav)

    def _run(self) -> None:
        tokens: dict[str, object] = {}
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            with zenoh.open(self.zenoh_settings.to_config()) as session:
                self._await_listener(session)
                wall0, t0 = time.monotonic(), None
                for t_us, source, _, item in self._timeline():
                    t0 = t_us if t0 is None else t0
                    due = wall0 + (t_us - t0) / 1e6 / self.speed
                    wait_s = due - time.monotonic()
                    if (wait_s > 0 and self._stop.wait(wait_s)) or self._stop.is_set():
                        return  # stop() wakes the wait at once
                    if source == 1:
                        if self.mavlink_target is not None:
                            sock.sendto(item, self.mavlink_target)
                            self.sent_packets += 1
                        continue
                    self._play(session, item, tokens)
                    self.sent_team += 1
                for token in tokens.values():
                    token.undeclare()
        finally:
            sock.close()
            self.finished.set()

    def _await_listener(self, session: zenoh.Session) -> None:
        """Wait (bounded) until a subscriber to the team's keys is routed, before the first sample.

        A fixed start delay lost the first samples when the ground station's subscriptions reached
        the router late on a loaded machine, and a tile sent once and lost is a hole in the replayed
        map; the publisher's matching status says when someone listens.
        """
        probe = session.declare_publisher(f"{protocol.team_prefix(self.recording.team)}/**")
        try:
            deadline = time.monotonic() + self.listener_timeout_s
            while not probe.matching_status.matching and time.monotonic() < deadline:
                if self._stop.wait(0.02):
                    return
        finally:
            probe.undeclare()

    @staticmethod
    def _play(session: zenoh.Session, record: TeamRecord, tokens: dict[str, object]) -> None:
        """Re-publish one record; puts block rather than drop, since a replay must lose nothing."""
        if record.kind == RecordKind.PUT:
            session.put(record.key, record.payload, congestion_control=zenoh.CongestionControl.BLOCK)
        elif record.kind == RecordKind.JOIN and record.key not in tokens:
            tokens[record.key] = session.liveliness().declare_token(record.key)
        elif record.kind == RecordKind.LEAVE and record.key in tokens:
            tokens.pop(record.key).undeclare()
