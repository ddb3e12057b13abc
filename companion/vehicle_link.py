"""The companion's link to its autopilot, over MAVSDK 4.x (the C++ library bound directly).

The link is the only place the companion touches MAVLink. It does not know whether the far
end is the skyscout SITL or a real PX4: it connects by URL (``udpin://0.0.0.0:14540``,
``serial:///dev/ttyACM0:921600``), waits for an autopilot, keeps a telemetry snapshot, pairs
every range sweep with the pose at the sweep's timestamp (interpolated between the position
reports around it; a sweep that overtakes its pose report waits for it), and offers
the few actions the mapping mission needs. Flight paths go up as ordinary MAVLink missions
(MISSION_ITEM_INT waypoints with a DO_CHANGE_SPEED), which any PX4 flies and which keep
flying if the companion dies; the rejected alternative, streaming offboard setpoints, makes
the vehicle depend on the companion's loop rate and on a fast sim clock.

Time: "now" is the autopilot's clock (GLOBAL_POSITION_INT.time_boot_ms), never the
companion's; MAVSDK's own retries and timeouts are wall time, which is what a real link needs.
How far the autopilot's clock runs ahead of the newest position in hand is measured with TIMESYNC
requests (``probe_lag``, ``companion.link_lag``).

Identity: the link speaks as its own MAVLink system (``COMPANION_SYSTEM_ID``, component
ONBOARD_COMPUTER) instead of MAVSDK's companion default, which borrows system id 1. A PX4
accepts commands from any system id, and the skyscout SITL drops packets carrying its own
system id as its own loop-back, so a borrowed id would silence vehicle 0; the rejected
alternative, sharing the autopilot's id as an onboard PX4 companion often does, would also make
routing between links ambiguous.

Mission progress: after an upload the progress counters are reset, and progress reports whose
total is not the uploaded mission's are dropped, so a late "finished" of the replaced mission
never reads as the new one finished.

Streams: the link asks the autopilot to stop the telemetry streams the companion reads nothing
from (``UNUSED_STREAMS``: attitude, quaternion, local position, VFR_HUD, GPS_RAW_INT; MAVSDK's
``set_rate_*(-1)``, which is MAV_CMD_SET_MESSAGE_INTERVAL with interval -1), as a companion on a
PX4 asks for what it uses. Of the 64 messages a sim second the SITL's companion link sends by
default, those are 36 that the SITL packed and MAVSDK parsed for nobody; with six companions and
the SITL on one machine that CPU is the run's (interleaved 6-agent valley runs: 8.0× → 9.2×,
docs/results.md). A refusal is logged and flown through: the streams cost CPU, not correctness.

Failures are typed: ``NoAutopilotError`` when nothing answers within the connect timeout,
``VehicleCommandError(call, result)`` when the autopilot refuses or does not answer. A
message with unusable fields is counted in ``rejected`` and dropped, never raised.
"""

from __future__ import annotations

import asyncio
import bisect
import contextlib
import json
import logging
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from mavsdk.asyncio import Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.action import ActionError
from mavsdk.plugins.mavlink_direct import MavlinkDirect, MavlinkDirectError, MavlinkMessage
from mavsdk.plugins.mission_raw import MissionItem, MissionRawError
from mavsdk.plugins.param import ParamError
from mavsdk.plugins.telemetry import TelemetryError as MavsdkTelemetryError

from companion.callback_thread import keep_thread_state
from companion.link_lag import LagProbes
from companion.mavlink_convert import (
    Pose,
    Sweep,
    TelemetryError,
    parse_fields,
    pose_from_global_position_int,
    sweep_from_obstacle_distance,
    timesync_from_fields,
)

log = logging.getLogger(__name__)

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_MISSION = 2
SPEED_TYPE_GROUND = 1
MAV_COMP_ID_ONBOARD_COMPUTER = 191
COMPANION_SYSTEM_ID = 199  # our own MAVLink system id; see the module docstring
POSE_HISTORY = 64
MAX_WAITING_SWEEPS = 8  # sweeps newer than every pose, held for their pose (0.8 s sim at 10 Hz)
# MAVSDK's telemetry rate setters of the streams nothing here reads (see the module docstring).
# GPS_RAW_INT feeds two of them, and MAVSDK asks for the higher of their two rates: "gps_info"
# alone at -1 sent interval 0 ("default rate") while "raw_gps" stood at 0, so both go, raw first.
UNUSED_STREAMS = ("attitude_euler", "attitude_quaternion", "position_velocity_ned", "fixedwing_metrics",
                  "raw_gps", "gps_info")
LINK_LOST_AFTER_S = 3.0  # wall seconds without a position: what MAVSDK itself uses for heartbeats


class VehicleLinkError(RuntimeError):
    """The vehicle link failed; ``call`` names what was being done."""

    def __init__(self, call: str, detail: str):
        super().__init__(f"{call}: {detail}")
        self.call = call
        self.detail = detail


class NoAutopilotError(VehicleLinkError):
    """No autopilot answered on the URL within the connect timeout."""


class VehicleCommandError(VehicleLinkError):
    """The autopilot refused a command or a mission, or did not answer it."""


@dataclass(frozen=True)
class Waypoint:
    """A point to fly through: geodetic position and altitude above home [m]."""

    lat_deg: float
    lon_deg: float
    relative_alt_m: float


@dataclass(frozen=True)
class VehicleStatus:
    """The latest telemetry, as the mission's facts need it."""

    connected: bool = False
    armed: bool = False
    in_air: bool = False
    flight_mode: str = "UNKNOWN"
    landed_state: str = "UNKNOWN"
    battery_remaining: float = math.nan  # 0..1
    mission_current: int = 0
    mission_total: int = 0
    pose: Pose | None = None


@dataclass
class LinkCounters:
    """What the link has seen, for the ground station and the summary."""

    poses: int = 0
    sweeps: int = 0
    rejected: int = 0
    status_texts: list[str] = field(default_factory=list)


class _Wake:
    """One waiter for the first report stamped at or after a sim time: woken once for it, not per report.

    The wait is ``asyncio.timeout``, not ``asyncio.wait_for``: on Python 3.11 ``wait_for`` returns
    normally when the task is cancelled in the loop pass in which a report sets the future, so the
    cancellation is lost. The guard's task waits here in a loop until it is cancelled, and a lost
    cancellation left a companion that had landed hanging for good (4 of 30 loaded repeats of a
    mission test, and once in CI).
    """

    def __init__(self) -> None:
        self._future: asyncio.Future | None = None
        self._wanted_ms = 0

    async def wait(self, not_before_ms: int, timeout_s: float | None) -> None:
        self._future, self._wanted_ms = asyncio.get_running_loop().create_future(), not_before_ms
        try:
            async with asyncio.timeout(timeout_s):
                await self._future
        finally:
            self._future = None

    def offer(self, stamp_ms: int) -> None:
        future = self._future
        if future is not None and not future.done() and stamp_ms >= self._wanted_ms:
            future.set_result(None)


class _Handoff:
    """Messages from MAVSDK's callback thread to the event loop, handled there in batches.

    ``put`` runs on MAVSDK's thread and wakes the loop only when no batch is pending, so the
    packets of one datagram (the SITL sends a physics step's position report and sweep together)
    cost one wake-up. Under the GIL the flag cannot lose a message: ``_drain`` clears it before
    it empties the queue, so a message put after the last pop always schedules another drain.
    """

    def __init__(self, handle) -> None:
        self._handle = handle
        self._pending: deque = deque()
        self._scheduled = False
        self._loop: asyncio.AbstractEventLoop | None = None

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def put(self, message, _user_data=None) -> None:
        keep_thread_state()  # MAVSDK's callback thread: every subscription's callbacks run on it
        self._pending.append(message)
        if not self._scheduled:
            self._scheduled = True
            self._loop.call_soon_threadsafe(self._drain)

    def _drain(self) -> None:
        self._scheduled = False
        while self._pending:
            self._handle(self._pending.popleft())


class VehicleLink:
    """One autopilot, reached by URL. ``__init__`` configures; ``open()`` connects."""

    def __init__(self, url: str, connect_timeout_s: float = 10.0, sweep_queue_size: int = 256,
                 system_id: int = COMPANION_SYSTEM_ID):
        self.url = url
        self.system_id = system_id
        self.connect_timeout_s = connect_timeout_s
        self.status = VehicleStatus()
        self.counters = LinkCounters()
        self._sweeps: deque[tuple[Sweep, Pose]] = deque(maxlen=sweep_queue_size)  # full: the oldest goes
        self._poses: deque[Pose] = deque(maxlen=POSE_HISTORY)
        self._pose_times: deque[int] = deque(maxlen=POSE_HISTORY)
        self._waiting: deque[Sweep] = deque()
        self._pose_wanted = _Wake()
        self._sweep_wanted = _Wake()
        self._direct: MavlinkDirect | None = None
        self._direct_handles: list = []
        self._handoff = _Handoff(self._on_direct)
        self._direct_handlers = {"GLOBAL_POSITION_INT": self._on_position,  # the messages read directly
                                 "OBSTACLE_DISTANCE": self._on_sweep, "TIMESYNC": self._on_timesync}
        self.lag = LagProbes()
        self._last_pose_wall_s = -math.inf
        self._uploaded_items = 0
        self._left_mission = False  # a mode command (hold, RTL, land) took the vehicle off its mission
        self._mavsdk: Mavsdk | None = None
        self._tasks: list[asyncio.Task] = []
        self.stopped_streams: tuple[str, ...] = ()

    async def __aenter__(self) -> VehicleLink:
        await self.open()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    async def open(self) -> None:
        """Connect and wait for the autopilot; raises ``NoAutopilotError`` after the timeout."""
        config = Configuration.create_manual(self.system_id, MAV_COMP_ID_ONBOARD_COMPUTER, True)
        self._mavsdk = Mavsdk(config)
        try:
            await self._mavsdk.add_any_connection(self.url)
        except Exception as err:  # MavsdkConnectionError carries the C++ library's reason
            raise VehicleLinkError("connect", f"cannot open {self.url}: {err}") from err
        system = await self._mavsdk.first_autopilot(timeout_s=self.connect_timeout_s)
        if system is None:
            await self.close()
            raise NoAutopilotError("connect", f"no autopilot answered on {self.url} "
                                              f"within {self.connect_timeout_s:g} s")
        self._action = ActionAsync(system)
        self._mission = MissionRawAsync(system)
        self._telemetry = TelemetryAsync(system)
        self._param = ParamAsync(system)
        self.status = replace(self.status, connected=True)
        telemetry = self._telemetry
        streams = [
            (telemetry.subscribe_armed(), self._on_armed),
            (telemetry.subscribe_in_air(), self._on_in_air),
            (telemetry.subscribe_flight_mode(), self._on_flight_mode),
            (telemetry.subscribe_landed_state(), self._on_landed_state),
            (telemetry.subscribe_battery(), self._on_battery),
            (telemetry.subscribe_status_text(), self._on_status_text),
            (self._mission.subscribe_mission_progress(), self._on_progress),
        ]
        self._tasks = [asyncio.create_task(self._follow(stream, handler)) for stream, handler in streams]
        # The two direct streams (20 messages a sim second) through the synchronous plugin: the
        # asyncio wrapper's queue, task and loop wake-up per message cost more than the message.
        self._handoff.start(asyncio.get_running_loop())
        self._direct = MavlinkDirect(system._system)  # what MavlinkDirectAsync wraps
        self._direct_handles = [self._direct.subscribe_message(name, self._handoff.put)
                                for name in self._direct_handlers]
        await self._stop_unused_streams()

    async def _stop_unused_streams(self) -> None:
        """Ask for ``UNUSED_STREAMS`` to stop; ``stopped_streams`` lists those the autopilot agreed to."""
        for name in UNUSED_STREAMS:
            try:
                await getattr(self._telemetry, f"set_rate_{name}")(-1.0)
            except MavsdkTelemetryError as err:
                log.info("vehicle link: the autopilot keeps sending %s (%s)", name, err)
                continue
            self.stopped_streams += (name,)

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks = []
        if self._direct is not None:
            for handle in self._direct_handles:
                self._direct.unsubscribe_message(handle)
            self._direct, self._direct_handles = None, []
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None
        self.status = replace(self.status, connected=False)

    # ---- telemetry -------------------------------------------------------------------

    @property
    def silent_s(self) -> float:
        """Wall seconds since the last position report (inf before the first)."""
        return time.monotonic() - self._last_pose_wall_s

    @property
    def link_ok(self) -> bool:
        """True while positions keep arriving (wall time: a link is a real-time thing)."""
        return self.silent_s < LINK_LOST_AFTER_S

    @property
    def mission_finished(self) -> bool:
        """True once the autopilot reports the last uploaded mission flown to its end."""
        status = self.status
        return (self._uploaded_items > 0 and status.mission_total == self._uploaded_items
                and status.mission_current >= status.mission_total)

    @property
    def now_ms(self) -> int | None:
        """The autopilot's clock at its latest position report."""
        return self.status.pose.time_ms if self.status.pose else None

    async def next_sweeps(self, timeout_s: float | None = None,
                          not_before_ms: int = 0) -> list[tuple[Sweep, Pose]]:
        """Every range sweep received, each with the pose at its timestamp, oldest first, once one
        taken at ``not_before_ms`` or later is among them, or whatever came within ``timeout_s``
        wall (maybe nothing). Waking once for a batch, not per sweep, is the caller's rate to choose."""
        if not (self._sweeps and self._sweeps[-1][0].time_ms >= not_before_ms):
            with contextlib.suppress(TimeoutError):
                await self._sweep_wanted.wait(not_before_ms, timeout_s)
        return self.drain_sweeps()

    async def next_pose(self, timeout_s: float | None = None, not_before_ms: int = 0) -> Pose | None:
        """The pose of the next position report stamped ``not_before_ms`` or later (waits up to
        ``timeout_s`` wall; raises TimeoutError)."""
        await self._pose_wanted.wait(not_before_ms, timeout_s)
        return self.status.pose

    def drain_sweeps(self) -> list[tuple[Sweep, Pose]]:
        """Every sweep received since the last call, oldest first."""
        sweeps = list(self._sweeps)
        self._sweeps.clear()
        return sweeps

    def pose_at(self, time_ms: int) -> Pose | None:
        """The pose at ``time_ms``: interpolated between the reports around it, else the nearest one.

        None before the first report.
        """
        if not self._poses:
            return None
        i = bisect.bisect_left(self._pose_times, time_ms)
        if 0 < i < len(self._poses):
            return interpolate_pose(self._poses[i - 1], self._poses[i], time_ms)
        candidates = [self._poses[j] for j in (i - 1, i) if 0 <= j < len(self._poses)]
        return min(candidates, key=lambda pose: abs(pose.time_ms - time_ms))

    async def _follow(self, stream, handler) -> None:
        async for item in stream:
            self._handle(handler, item)

    def _on_direct(self, message) -> None:
        self._handle(self._direct_handlers[message.message_name], message)

    def _handle(self, handler, item) -> None:
        try:
            handler(item)
        except TelemetryError as err:
            self.counters.rejected += 1
            log.debug("dropped a telemetry message: %s", err)

    def _on_position(self, message) -> None:
        pose = pose_from_global_position_int(parse_fields(message.fields_json, "GLOBAL_POSITION_INT"))
        if self._pose_times and pose.time_ms < self._pose_times[-1]:
            self._poses.clear()  # the autopilot rebooted: its clock restarted
            self._pose_times.clear()
        self._poses.append(pose)
        self._pose_times.append(pose.time_ms)
        self._last_pose_wall_s = time.monotonic()
        self.counters.poses += 1
        self.status = replace(self.status, pose=pose)
        self._pose_wanted.offer(pose.time_ms)
        if self._waiting:
            self._release_waiting()

    def _on_sweep(self, message) -> None:
        sweep = sweep_from_obstacle_distance(parse_fields(message.fields_json, "OBSTACLE_DISTANCE"))
        if not self._poses:
            return
        if sweep.time_ms > self._pose_times[-1]:
            self._waiting.append(sweep)  # its pose is still on the way (another subscription's queue)
            if len(self._waiting) > MAX_WAITING_SWEEPS:
                self._release_waiting(force=True)
            return
        self._queue_sweep(sweep)

    def _on_timesync(self, message) -> None:
        self.lag.answer(*timesync_from_fields(parse_fields(message.fields_json, "TIMESYNC")))

    def probe_lag(self) -> None:
        """Send a TIMESYNC request when one is due (``companion.link_lag``); ``lag.latest_ms`` reads
        the answers. A request that cannot be sent is a measurement missed, logged at debug."""
        now_ms = self.now_ms
        ts1_ns = None if now_ms is None or self._direct is None else self.lag.request(now_ms)
        if ts1_ns is None:
            return
        fields = json.dumps({"tc1": 0, "ts1": ts1_ns, "target_system": 0, "target_component": 0})
        try:
            self._direct.send_message(MavlinkMessage("TIMESYNC", self.system_id, MAV_COMP_ID_ONBOARD_COMPUTER,
                                                     0, 0, fields))
        except MavlinkDirectError as err:
            log.debug("vehicle link: TIMESYNC request not sent: %s", err)

    def _release_waiting(self, force: bool = False) -> None:
        """Pair the sweeps that waited for a pose at or after their time (all of them with ``force``)."""
        latest_ms = self._pose_times[-1] if self._pose_times else None
        while self._waiting and (force or (latest_ms is not None and self._waiting[0].time_ms <= latest_ms)):
            self._queue_sweep(self._waiting.popleft())

    def _queue_sweep(self, sweep: Sweep) -> None:
        pose = self.pose_at(sweep.time_ms)
        if pose is None:
            return
        self._sweeps.append((sweep, pose))  # full: the oldest goes, worth less than a fresh one
        self.counters.sweeps += 1
        self._sweep_wanted.offer(sweep.time_ms)

    def _on_armed(self, armed: bool) -> None:
        self.status = replace(self.status, armed=bool(armed))

    def _on_in_air(self, in_air: bool) -> None:
        self.status = replace(self.status, in_air=bool(in_air))

    def _on_flight_mode(self, mode) -> None:
        self.status = replace(self.status, flight_mode=getattr(mode, "name", str(mode)))

    def _on_landed_state(self, state) -> None:
        self.status = replace(self.status, landed_state=getattr(state, "name", str(state)))

    def _on_battery(self, battery) -> None:
        remaining = battery.remaining_percent
        fraction = remaining / 100.0 if remaining > 1.0 else remaining
        self.status = replace(self.status, battery_remaining=fraction)

    def _on_status_text(self, text) -> None:
        self.counters.status_texts.append(f"{getattr(text.type, 'name', text.type)}: {text.text}")
        del self.counters.status_texts[:-50]

    def _on_progress(self, progress) -> None:
        if self._uploaded_items and progress.total != self._uploaded_items:
            return  # the replaced mission's last words
        self.status = replace(self.status, mission_current=progress.current, mission_total=progress.total)

    # ---- actions ---------------------------------------------------------------------

    async def arm(self) -> None:
        await self._act("arm()", self._action.arm())

    async def disarm(self) -> None:
        await self._act("disarm()", self._action.disarm())

    async def takeoff(self, relative_alt_m: float) -> None:
        """Climb to ``relative_alt_m`` above home (sets MIS_TAKEOFF_ALT, as MAVSDK's takeoff needs)."""
        await self._act("set_takeoff_altitude()", self._action.set_takeoff_altitude(relative_alt_m))
        await self._act("takeoff()", self._action.takeoff())

    async def land(self) -> None:
        await self._act("land()", self._action.land())
        self._left_mission = True

    async def return_to_launch(self) -> None:
        await self._act("return_to_launch()", self._action.return_to_launch())
        self._left_mission = True

    async def hold(self) -> None:
        await self._act("hold()", self._action.hold())
        self._left_mission = True

    async def set_speed(self, speed_m_s: float) -> None:
        """The horizontal speed of the mission being flown from now on (DO_CHANGE_SPEED, as a command)."""
        await self._act("set_current_speed()", self._action.set_current_speed(float(speed_m_s)))

    async def fly_waypoints(self, waypoints: Sequence[Waypoint], speed_m_s: float,
                            acceptance_radius_m: float) -> None:
        """Replace the mission with ``waypoints`` at ``speed_m_s`` and fly it from its start."""
        if not waypoints:
            raise VehicleCommandError("fly_waypoints()", "no waypoints")
        items = mission_items(waypoints, speed_m_s, acceptance_radius_m)
        await self._act("upload_mission()", self._mission.upload_mission(items))
        self._uploaded_items = len(items)
        self.status = replace(self.status, mission_current=0, mission_total=len(items))
        if self.status.flight_mode != "MISSION" or self._left_mission:
            # the mode telemetry lags a mode command by up to a heartbeat: a hold sent just before
            # would still read MISSION, and the new mission would never start
            await self._act("start_mission()", self._mission.start_mission())
            self._left_mission = False

    async def set_climb_speed(self, climb_m_s: float) -> None:
        """Climb at ``climb_m_s`` in missions, RTL and reposition.

        PX4 (1.14 on) climbs in its auto modes at MPC_Z_V_AUTO_UP, capped by MPC_Z_VEL_MAX_UP, the
        highest climb of any mode, so the cap is raised first when it is lower. An autopilot
        without MPC_Z_V_AUTO_UP (PX4 before 1.14; the set times out, 3 s of wall time) climbs its
        missions at the cap. Raises ``VehicleCommandError`` when the cap cannot be read or set.
        The values stay set after the mission, as a ground station's would.
        """
        cap_m_s = await self._act("get_param_float(MPC_Z_VEL_MAX_UP)",
                                  self._param.get_param_float("MPC_Z_VEL_MAX_UP"))
        if cap_m_s < climb_m_s:
            await self._act("set_param_float(MPC_Z_VEL_MAX_UP)",
                            self._param.set_param_float("MPC_Z_VEL_MAX_UP", float(climb_m_s)))
        try:
            await self._param.set_param_float("MPC_Z_V_AUTO_UP", float(climb_m_s))
        except ParamError as err:
            log.info("vehicle link: no MPC_Z_V_AUTO_UP (%s): missions climb at MPC_Z_VEL_MAX_UP",
                     getattr(err.result, "name", err.result))

    async def _act(self, call: str, awaitable):
        """``awaitable``'s result; a refusal or timeout of the autopilot as ``VehicleCommandError``."""
        try:
            return await awaitable
        except (ActionError, MissionRawError, ParamError) as err:
            raise VehicleCommandError(call, getattr(err.result, "name", str(err.result))) from err


def mission_items(waypoints: Sequence[Waypoint], speed_m_s: float, acceptance_radius_m: float) -> list:
    """MISSION_ITEM_INT items: a DO_CHANGE_SPEED, then one NAV_WAYPOINT per point (no hold)."""
    items = [MissionItem(seq=0, frame=MAV_FRAME_MISSION, command=MAV_CMD_DO_CHANGE_SPEED, current=1,
                         autocontinue=1, param1=SPEED_TYPE_GROUND, param2=float(speed_m_s), param3=-1.0,
                         param4=0.0, x=0, y=0, z=0.0, mission_type=0)]
    for seq, point in enumerate(waypoints, start=1):
        items.append(MissionItem(
            seq=seq, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=MAV_CMD_NAV_WAYPOINT, current=0,
            autocontinue=1, param1=0.0, param2=float(acceptance_radius_m), param3=0.0, param4=math.nan,
            x=round(point.lat_deg * 1e7), y=round(point.lon_deg * 1e7), z=float(point.relative_alt_m),
            mission_type=0,
        ))
    return items


def interpolate_pose(before: Pose, after: Pose, time_ms: int) -> Pose:
    """The pose at ``time_ms`` between two reports, linear in position and velocity (10 Hz reports
    are 1 m apart at 10 m/s, so a sweep paired with the nearest report could be 0.5 m off)."""
    span_ms = after.time_ms - before.time_ms
    if span_ms <= 0:
        return after
    f = min(max((time_ms - before.time_ms) / span_ms, 0.0), 1.0)

    def mix(a: float, b: float) -> float:
        return a + f * (b - a)

    return Pose(
        time_ms=time_ms,
        lat_deg=mix(before.lat_deg, after.lat_deg),
        lon_deg=mix(before.lon_deg, after.lon_deg),
        alt_amsl_m=mix(before.alt_amsl_m, after.alt_amsl_m),
        relative_alt_m=mix(before.relative_alt_m, after.relative_alt_m),
        velocity_ned_m_s=tuple(mix(a, b) for a, b in zip(before.velocity_ned_m_s, after.velocity_ned_m_s,
                                                          strict=True)),
        heading_deg=after.heading_deg if f >= 0.5 else before.heading_deg,
    )
