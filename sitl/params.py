"""A small typed PX4 parameter set: what the autopilot reads and what clients may set.

Each parameter is declared once (name, type, default, range, unit, description) in
``PARAMETERS``; its position there is its PARAM_VALUE index, so the order is stable and new
parameters go at the end. Names, defaults and meanings follow PX4 wherever PX4 has the
parameter; simulator-only ones carry a ``SIM_`` prefix. Where a default differs from PX4's,
the description says why.

Rejected alternative: a plain ``dict[str, float]``. Clients (QGroundControl, MAVProxy,
MAVSDK's param plugin) send any name and any float, so a set must check the name, the type
and the range in one place and fail with a typed error the MAVLink adapter can turn into
"not set" (the PARAM_VALUE it echoes keeps the old value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.mav_enums import MavParamType

PARAM_ID_MAX_LEN = 16
"""PARAM_SET.param_id is a 16-byte char array."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter's declaration. ``values`` (INT32 only) lists the allowed enum values."""

    name: str
    type: MavParamType
    default: float
    min: float
    max: float
    unit: str
    description: str
    values: tuple[int, ...] | None = None

    def check(self, value: float) -> float:
        """The value as stored (ints as whole floats); raises ``ParamValueError`` when it is not allowed."""
        if not isinstance(value, int | float) or isinstance(value, bool) or math.isnan(value):
            raise ParamValueError(self.name, value, "not a number")
        if self.type is MavParamType.INT32 and value != int(value):
            raise ParamValueError(self.name, value, "not an integer")
        if not self.min <= value <= self.max:
            raise ParamValueError(self.name, value, f"outside [{self.min:g}, {self.max:g}]")
        if self.values is not None and int(value) not in self.values:
            raise ParamValueError(self.name, value, f"not one of {list(self.values)}")
        return float(value)


def _real(name, default, lo, hi, unit, description) -> ParamSpec:
    return ParamSpec(name, MavParamType.REAL32, default, lo, hi, unit, description)


def _int(name, default, lo, hi, description, values=None, unit="") -> ParamSpec:
    return ParamSpec(name, MavParamType.INT32, default, lo, hi, unit, description, values)


PARAMETERS: tuple[ParamSpec, ...] = (
    _real("MIS_TAKEOFF_ALT", 2.5, 0.0, 200.0, "m", "Takeoff altitude above home for NAV_TAKEOFF without one"),
    _real("MPC_XY_CRUISE", 5.0, 0.5, 20.0, "m/s", "Horizontal cruise speed in missions, RTL and reposition"),
    _real(
        "MPC_XY_VEL_MAX", 12.0, 0.5, 20.0, "m/s", "Highest horizontal speed any mode or command may ask for"
    ),
    _real("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s", "Highest climb rate"),
    _real(
        "MPC_Z_V_AUTO_UP", 3.0, 0.5, 8.0, "m/s",
        "Climb rate in missions, RTL and reposition (at most MPC_Z_VEL_MAX_UP)",
    ),
    _real("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s", "Highest descent rate"),
    _real("MPC_TKO_SPEED", 1.5, 0.6, 5.0, "m/s", "Climb rate during takeoff (at most MPC_Z_VEL_MAX_UP)"),
    _real(
        "MPC_LAND_SPEED",
        0.7,
        0.2,
        2.0,
        "m/s",
        "Descent rate for the last metres of a landing (at most MPC_Z_VEL_MAX_DN)",
    ),
    _real("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "m", "Height above ground where landing starts slowing down"),
    _real(
        "MPC_LAND_ALT2",
        5.0,
        0.0,
        122.0,
        "m",
        "Height above ground below which landing descends at MPC_LAND_SPEED",
    ),
    _real(
        "MPC_ACC_HOR",
        3.0,
        1.0,
        15.0,
        "m/s^2",
        "Horizontal acceleration used to slow into a stopping waypoint",
    ),
    _real(
        "NAV_ACC_RAD",
        10.0,
        0.05,
        200.0,
        "m",
        "Default waypoint acceptance radius (mission items with param2 0)",
    ),
    _real("NAV_MC_ALT_RAD", 0.8, 0.05, 10.0, "m", "Altitude acceptance radius for waypoints and takeoff"),
    _real("RTL_RETURN_ALT", 60.0, 0.0, 500.0, "m", "Return altitude above home (RTL climbs to it if lower)"),
    _real("COM_DISARM_LAND", 2.0, 0.1, 20.0, "s", "Time after landing before auto-disarm"),
    _real(
        "COM_OF_LOSS_T", 1.0, 0.0, 60.0, "s", "Offboard setpoint timeout before the failsafe fires (sim time)"
    ),
    _int(
        "COM_OBL_RC_ACT",
        4,
        0,
        5,
        "Offboard loss action: 0/1/2/5 hold position (no sticks), 3 RTL, 4 land (PX4 default 0; land suits a "
        "lost companion better)",
    ),
    _int(
        "COM_LOW_BAT_ACT",
        1,
        0,
        3,
        "Battery failsafe: 0 warn only, 1 RTL at low and land at critical, 2 land at low, 3 RTL at critical "
        "and land at emergency (PX4 default 0; RTL suits an unattended team better)",
    ),
    _real("BAT_LOW_THR", 0.15, 0.12, 0.5, "", "Low battery threshold (remaining fraction)"),
    _real("BAT_CRIT_THR", 0.07, 0.05, 0.5, "", "Critical battery threshold (remaining fraction)"),
    _real("BAT_EMERGEN_THR", 0.05, 0.03, 0.5, "", "Emergency battery threshold (remaining fraction)"),
    _real("BAT1_CAPACITY", 40000.0, 100.0, 100000.0, "mAh", "Battery capacity as sitl.energy has it"),
    _int(
        "GF_ACTION",
        2,
        0,
        5,
        "Geofence breach action: 0 none, 1 warning, 2 hold, 3 RTL, 5 land (4, terminate, is not offered)",
        values=(0, 1, 2, 3, 5),
    ),
    _real("SIM_RANGE_M", 60.0, 1.0, 500.0, "m", "Range sensor maximum distance"),
    _real("SIM_RANGE_HZ", 10.0, 0.1, 50.0, "Hz", "Range sensor sweep rate (sim time)"),
    _real("SIM_RANGE_NOISE", 0.0, 0.0, 10.0, "m", "Range sensor noise, standard deviation"),
)


class ParamError(Exception):
    """Base of the parameter errors."""


class UnknownParam(ParamError, KeyError):
    """No parameter has this name or index."""

    def __init__(self, key: str | int):
        super().__init__(f"no parameter {key!r}")
        self.key = key

    def __str__(self) -> str:
        return self.args[0]


class ParamValueError(ParamError, ValueError):
    """The value is not allowed for this parameter."""

    def __init__(self, name: str, value: object, why: str):
        super().__init__(f"{name} = {value!r}: {why}")
        self.name = name
        self.value = value
        self.why = why


class ParamSet:
    """The live values of one vehicle's parameters, indexed as ``PARAMETERS`` orders them."""

    def __init__(self, overrides: dict[str, float] | None = None, specs: tuple[ParamSpec, ...] = PARAMETERS):
        self._specs = specs
        self._index = {spec.name: i for i, spec in enumerate(specs)}
        if len(self._index) != len(specs):
            raise ValueError("duplicate parameter name")
        too_long = [spec.name for spec in specs if len(spec.name) > PARAM_ID_MAX_LEN]
        if too_long:
            raise ValueError(f"parameter names longer than {PARAM_ID_MAX_LEN}: {too_long}")
        self._values = [spec.default for spec in specs]
        self._version = 0
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self._specs)

    def index_of(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise UnknownParam(name) from None

    def spec(self, key: str | int) -> ParamSpec:
        return self._specs[self._resolve(key)]

    @property
    def version(self) -> int:
        """Counts successful sets, so readers can cache what they derive from the values."""
        return self._version

    def get(self, key: str | int) -> float:
        """The value of a parameter by name or index (INT32 values as whole floats)."""
        index = self._index.get(key) if isinstance(key, str) else None
        return self._values[self._resolve(key) if index is None else index]

    def get_int(self, key: str | int) -> int:
        return int(self.get(key))

    def set(self, key: str | int, value: float) -> float:
        """Set by name or index; returns the stored value. Raises ``UnknownParam``/``ParamValueError``."""
        index = self._resolve(key)
        self._values[index] = self._specs[index].check(value)
        self._version += 1
        return self._values[index]

    def items(self) -> list[tuple[str, float]]:
        """(name, value) in index order."""
        return [(spec.name, value) for spec, value in zip(self._specs, self._values, strict=True)]

    def _resolve(self, key: str | int) -> int:
        if isinstance(key, str):
            return self.index_of(key)
        if isinstance(key, int) and not isinstance(key, bool) and 0 <= key < len(self._specs):
            return key
        raise UnknownParam(key)
