"""Recording a mission: every team message, the MAVLink traffic as a ``.tlog``, periodic map snapshots.

A mission directory holds:

- ``meta.json``: format version, team, the map's grid spec, start time (unix s);
- ``team.jsonl``: one JSON object per line, in arrival order:
  ``{"t_us": <unix µs>, "kind": "put"|"join"|"leave", "key": "<zenoh key>", "payload": "<base64>"}``
  — every sample on ``skyscout/<team>/**`` as it came off the wire (malformed ones too:
  a replay must show what the operator saw), and each ``alive/<id>`` token appearing or going;
- ``mavlink.tlog``: MAVProxy's telemetry-log format (pymavlink ``mavlogfile``): each packet in
  or out as an 8-byte big-endian unix-µs timestamp followed by the raw MAVLink packet, so
  ``mavlogdump.py`` and ``mavproxy.py --master=mavlink.tlog`` read it;
- ``maps/map_<sim ms>.yaml`` + ``.pgm`` every ``snapshot_period_s`` (ROS map_server, via
  ``maps.export``) and ``maps/map_final.yaml`` + ``.pgm`` when the recording closes.

JSON lines with base64 payloads were chosen over a length-prefixed binary log: a recording is
greppable and survives a truncated last line (a crash loses one line, not the framing of the
rest), at ~4/3 the size, which tiles (the bulk) mostly keep compressed anyway.

Team samples are taken by a session of the recorder's own with a wildcard subscriber, not
from the observer link, because the link validates and drops before anyone could see the raw
bytes. Zenoh calls it on its threads; one lock orders the writes.
"""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from enum import StrEnum
from pathlib import Path
from typing import IO

import numpy as np
import zenoh

from companion import protocol
from companion.zenoh_config import ZenohSettings
from groundstation.app.picture import grid_of_cells
from maps.export import write_ros_map
from maps.grid import GridSpec

FORMAT_VERSION = 1
META_FILE, TEAM_FILE, TLOG_FILE, MAPS_DIR = "meta.json", "team.jsonl", "mavlink.tlog", "maps"
FINAL_MAP = "map_final.yaml"
TLOG_STAMP = struct.Struct(">Q")


class RecordKind(StrEnum):
    """What a ``team.jsonl`` line records: a sample put, or a liveliness token appearing or going."""

    PUT = "put"
    JOIN = "join"
    LEAVE = "leave"


def spec_to_json(spec: GridSpec) -> dict:
    return {
        "rows": spec.rows,
        "cols": spec.cols,
        "resolution_m": spec.resolution_m,
        "origin_xy_m": list(spec.origin_xy_m),
    }


class Recorder:
    """Writes one mission directory; ``open()`` / ``close()`` or a context manager."""

    def __init__(
        self,
        directory: Path,
        team: str,
        spec: GridSpec,
        zenoh_settings: ZenohSettings | None,
        snapshot_period_s: float = 10.0,
    ) -> None:
        self.directory = Path(directory)
        self.team = protocol.validate_team(team)
        self.spec = spec
        self.zenoh_settings = zenoh_settings
        self.snapshot_period_s = snapshot_period_s
        self.team_records = 0
        self.mavlink_packets = 0
        self._lock = threading.Lock()
        self._team: IO[str] | None = None
        self._tlog: IO[bytes] | None = None
        self._session: zenoh.Session | None = None
        self._declared: list = []
        self._last_snapshot_s = -float("inf")
        self._cells: np.ndarray | None = None

    def open(self) -> Recorder:
        (self.directory / MAPS_DIR).mkdir(parents=True, exist_ok=True)
        meta = {
            "format": FORMAT_VERSION,
            "team": self.team,
            "grid": spec_to_json(self.spec),
            "started_unix_s": time.time(),
        }
        (self.directory / META_FILE).write_text(json.dumps(meta, indent=2) + "\n")
        self._team = (self.directory / TEAM_FILE).open("a", encoding="utf-8")
        self._tlog = (self.directory / TLOG_FILE).open("ab")
        if self.zenoh_settings is not None:
            session = zenoh.open(self.zenoh_settings.to_config())
            self._session = session
            prefix = protocol.team_prefix(self.team)
            self._declared.append(session.declare_subscriber(f"{prefix}/**", self._handle_sample))
            self._declared.append(
                session.liveliness().declare_subscriber(
                    f"{prefix}/alive/*", self._handle_liveliness, history=True
                )
            )
        return self

    def close(self) -> None:
        for declared in reversed(self._declared):
            declared.undeclare()
        self._declared.clear()
        if self._session is not None:
            self._session.close()
            self._session = None
        if self._cells is not None:
            self._write_map(FINAL_MAP, self._cells)
        with self._lock:
            for handle in (self._team, self._tlog):
                if handle is not None:
                    handle.close()
            self._team = self._tlog = None

    def __enter__(self) -> Recorder:
        return self.open()

    def __exit__(self, *_exc) -> None:
        self.close()

    # ------------------------------------------------------------------------------------ writing

    def write_team(self, kind: RecordKind, key: str, payload: bytes, stamp_us: int | None = None) -> None:
        line = json.dumps(
            {
                "t_us": int(time.time() * 1e6) if stamp_us is None else stamp_us,
                "kind": kind,
                "key": key,
                "payload": base64.b64encode(payload).decode("ascii"),
            }
        )
        with self._lock:
            if self._team is not None:
                self._team.write(line + "\n")
                self.team_records += 1

    def write_mavlink(self, stamp_us: int, packet: bytes) -> None:
        """One tlog record: 8-byte big-endian unix µs, then the packet (MAVProxy's format)."""
        with self._lock:
            if self._tlog is not None:
                self._tlog.write(TLOG_STAMP.pack(stamp_us) + packet)
                self.mavlink_packets += 1

    def snapshot(self, cells: np.ndarray, sim_time_ms: int, now_s: float) -> Path | None:
        """Keep ``cells`` for the final map; write a snapshot when ``snapshot_period_s`` has passed."""
        self._cells = cells
        if now_s - self._last_snapshot_s < self.snapshot_period_s:
            return None
        self._last_snapshot_s = now_s
        return self._write_map(f"map_{sim_time_ms:010d}.yaml", cells)

    def _write_map(self, name: str, cells: np.ndarray) -> Path:
        return write_ros_map(grid_of_cells(cells, self.spec), self.directory / MAPS_DIR / name)

    # ------------------------------------------------------------------------------ zenoh's threads

    def _handle_sample(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.write_team(RecordKind.PUT, str(sample.key_expr), sample.payload.to_bytes())

    def _handle_liveliness(self, sample: zenoh.Sample) -> None:
        kind = RecordKind.JOIN if sample.kind == zenoh.SampleKind.PUT else RecordKind.LEAVE
        self.write_team(kind, str(sample.key_expr), b"")
